//! The Panda presets on the command line: listed by `fovservo scenarios`,
//! shown, simulated and compared in the stereo scenarios' layout, and
//! refused with a pointer to those commands by the ones that take TOML
//! scenarios only.

mod common;
use common::{run as fovservo, run_ok, words};

fn scratch(tag: &str) -> std::path::PathBuf {
    common::scratch("cli", &format!("panda-{tag}"))
}

#[test]
fn panda_presets_are_listed_shown_and_refused_where_a_toml_is_needed() {
    let dir = scratch("list");
    let listing = run_ok(&["scenarios"], &dir);
    for name in ["panda-stereo", "panda-stereo-sampled"] {
        assert!(listing.contains(name), "{listing}");
        let text = run_ok(&["scenarios", "show", name], &dir);
        assert!(text.contains("cannot be loaded back"), "{text}");
        assert!(text.contains("rank_floor = 0.05"), "{text}");
        assert_eq!(
            text.contains("kind = \"predictive\""),
            name.ends_with("sampled"),
            "{text}"
        );
        // A command that takes TOML scenarios only points to the Panda's.
        for args in [
            vec!["robustness", name, "--error", "focal"],
            vec!["check-rig", name],
            vec!["eval", name],
        ] {
            let out = fovservo(&args, &dir);
            assert_eq!(out.status.code(), Some(2), "{args:?}");
            let err = String::from_utf8_lossy(&out.stderr);
            assert!(
                err.contains(&format!("fovservo compare {name}")),
                "{args:?}: {err}"
            );
        }
        let out = fovservo(&["compare", name, "--set", "controller.alpha=5"], &dir);
        assert_eq!(out.status.code(), Some(2));
        assert!(String::from_utf8_lossy(&out.stderr).contains("--set controller.alpha=5"));
        let out = fovservo(&["compare", name, "--max-speed", "0.5"], &dir);
        assert_eq!(out.status.code(), Some(2));
        assert!(String::from_utf8_lossy(&out.stderr).contains("--max-speed 0.5"));
    }
}

#[test]
fn a_misspelt_preset_lists_the_panda_presets_too() {
    let dir = scratch("misspelt");
    let out = fovservo(&["simulate", "panda-stero"], &dir);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("paper-case1") && err.contains("panda-stereo-sampled"),
        "{err}"
    );
}

#[test]
fn panda_stereo_simulates_and_compares_three_laws_in_the_stereo_layout() {
    let dir = scratch("run");
    let out = fovservo(
        &["simulate", "panda-stereo", "--no-plots", "--out", "sim", "--json"],
        &dir,
    );
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("sim/summary.json")).unwrap()).unwrap();
    let runs = summary["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 4);
    for r in runs {
        assert_eq!(r["controller"], "nf-second-order");
        assert_eq!(r["outcome"], "converged", "{r}");
        assert_eq!(r["metrics"]["certificate"]["held"], true);
        assert!(r["panda"]["min_sigma_min_of_feature_jacobian"].as_f64().unwrap() >= 0.05);
    }
    let trace = std::fs::read_to_string(dir.join("sim/trace.csv")).unwrap();
    assert!(
        trace.starts_with("run,controller,start,t,x1,x2,x3,"),
        "{}",
        &trace[..80]
    );
    let table = run_ok(
        &words("compare panda-stereo --starts random:1 --space image --no-plots --out cmp"),
        &dir,
    );
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("cmp/compare.json")).unwrap()).unwrap();
    let names: Vec<&str> = report["controllers"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["nf-second-order", "classical-pd", "cbf-qp"]);
    for c in report["controllers"].as_array().unwrap() {
        assert_eq!(c["total"], 1);
        assert_eq!(c["outcomes"]["converged"], 1, "{c}");
        assert_eq!(c["singular"], 0);
        assert!(
            table.contains(&format!("| {} |", c["name"].as_str().unwrap())),
            "{table}"
        );
    }
    assert!(report["controllers"][2]["failed_solves"]["fallback"].is_string());
    assert!(report["controllers"][1]["failed_solves"].is_null());
    // The shared table of every rig, with the Panda's own columns after it.
    assert!(table.contains("| controller | starts | converged % |"), "{table}");
    assert!(
        table.contains("| of them singular | least FOV margin [px] |"),
        "{table}"
    );
    assert!(dir.join("cmp/compare.md").exists());
}

/// `sweep` of a Panda preset writes through the sweep of every rig: the
/// shared `starts.csv` columns (the marker's start and image, then the
/// shared outcome columns) with the arm's appended, and the shared
/// `summary.json` keys with the arm's totals under `panda`; the starts are
/// `compare`'s.
#[test]
fn panda_sweep_writes_the_shared_layout_with_the_arms_columns_appended() {
    use fovservo_sim::arm::preset::{PandaRow, PANDA_COLUMNS};
    use fovservo_sim::sweep::{read_rows, Row, SweepRow};
    let dir = scratch("sweep");
    let text = run_ok(&words("sweep panda-stereo --starts random:1 --out sw"), &dir);
    assert!(text.contains("1 starts:  converged 1 (100.00%)"), "{text}");
    assert!(text.contains("singular: 0 starts stopped"), "{text}");
    let csv = std::fs::read_to_string(dir.join("sw/starts.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    let shared = Row::<3>::header();
    assert!(
        header.starts_with(&format!("{shared},{}", PANDA_COLUMNS.join(","))),
        "{header}"
    );
    assert!(header.ends_with(",peak_torque6,peak_torque7"), "{header}");
    let mut rows = Vec::new();
    read_rows::<PandaRow>(csv.as_bytes(), |_, r| {
        rows.push(r);
        Ok(())
    })
    .unwrap();
    assert_eq!(rows.len(), 1);
    let r = rows[0];
    assert_eq!(r.index(), 0);
    assert!(
        !r.singular && r.min_margin_px > 0.0 && r.min_sigma > 0.05,
        "{r:?}"
    );
    assert_eq!(r.record().len(), PandaRow::columns().len());
    let summary = common::read_json(&dir.join("sw/summary.json"));
    let planar = common::read_json(&{
        run_ok(
            &words("sweep paper-case1 --starts random:2 --no-plots --quiet --out p"),
            &dir,
        );
        dir.join("p/summary.json")
    });
    let keys = |v: &serde_json::Value| v.as_object().unwrap().keys().cloned().collect::<Vec<_>>();
    let mut expected = keys(&planar);
    expected.push("panda".into());
    assert_eq!(keys(&summary), expected);
    assert_eq!(keys(&summary["sweep"]), keys(&planar["sweep"]));
    assert_eq!(summary["total"], 1);
    assert_eq!(summary["outcomes"]["converged"], 1);
    assert_eq!(summary["sweep"]["controller"], "nf-second-order");
    assert_eq!(summary["panda"]["singular"], 0);
    assert_eq!(summary["panda"]["peak_torque_nm"].as_array().unwrap().len(), 7);
    // The same start as `compare` draws.
    run_ok(
        &words(
            "compare panda-stereo --starts random:1 --controllers nf-second-order --no-plots --quiet --out c",
        ),
        &dir,
    );
    let compare = common::read_json(&dir.join("c/compare.json"));
    let nf = &compare["controllers"][0];
    assert_eq!(
        nf["time_to_converge"]["p50"], summary["time_to_converge"]["p50"],
        "{nf}"
    );
}
