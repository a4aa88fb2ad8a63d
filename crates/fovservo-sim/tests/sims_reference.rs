//! The reference closed loops (scipy DOP853, rtol 1e-11) reproduced by the
//! simulator: states at t = 1, 5, T and FOV exit times.

use fovservo_sim::{Sample, Scenario};
use serde_json::Value;

mod common {
    pub mod reference_scenario;
}
use common::reference_scenario::scenario_for;

/// Asked of states by the issue (the reference's own error is ≤ 1e-10).
const STATE_TOL: f64 = 1e-6;
/// Event times: the issue asks 1e-5 of the reference comparison and 1e-6 of
/// event location; the reference's own error is ≤ 1e-10, so 1e-6 is asked.
const EXIT_TOL: f64 = 1e-6;

fn reference() -> Value {
    serde_json::from_str(include_str!("../../fovservo/tests/data/sims_public.json")).unwrap()
}

fn num(v: &Value) -> f64 {
    v.as_f64().unwrap()
}

fn check_run(run: &Value, failures: &mut Vec<String>) {
    let id = run["id"].as_str().unwrap();
    let scenario = Scenario::from_toml(&scenario_for(run)).unwrap_or_else(|e| panic!("{id}: {e}"));
    let sim = scenario.simulation().unwrap_or_else(|e| panic!("{id}: {e}"));
    let mut trace: Vec<Sample> = Vec::new();
    let result = sim.closed_loop().run(sim.starts[0], &mut trace).unwrap();
    for (key, state) in run["states"].as_object().unwrap() {
        let t = num(&state["t"]);
        let Some(s) = trace.iter().find(|s| (s.t - t).abs() < 1e-9) else {
            failures.push(format!("{id}: no trace row at t = {t} ({key})"));
            continue;
        };
        for i in 0..2 {
            let want = num(&state["x"][i]);
            if (s.x[i] - want).abs() > STATE_TOL {
                failures.push(format!("{id} {key} x[{i}]: got {} want {want}", s.x[i]));
            }
            if let Some(v) = state.get("v") {
                let want = num(&v[i]);
                if (s.v[i] - want).abs() > STATE_TOL {
                    failures.push(format!("{id} {key} v[{i}]: got {} want {want}", s.v[i]));
                }
            }
        }
    }
    let left = run.get("left_fov").and_then(Value::as_bool).unwrap_or(false);
    match (&result.exit, left) {
        (Some(e), true) => {
            let want = num(&run["exit"]["t"]);
            if (e.t - want).abs() > EXIT_TOL {
                failures.push(format!("{id}: exit at {} want {want}", e.t));
            }
            if e.limit.name() != run["exit"]["which"].as_str().unwrap() {
                failures.push(format!(
                    "{id}: exit limit {} want {}",
                    e.limit, run["exit"]["which"]
                ));
            }
        }
        (None, false) => {}
        (e, _) => failures.push(format!("{id}: exit {e:?}, reference left_fov = {left}")),
    }
}

/// Every run of the reference's list `key` checked, the failures listed.
fn check_runs(key: &str) {
    let data = reference();
    let mut failures = Vec::new();
    for run in data[key].as_array().unwrap() {
        check_run(run, &mut failures);
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn nf_runs_match_the_reference() {
    check_runs("nf_runs");
}

#[test]
fn classical_runs_match_the_reference() {
    check_runs("classical_runs");
}
