//! The Slurm example for real: a one-node cluster on loopback runs a 4-task
//! array sweep, and the merged shards equal the unsharded sweep bit for bit
//! (`examples/slurm/demo.sh`). Skipped, with the reason, where Slurm cannot
//! start (not installed, not root).

use std::process::Command;

/// `demo.sh`'s exit code when this machine cannot run the cluster.
const CANNOT_RUN: i32 = 77;

#[test]
fn an_array_sweep_on_a_one_node_cluster_merges_to_the_unsharded_result() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let demo = root.join("examples/slurm/demo.sh");
    let o = Command::new("bash")
        .arg(&demo)
        .args(["paper-case2", "random:200"])
        .env("FOVSERVO", env!("CARGO_BIN_EXE_fovservo"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    if o.status.code() == Some(CANNOT_RUN) {
        eprintln!("skipped: Slurm cannot run here: {}", stderr.trim());
        return;
    }
    assert!(
        o.status.success(),
        "{}{stderr}",
        String::from_utf8_lossy(&o.stdout)
    );
    assert!(String::from_utf8_lossy(&o.stdout).contains("identical to the unsharded sweep"));
}
