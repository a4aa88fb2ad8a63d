//! `fovservo scenarios show NAME` prints the goal as a world point
//! (`goal.point`) wherever the preset has a rig, the same goal as the
//! preset's (issue 15: no image coordinates with a comment that goes stale).

use std::process::Command;

#[test]
fn every_rig_preset_is_shown_with_its_goal_as_a_world_point() {
    for name in fovservo_sim::presets::names() {
        let o = Command::new(env!("CARGO_BIN_EXE_fovservo"))
            .args(["scenarios", "show", name])
            .output()
            .unwrap();
        assert!(o.status.success(), "{name}");
        let shown = String::from_utf8(o.stdout).unwrap();
        let goal: Vec<&str> = shown
            .lines()
            .skip_while(|l| !l.starts_with("[goal]"))
            .skip(1)
            .take_while(|l| !l.starts_with('['))
            .collect();
        let preset = fovservo_sim::AnyScenario::from_toml(fovservo_sim::presets::get(name).unwrap()).unwrap();
        let again = fovservo_sim::AnyScenario::from_toml(&shown)
            .unwrap_or_else(|e| panic!("{name}: the shown TOML does not load: {e}"));
        match (preset, again) {
            (fovservo_sim::AnyScenario::Planar(a), fovservo_sim::AnyScenario::Planar(b)) => {
                if a.model.rig().is_none() {
                    continue;
                }
                assert!(
                    goal.iter().any(|l| l.starts_with("point ="))
                        && !goal.iter().any(|l| l.starts_with("image")),
                    "{name}: {goal:?}"
                );
                let (ya, yb) = (a.model.goal_image().unwrap(), b.model.goal_image().unwrap());
                assert!((ya - yb).norm() <= 1e-12, "{name}: {ya} vs {yb}");
            }
            (fovservo_sim::AnyScenario::Stereo(_), fovservo_sim::AnyScenario::Stereo(_)) => {
                assert!(goal.iter().any(|l| l.starts_with("point =")), "{name}: {goal:?}");
            }
            _ => panic!("{name}: the shown TOML is another kind of scenario"),
        }
    }
}
