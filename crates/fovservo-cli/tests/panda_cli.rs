//! The Panda presets on the command line: listed by `fovservo scenarios`,
//! refused with a pointer to `fovservo sweep` by the commands that take TOML
//! scenarios.

use std::path::PathBuf;
use std::process::{Command, Output};

fn fovservo(args: &[&str], cwd: &PathBuf) -> Output {
    Command::new(env!("CARGO_BIN_EXE_fovservo"))
        .args(args)
        .current_dir(cwd)
        .output()
        .unwrap()
}

#[test]
fn panda_presets_are_listed_and_other_commands_point_to_sweep() {
    let dir = std::env::temp_dir().join(format!("fovservo-cli-{}-panda", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let list = fovservo(&["scenarios"], &dir);
    assert!(list.status.success());
    let listing = String::from_utf8(list.stdout).unwrap();
    for name in ["panda-stereo", "panda-stereo-sampled"] {
        assert!(listing.contains(name), "{listing}");
        for args in [
            vec!["scenarios", "show", name],
            vec!["simulate", name],
            vec!["compare", name],
        ] {
            let out = fovservo(&args, &dir);
            assert_eq!(out.status.code(), Some(2), "{args:?}");
            let err = String::from_utf8_lossy(&out.stderr);
            assert!(err.contains(&format!("fovservo sweep {name}")), "{args:?}: {err}");
        }
    }
}
