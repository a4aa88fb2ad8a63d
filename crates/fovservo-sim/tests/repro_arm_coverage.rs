//! Regression: the arm coverage check sampled a 41×41 image grid and let
//! through arms whose base sits inside the safe set (folded and singular
//! there). It is now exact: the safe set is a convex polygon, its distance
//! range from the base is computed in closed form.

use fovservo_sim::{presets, AnyScenario};

fn arm_case1_with(links: &str, base: &str) -> Result<(), String> {
    let source = presets::get("arm-case1")
        .unwrap()
        .replace("links = [1.6, 1.4]", &format!("links = {links}"))
        .replace(
            "base = { x = 1.6, y = 1.0, theta = 0.0 }",
            &format!("base = {base}"),
        );
    match AnyScenario::from_toml(&source).map_err(|e| e.to_string())? {
        AnyScenario::Planar(s) => s.simulation().map(|_| ()).map_err(|e| e.to_string()),
        AnyScenario::Stereo(_) => unreachable!("arm-case1 is planar"),
    }
}

#[test]
fn the_preset_arm_covers_its_safe_set() {
    arm_case1_with("[1.6, 1.4]", "{ x = 1.6, y = 1.0, theta = 0.0 }").unwrap();
}

#[test]
fn a_base_inside_the_safe_set_is_refused_with_the_distances() {
    for base in [
        "{ x = -0.8, y = 1.805, theta = 0.0 }",
        "{ x = 0.05, y = 1.90, theta = 0.0 }",
    ] {
        let e = arm_case1_with("[1.5, 1.5]", base).unwrap_err();
        assert!(e.contains("plant.base"), "{e}");
        assert!(e.contains("is inside the safe set"), "{e}");
        assert!(e.contains("reaches 0.000 to 3.000 m"), "{e}");
    }
}

#[test]
fn a_safe_set_beyond_the_reach_is_refused() {
    let e = arm_case1_with("[0.6, 0.5]", "{ x = 1.6, y = 1.0, theta = 0.0 }").unwrap_err();
    assert!(e.contains("plant.links"), "{e}");
}

#[test]
fn a_sampled_camera_with_an_arm_is_refused() {
    let source = presets::get("arm-case1")
        .unwrap()
        .replace("[start]", "[camera]\nrate = 30.0\n\n[start]");
    let e = match AnyScenario::from_toml(&source) {
        Ok(AnyScenario::Planar(s)) => s.simulation().map(|_| ()).unwrap_err().to_string(),
        Ok(AnyScenario::Stereo(_)) => unreachable!(),
        Err(e) => e.to_string(),
    };
    assert!(e.contains("camera.rate") && e.contains("arm"), "{e}");
}
