//! The reference closed loops through `fovservo simulate`, as a user would
//! run them: a scenario file per run (`stop_on_goal = false`,
//! `sample_dt = 0.5`), then `trace.csv` and `summary.json` read back.

use std::collections::HashMap;
use std::process::Command;

use serde_json::Value;

#[path = "../../fovservo-sim/tests/common/reference_scenario.rs"]
mod reference_scenario;
use reference_scenario::scenario_for;

/// States at t = 1, 5, T (the tolerance).
const STATE_TOL: f64 = 1e-6;
/// FOV exit times.
const EXIT_TOL: f64 = 1e-5;

#[test]
fn reference_runs_through_the_command_line() {
    let data: Value =
        serde_json::from_str(include_str!("../../fovservo/tests/data/sims_public.json")).unwrap();
    let dir = std::env::temp_dir().join(format!("fovservo-simref-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut failures = Vec::new();
    let runs: Vec<&Value> = data["nf_runs"]
        .as_array()
        .unwrap()
        .iter()
        .chain(data["classical_runs"].as_array().unwrap())
        .collect();
    for run in runs {
        let id = run["id"].as_str().unwrap();
        let path = dir.join(format!("{id}.toml"));
        std::fs::write(&path, scenario_for(run)).unwrap();
        let out_dir = dir.join(id);
        let out = Command::new(env!("CARGO_BIN_EXE_fovservo"))
            .args([
                "simulate",
                path.to_str().unwrap(),
                "--quiet",
                "--no-plots",
                "--out",
                out_dir.to_str().unwrap(),
            ])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{id}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let csv = std::fs::read_to_string(out_dir.join("trace.csv")).unwrap();
        let mut lines = csv.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let col = |name: &str| header.iter().position(|c| *c == name).unwrap();
        let rows: Vec<HashMap<&str, f64>> = lines
            .map(|l| {
                let f: Vec<&str> = l.split(',').collect();
                ["t", "x1", "x2", "v1", "v2"]
                    .iter()
                    .map(|k| (*k, f[col(k)].parse().unwrap()))
                    .collect()
            })
            .collect();
        for (key, state) in run["states"].as_object().unwrap() {
            let t = state["t"].as_f64().unwrap();
            let Some(row) = rows.iter().find(|r| (r["t"] - t).abs() < 1e-9) else {
                failures.push(format!("{id}: no row at t = {t}"));
                continue;
            };
            for (i, k) in ["x1", "x2"].iter().enumerate() {
                let want = state["x"][i].as_f64().unwrap();
                if (row[k] - want).abs() > STATE_TOL {
                    failures.push(format!("{id} {key} {k}: {} vs {want}", row[k]));
                }
            }
            if let Some(v) = state.get("v") {
                for (i, k) in ["v1", "v2"].iter().enumerate() {
                    let want = v[i].as_f64().unwrap();
                    if (row[k] - want).abs() > STATE_TOL {
                        failures.push(format!("{id} {key} {k}: {} vs {want}", row[k]));
                    }
                }
            }
        }
        let summary: Value =
            serde_json::from_str(&std::fs::read_to_string(out_dir.join("summary.json")).unwrap()).unwrap();
        let r = &summary["runs"][0];
        let left = run.get("left_fov").and_then(Value::as_bool).unwrap_or(false);
        if left {
            let want = run["exit"]["t"].as_f64().unwrap();
            assert_eq!(r["outcome"], "left_fov", "{id}");
            let got = r["exit"]["t"].as_f64().unwrap();
            if (got - want).abs() > EXIT_TOL {
                failures.push(format!("{id}: exit at {got}, reference {want}"));
            }
            assert_eq!(r["exit"]["limit"], run["exit"]["which"], "{id}");
        } else {
            assert!(r["exit"].is_null(), "{id}: {}", r["exit"]);
        }
    }
    std::fs::remove_dir_all(&dir).ok();
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
