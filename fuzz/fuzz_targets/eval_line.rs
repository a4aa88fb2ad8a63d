//! `fovservo eval` input lines: any line gives one JSON object, no panic,
//! no NaN.
#![no_main]

use std::sync::OnceLock;

use libfuzzer_sys::fuzz_target;

fn models() -> &'static Vec<fovservo_sim::Model> {
    static MODELS: OnceLock<Vec<fovservo_sim::Model>> = OnceLock::new();
    MODELS.get_or_init(|| {
        let chain = "[nav]\nkind = \"chain\"\nlower = -1.0\nupper = 1.0\ncollars = [0.05, 0.1, 0.1, 0.05]\nk = 5.0\n[goal]\nimage = [-0.5, 0.0, 0.4]\n";
        ["paper-case1", "paper-case2", "general-quad"]
            .iter()
            .map(|p| fovservo_sim::Scenario::load(p).unwrap().model)
            .chain(std::iter::once(fovservo_sim::Scenario::from_toml(chain).unwrap().model))
            .collect()
    })
}

fn stereo() -> &'static Vec<fovservo::stereo::StereoPullback> {
    static STEREO: OnceLock<Vec<fovservo::stereo::StereoPullback>> = OnceLock::new();
    STEREO.get_or_init(|| {
        let basic = fovservo_sim::presets::get("stereo-basic").unwrap();
        let posed = basic
            .replace(
                "[nav]",
                "pose = { position = [0.0, 0.0, 0.0], rotation = [0.1, 0.2, 0.3] }\n[nav]",
            )
            .replace("point = [0.0, 0.05, 1.0]", "image = [-0.1, 0.1, 0.05]");
        [basic.to_string(), posed]
            .iter()
            .map(|src| match fovservo_sim::AnyScenario::from_toml(src).unwrap() {
                fovservo_sim::AnyScenario::Stereo(s) => s.model,
                fovservo_sim::AnyScenario::Planar(_) => unreachable!(),
            })
            .collect()
    })
}

/// One output of `eval`: a single line holding one JSON object.
fn check_output(out: &str) {
    assert!(!out.contains('\n'));
    let v: serde_json::Value = serde_json::from_str(out).expect("output is JSON");
    assert!(v.is_object());
}

fuzz_target!(|data: &[u8]| {
    let line = String::from_utf8_lossy(data);
    for phi in stereo() {
        for hessian in [false, true] {
            check_output(&fovservo_cli::cmd::eval::evaluate_stereo_line(phi, &line, hessian).0);
        }
    }
    for model in models() {
        for hessian in [false, true] {
            check_output(&fovservo_cli::cmd::eval::evaluate_line(model, &line, hessian).0);
        }
    }
});
