//! What the command-line test files share: the binary, a fresh scratch
//! folder, a run's stderr, a JSON file, an argument list written as one
//! string. Each test file uses some of them.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};

use serde_json::Value;

/// The `fovservo` binary under test.
pub fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_fovservo"))
}

/// `fovservo args…` run to its end in `cwd`.
pub fn run(args: &[&str], cwd: &Path) -> Output {
    bin().args(args).current_dir(cwd).output().unwrap()
}

/// `fovservo args…` started in `cwd` with stdout to `stdout` and stderr
/// piped.
pub fn spawn(args: &[&str], cwd: &Path, stdout: Stdio) -> Child {
    bin()
        .args(args)
        .current_dir(cwd)
        .stdout(stdout)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// An empty folder `fovservo-<suite>-<pid>-<name>` in the temporary folder.
pub fn scratch(suite: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("fovservo-{suite}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The JSON file at `path`.
pub fn read_json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// An argument list written as one string, split at the spaces.
pub fn words(args: &str) -> Vec<&str> {
    args.split(' ').collect()
}

/// Sends `sig` (`-INT`, `-TERM`) to `child`.
pub fn signal(child: &Child, sig: &str) {
    let status = Command::new("kill")
        .args([sig, &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
}

/// Each of the space-separated `names` is a file in `dir`.
pub fn assert_files(dir: &Path, names: &str) {
    for f in names.split(' ') {
        assert!(dir.join(f).is_file(), "{f} missing in {}", dir.display());
    }
}

/// `fovservo args…` run to its end in `cwd`, which must succeed (else the
/// test fails with its stderr); its stdout.
pub fn run_ok(args: &[&str], cwd: &Path) -> String {
    let o = run(args, cwd);
    assert!(o.status.success(), "{}", stderr(&o));
    String::from_utf8(o.stdout).unwrap()
}
