//! The command line as a user runs it: simulate, demo, scenarios, errors.

use std::path::PathBuf;

mod common;
use common::{assert_files, read_json, run as fovservo, run_ok, spawn, stderr, words};

fn scratch(name: &str) -> PathBuf {
    common::scratch("cli", name)
}

#[test]
fn simulate_writes_trace_summary_and_plots() {
    let dir = scratch("simulate");
    let out = fovservo(&["simulate", "paper-case2", "--out", "o"], &dir);
    assert!(out.status.success(), "{}", stderr(&out));
    assert_files(
        &dir.join("o"),
        "trace.csv summary.json task.svg task.png image.svg image.png time.svg time.png",
    );
    let csv = std::fs::read_to_string(dir.join("o/trace.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    for col in [
        "run", "start", "t", "x1", "x2", "v1", "v2", "y1", "y2", "phi", "margin", "u1", "u2", "energy",
    ] {
        assert!(
            header.split(',').any(|c| c == col),
            "column {col} missing: {header}"
        );
    }
    // One row every sample_dt from t = 0 (plus the final time).
    let t: Vec<f64> = csv
        .lines()
        .skip(1)
        .filter(|l| l.starts_with("0,"))
        .map(|l| l.split(',').nth(3).unwrap().parse().unwrap())
        .collect();
    assert!(t[0].abs() < 1e-15 && (t[1] - 0.05).abs() < 1e-12);
    let summary: serde_json::Value = read_json(&dir.join("o/summary.json"));
    let runs = summary["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 4);
    for r in runs {
        assert_eq!(r["outcome"], "converged");
        assert!(r["exit"].is_null());
        for k in ["t", "x", "v", "y", "phi"] {
            assert!(!r["final"][k].is_null(), "final.{k}");
        }
    }
    // No temporary files left behind: the hidden files are the folder's
    // lock and the manifest of the run's files.
    let hidden: Vec<String> = std::fs::read_dir(dir.join("o"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(
        hidden
            .iter()
            .all(|n| n == ".fovservo.lock" || n == ".fovservo-files"),
        "{hidden:?}"
    );
    let manifest = std::fs::read_to_string(dir.join("o/.fovservo-files")).unwrap();
    assert!(manifest.lines().any(|l| l == "trace.csv"), "{manifest}");
    // The PNGs have text (the embedded font works): dark pixels in the title band.
    for f in ["task.png", "image.png", "time.png"] {
        let img = image::open(dir.join("o").join(f)).unwrap().to_rgb8();
        let dark = (0..img.width())
            .flat_map(|x| (0..30).map(move |y| (x, y)))
            .filter(|&(x, y)| img.get_pixel(x, y).0.iter().all(|&c| c < 100))
            .count();
        assert!(dark > 100, "{f}: only {dark} dark pixels in the title band");
    }
}

#[test]
fn invalid_scenario_exits_2_and_writes_nothing() {
    let dir = scratch("invalid");
    let src = fovservo_sim::presets::get("case1-paper")
        .unwrap()
        .replace("k = 4.0", "k = 2.0");
    std::fs::write(dir.join("bad.toml"), src).unwrap();
    let out = fovservo(&["simulate", "bad.toml", "--out", "o"], &dir);
    assert_eq!(out.status.code(), Some(2));
    let err = stderr(&out);
    assert!(
        err.contains("nav.k") && err.contains("2") && err.contains("line"),
        "{err}"
    );
    assert!(!dir.join("o").exists());
    let out = fovservo(
        &words("simulate case1-paper --set controller.alpha=-1 --out o"),
        &dir,
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("controller.alpha"));
    assert!(!dir.join("o").exists());
}

#[test]
fn presets_round_trip_through_scenarios_show() {
    let dir = scratch("presets");
    let listing = run_ok(&["scenarios"], &dir);
    for name in fovservo_sim::presets::names() {
        assert!(listing.contains(name));
        let out = fovservo(&["scenarios", "show", name], &dir);
        let text = String::from_utf8(out.stdout).unwrap();
        // The preset as it is, but for a goal image shown as its world point
        // (tests/scenarios_show.rs checks that it is the same goal).
        let preset = fovservo_sim::presets::get(name).unwrap();
        assert_eq!(text, fovservo_cli::cmd::scenarios::with_goal_point(preset));
        let path = dir.join(format!("{name}.toml"));
        std::fs::write(&path, &text).unwrap();
        let file_of = |s: fovservo_sim::AnyScenario| match s {
            fovservo_sim::AnyScenario::Planar(s) => s.file,
            fovservo_sim::AnyScenario::Stereo(s) => s.file,
        };
        let a = fovservo_sim::AnyScenario::load(path.to_str().unwrap()).unwrap();
        let b = fovservo_sim::AnyScenario::load(name).unwrap();
        let (mut a, b) = (file_of(a), file_of(b));
        a.goal = b.goal.clone();
        assert_eq!(a, b);
    }
    assert_eq!(
        fovservo(&["scenarios", "show", "nope"], &dir).status.code(),
        Some(2)
    );
}

#[test]
fn demo_runs_with_no_arguments() {
    let dir = scratch("demo");
    let text = run_ok(&["demo"], &dir);
    assert!(
        text.contains("nf-second-order") && text.contains("classical-pd") && text.contains("cbf-qp"),
        "{text}"
    );
    assert!(dir.join("fovservo-out/demo/summary.json").is_file());
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("fovservo-out/demo/summary.json")).unwrap())
            .unwrap();
    for r in summary["runs"].as_array().unwrap() {
        if r["controller"] == "nf-second-order" {
            assert_eq!(r["outcome"], "converged");
        }
    }
}

#[test]
fn json_summary_on_stdout_and_a_closed_pipe_is_not_a_panic() {
    let dir = scratch("json");
    let v: serde_json::Value = serde_json::from_str(&run_ok(
        &["simulate", "general-quad", "--json", "--no-plots", "--out", "o"],
        &dir,
    ))
    .unwrap();
    assert_eq!(v["runs"].as_array().unwrap().len(), 4);
    // `fovservo scenarios show … | head -1`.
    let mut child = spawn(
        &["scenarios", "show", "case1-paper"],
        &dir,
        std::process::Stdio::piped(),
    );
    drop(child.stdout.take());
    let status = child.wait_with_output().unwrap();
    assert!(!String::from_utf8_lossy(&status.stderr).contains("panicked"));
}

#[test]
fn robustness_writes_a_table_and_a_plot() {
    let dir = scratch("robustness");
    run_ok(
        &words("robustness paper-case2 --error baseline --sizes=-0.2,0,0.2 --starts random:50 --out o"),
        &dir,
    );
    let md = std::fs::read_to_string(dir.join("o/robustness.md")).unwrap();
    assert_eq!(
        md.lines()
            .filter(|l| l.contains("nf-first-order") || l.contains("classical-velocity"))
            .count(),
        6,
        "{md}"
    );
    assert_files(
        &dir.join("o"),
        "robustness.csv robustness.json robustness.svg robustness.png",
    );
    let bad = fovservo(
        &["robustness", "paper-case2", "--error", "baseline", "--sizes=-2"],
        &dir,
    );
    assert_eq!(bad.status.code(), Some(2), "a baseline error ≤ −1 is refused");
}

#[test]
fn check_rig_certifies_a_good_rig_and_explains_four_bad_ones() {
    let dir = scratch("check-rig");
    let text = run_ok(
        &["check-rig", "general-quad", "--flows", "500", "--out", "o"],
        &dir,
    );
    assert!(!text.contains("FAILS") && text.contains("numerically"), "{text}");
    assert!(dir.join("o/check_rig.png").is_file());
    let bad = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bad-rigs");
    for (file, expect) in [
        (
            "non-compact.toml",
            vec![
                "1. V is compact (bounded, non-empty interior): FAILS",
                "unbounded",
            ],
        ),
        (
            "pinhole-line.toml",
            vec![
                "3. the line through the pinholes",
                "misses V (so det Dc ≠ 0 on V and c is injective there): FAILS",
                "INSIDE the image box",
            ],
        ),
        (
            "triangle.toml",
            vec![
                "2. V is a quadrilateral",
                "FAILS (3 vertices, 2 of them such crossings)",
                "the pinhole of camera 1",
            ],
        ),
        (
            "facing-away.toml",
            vec![
                "the visible set is empty",
                "1. V is compact (bounded, non-empty interior): FAILS",
            ],
        ),
    ] {
        let out = fovservo(
            &["check-rig", bad.join(file).to_str().unwrap(), "--out", "b"],
            &dir,
        );
        assert_eq!(out.status.code(), Some(1), "{file}");
        let text = String::from_utf8(out.stdout).unwrap();
        for e in expect {
            assert!(text.contains(e), "{file}: expected {e:?} in\n{text}");
        }
        // The same rig with the box NF is refused as a scenario.
        let sim = fovservo(
            &["simulate", bad.join(file).to_str().unwrap(), "--out", "s"],
            &dir,
        );
        assert_eq!(sim.status.code(), Some(2), "{file}");
    }
}

#[test]
fn stereo_scenarios_run_through_simulate_sweep_compare_eval_and_check_rig() {
    let dir = scratch("stereo");
    let out = fovservo(&["simulate", "stereo-basic", "--out", "sim", "--json"], &dir);
    assert!(out.status.success(), "{}", stderr(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v["runs"]
        .as_array()
        .unwrap()
        .iter()
        .all(|r| r["outcome"] == "converged"));
    assert_files(
        &dir.join("sim"),
        "trace.csv summary.json stereo_views.png stereo_images.svg",
    );
    // Every rig's layout, a third coordinate each.
    let csv = std::fs::read_to_string(dir.join("sim/trace.csv")).unwrap();
    assert_eq!(
        csv.lines().next().unwrap(),
        "run,controller,start,t,x1,x2,x3,v1,v2,v3,y1,y2,y3,phi,margin,u1,u2,u3,energy,q1,q2,q3"
    );
    assert_eq!(v["rig"]["kind"], "stereo");
    assert_eq!(v["rig"]["dim"], 3);
    assert!(v["scenario"]["rig"].is_object() && v["scenario_toml"].is_string());
    for r in v["runs"].as_array().unwrap() {
        assert_eq!(r["start"]["point"].as_array().unwrap().len(), 3);
        assert_eq!(r["final"]["x"].as_array().unwrap().len(), 3);
        assert!(r["metrics"]["min_fov_margin"]["y3_max"].is_number(), "{r}");
    }
    let out = fovservo(
        &words("sweep stereo-basic --starts random:300 --out sw --json --no-plots"),
        &dir,
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["outcomes"]["converged"], 300);
    let csv = std::fs::read_to_string(dir.join("sw/starts.csv")).unwrap();
    assert_eq!(csv.lines().count(), 301);
    let out = fovservo(
        &["compare", "stereo-basic", "--starts", "random:6", "--out", "cmp"],
        &dir,
    );
    assert!(out.status.success(), "{}", stderr(&out));
    // The one compare body: the planar files, table, tuning lines and JSON
    // layout, the plots the stereo pair's own.
    assert_files(
        &dir.join("cmp"),
        "compare.json compare.md stereo_views.png stereo_images.png time.png",
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("| controller | starts | converged % |"), "{text}");
    assert!(text.contains("- `classical-velocity`: λ = "), "{text}");
    let planar = fovservo(
        &words("compare case1-kinematic --starts random:6 --out cmp-planar --no-plots"),
        &dir,
    );
    assert!(planar.status.success(), "{}", stderr(&planar));
    let read = |d: &str| -> serde_json::Value { read_json(&dir.join(d).join("compare.json")) };
    let keys = |v: &serde_json::Value| v.as_object().unwrap().keys().cloned().collect::<Vec<_>>();
    let (stereo, planar) = (read("cmp"), read("cmp-planar"));
    assert_eq!(keys(&stereo), keys(&planar));
    assert_eq!(keys(&stereo["controllers"][0]), keys(&planar["controllers"][0]));
    let out = fovservo(
        &words("check-rig stereo-basic --flows 300 --grid 12 --out cr"),
        &dir,
    );
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stdout));
    assert!(String::from_utf8_lossy(&out.stdout).contains("certificate: HOLDS"));
    // A bad stereo key names itself and exits 2.
    let out = fovservo(&["simulate", "stereo-basic", "--set", "nav.k=2.0"], &dir);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("nav.k"));
}

#[test]
fn compare_lists_the_cbf_and_mpc_baselines_with_their_failed_solves() {
    let dir = scratch("compare-baselines");
    let text = run_ok(
        &words("compare case1-kinematic --starts random:4 --no-plots --out o"),
        &dir,
    );
    let json: serde_json::Value = read_json(&dir.join("o/compare.json"));
    let names = controller_names(&json);
    assert_eq!(names, ["nf-first-order", "classical-velocity", "cbf-qp", "mpc"]);
    for c in &json["controllers"].as_array().unwrap()[2..] {
        assert_eq!(c["failed_solves"]["fallback"], "zero velocity", "{c}");
        assert!(c["failed_solves"]["count"].is_u64());
    }
    assert!(json["controllers"][0]["failed_solves"].is_null());
    for name in ["| cbf-qp |", "| mpc |", "failed solves"] {
        assert!(
            text.contains(name),
            "{name} missing from the printed table:\n{text}"
        );
    }
}

#[test]
fn compare_runs_only_the_controllers_named_and_refuses_an_unknown_name() {
    let dir = scratch("compare-controllers");
    let run = |names: &str| {
        let args =
            format!("compare case1-kinematic --starts random:3 --no-plots --controllers {names} --out o");
        fovservo(&words(&args), &dir)
    };
    let out = run("mpc,nf-first-order");
    assert!(out.status.success(), "{}", stderr(&out));
    let json = read_json(&dir.join("o/compare.json"));
    let names = controller_names(&json);
    // In the comparison's order, not the order named.
    assert_eq!(names, ["nf-first-order", "mpc"]);
    let md = std::fs::read_to_string(dir.join("o/compare.md")).unwrap();
    assert!(md.contains("--controllers mpc,nf-first-order`"), "{md}");
    for (names, says) in [
        ("mpcc", "\"mpcc\" is not a controller of this comparison; choose from nf-first-order, classical-velocity, cbf-qp, mpc"),
        ("mpc,mpc", "mpc is named twice"),
    ] {
        let out = run(names);
        assert_eq!(out.status.code(), Some(2), "{names}");
        let err = stderr(&out);
        assert!(err.contains(says), "{names}: {err}");
    }
}

#[test]
fn a_grid_sweep_says_which_lattice_points_are_starts() {
    let dir = scratch("grid-note");
    let text = run_ok(
        &[
            "sweep",
            "paper-case1",
            "--starts",
            "grid:3",
            "--no-plots",
            "--out",
            "o",
        ],
        &dir,
    );
    assert!(
        text.contains("grid:3: the starts are the 2 of the lattice's 4 points that lie inside the safe set"),
        "{text}"
    );
}

/// The controllers' names in a `compare.json`, in its order.
fn controller_names(json: &serde_json::Value) -> Vec<&str> {
    json["controllers"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["name"].as_str().unwrap())
        .collect()
}
