//! Sweeps: sharding merges to the unsharded result bit for bit; an
//! interrupted sweep writes whole files of what it did and exits non-zero.

use std::path::{Path, PathBuf};
use std::process::Stdio;

use serde_json::Value;

mod common;
use common::{read_json, run, signal, spawn, stderr, words};

fn scratch(name: &str) -> PathBuf {
    common::scratch("sweep", name)
}

fn sweep(dir: &Path, out: &str, extra: &[&str]) {
    let mut args = words("sweep paper-case2 --starts random:300 --seed 5 --quiet --no-plots --out");
    args.push(out);
    args.extend(extra);
    let o = run(&args, dir);
    assert!(o.status.success(), "{}", stderr(&o));
}

/// summary.json without the fields that are timings.
fn summary(path: &Path) -> Value {
    let mut v = read_json(path);
    let o = v.as_object_mut().unwrap();
    o.remove("elapsed_s");
    o.remove("starts_per_second");
    v
}

#[test]
fn merged_shards_equal_the_unsharded_sweep_bit_for_bit() {
    let dir = scratch("shards");
    sweep(&dir, "whole", &[]);
    for i in 1..=3 {
        sweep(&dir, &format!("s{i}"), &["--shard", &format!("{i}/3")]);
    }
    // Merge out of order.
    let o = run(&words("merge s3 s1 s2 --out merged --quiet --no-plots"), &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let a = std::fs::read(dir.join("whole/starts.csv")).unwrap();
    let b = std::fs::read(dir.join("merged/starts.csv")).unwrap();
    assert!(a == b, "starts.csv differ");
    assert_eq!(
        summary(&dir.join("whole/summary.json")),
        summary(&dir.join("merged/summary.json"))
    );
    let s = summary(&dir.join("whole/summary.json"));
    assert_eq!(s["total"], 300);
    assert_eq!(s["outcomes"]["left_fov"], 0);
    // Overlapping or foreign shards are refused.
    let o = run(&words("merge s1 s1 --out bad --no-plots"), &dir);
    assert_eq!(o.status.code(), Some(2));
    sweep(&dir, "other", &["--space", "image", "--shard", "2/3"]);
    let o = run(&words("merge s1 other --out bad --no-plots"), &dir);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("different sweeps"));
}

#[test]
fn an_interrupted_sweep_writes_what_is_done_and_exits_non_zero() {
    let dir = scratch("interrupt");
    let args = words("sweep case1-paper --starts random:2000000 --quiet --no-plots --out o");
    let child = spawn(&args, &dir, Stdio::null());
    std::thread::sleep(std::time::Duration::from_millis(2500));
    signal(&child, "-INT");
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(130), "{}", stderr(&out));
    let csv = std::fs::read_to_string(dir.join("o/starts.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert!(!rows.is_empty());
    for l in &rows {
        fovservo_sim::sweep::Row::<2>::from_csv(l).unwrap();
    }
    let s = summary(&dir.join("o/summary.json"));
    assert_eq!(s["interrupted"], true);
    assert_eq!(s["total"].as_u64().unwrap() as usize, rows.len());
    assert!(rows.len() < 2_000_000);
    // No temporary file left: the hidden files are the lock and manifest.
    assert!(std::fs::read_dir(dir.join("o")).unwrap().all(|e| {
        let n = e.unwrap().file_name().to_string_lossy().into_owned();
        !n.starts_with('.') || n == ".fovservo.lock" || n == ".fovservo-files"
    }));
}

#[test]
fn bad_sweep_arguments_exit_2() {
    let dir = scratch("args");
    for args in [
        vec!["sweep", "paper-case2", "--starts", "many"],
        vec!["sweep", "paper-case2", "--starts", "random:0"],
        vec!["sweep", "paper-case2", "--shard", "4/3"],
        vec!["sweep", "paper-case2", "--max-speed", "1.0"],
    ] {
        let o = run(&args, &dir);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        assert!(!stderr(&o).is_empty());
    }
}
