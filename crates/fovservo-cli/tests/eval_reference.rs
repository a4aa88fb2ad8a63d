//! `fovservo eval` reproduces every reference vector (through the binary,
//! from generated scenario files).

use std::io::Write;
use std::process::{Command, Stdio};

use serde_json::Value;

/// Relative tolerance (as in the core's reference test).
const REL_TOL: f64 = 1e-9;
/// Absolute floor for quantities that are zero at the goal.
const ABS_TOL: f64 = 1e-12;

fn reference() -> Value {
    serde_json::from_str(include_str!("../../fovservo/tests/data/public.json")).unwrap()
}

/// The eval output keys compared with the reference outputs, by case
/// (shared with the Python package's test).
fn eval_keys() -> Value {
    serde_json::from_str(include_str!("../../fovservo/tests/data/eval_keys.json")).unwrap()
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap()
}

/// The scenario TOML for a reference parameter set.
fn scenario(case: &str, p: &Value) -> String {
    let goal = format!("[goal]\nimage = {}\n", p["goal_y"]);
    match case {
        "case1" => format!(
            "[rig]\nkind = \"parallel\"\nbaseline = {}\nfov = [{}, {}]\n[nav]\nkind = \"chain\"\nk = {}\ncollar = {}\n{goal}",
            p["delta"], p["ymin"], p["ymax"], p["k"], p["rho"]
        ),
        "case2" => format!(
            "[rig]\nkind = \"orthogonal\"\nbaseline = {}\nfov = [{}, {}]\n[nav]\nkind = \"box\"\ngain = {}\n{goal}",
            p["delta"], p["ymin"], p["ymax"], p["K"]
        ),
        "general" => {
            let mut s = String::from("[rig]\nkind = \"general\"\n");
            for i in 0..2 {
                let c = &p["cameras"][i];
                s += &format!(
                    "[[rig.camera]]\ncam_from_world = {{ theta = {}, tx = {}, ty = {} }}\nfov = [{}, {}]\n",
                    c["theta"], c["tx"], c["ty"], p["ymin"][i], p["ymax"][i]
                );
            }
            s + &format!("[nav]\nkind = \"box\"\ngain = {}\n{goal}", p["K"])
        }
        "chain" => format!(
            "[nav]\nkind = \"chain\"\nlower = {}\nupper = {}\ncollars = {}\nk = {}\n{goal}",
            p["ymin"], p["ymax"], p["rho"], p["k"]
        ),
        _ => unreachable!(),
    }
}

fn run_eval(toml: &str, lines: &[String], hessian: bool) -> (Vec<Value>, i32) {
    let dir = std::env::temp_dir().join(format!("fovservo-eval-{}-{}", std::process::id(), rand_suffix()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("s.toml");
    std::fs::write(&path, toml).unwrap();
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_fovservo"));
    cmd.arg("eval").arg(&path);
    if hessian {
        cmd.arg("--hessian");
    }
    let mut child = cmd
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(lines.join("\n").as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    std::fs::remove_dir_all(&dir).ok();
    assert!(out.status.code().is_some(), "killed");
    let values = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    (values, out.status.code().unwrap())
}

fn rand_suffix() -> u64 {
    use std::sync::atomic::{AtomicU64, Ordering};
    static N: AtomicU64 = AtomicU64::new(0);
    N.fetch_add(1, Ordering::Relaxed)
}

fn close(got: &Value, want: &Value, what: &str, failures: &mut Vec<String>) {
    match (got, want) {
        (Value::Array(g), Value::Array(w)) => {
            assert_eq!(g.len(), w.len(), "{what}");
            for (i, (a, b)) in g.iter().zip(w).enumerate() {
                close(a, b, &format!("{what}[{i}]"), failures);
            }
        }
        _ => {
            let (g, w) = (f(got), f(want));
            if (g - w).abs() > REL_TOL * w.abs() + ABS_TOL {
                failures.push(format!("{what}: got {g:e}, want {w:e}"));
            }
        }
    }
}

#[test]
fn eval_matches_every_reference_vector() {
    let data = reference();
    let keys = eval_keys();
    let mut failures = Vec::new();
    let mut compared = 0;
    for set in data["param_sets"].as_array().unwrap() {
        let id = set["id"].as_str().unwrap();
        let case = set["case"].as_str().unwrap();
        let vectors: Vec<&Value> = data["vectors"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|v| v["param_set"] == set["id"])
            .collect();
        let input_key = if case == "chain" { "y" } else { "x" };
        let lines: Vec<String> = vectors
            .iter()
            .map(|v| format!("{{\"{input_key}\": {}}}", v["inputs"][input_key]))
            .collect();
        let (out, code) = run_eval(&scenario(case, &set["params"]), &lines, true);
        assert_eq!(code, 0, "{id}");
        assert_eq!(out.len(), vectors.len());
        for (got, v) in out.iter().zip(&vectors) {
            let vid = v["id"].as_str().unwrap();
            let o = &v["outputs"];
            assert!(got["error"].is_null(), "{vid}: {}", got["error"]);
            let pairs = keys[if case == "chain" { "chain" } else { "rig" }]
                .as_array()
                .unwrap();
            for pair in pairs {
                let (mine, theirs) = (pair[0].as_str().unwrap(), pair[1].as_str().unwrap());
                close(&got[mine], &o[theirs], &format!("{vid} {mine}"), &mut failures);
                compared += 1;
            }
            let visible = if case == "chain" {
                Value::Null
            } else {
                Value::Bool(true)
            };
            assert_eq!(got["visible"], visible, "{vid}");
        }
        // The Hessians at the goal, by evaluating at the goal image.
        let goal_line = format!("{{\"y\": {}}}", set["params"]["goal_y"]);
        let (out, _) = run_eval(&scenario(case, &set["params"]), &[goal_line], true);
        close(
            &out[0]["hess_phi_image"],
            &set["goal"]["hess_y_phitilde_goal"],
            &format!("{id} hess_y"),
            &mut failures,
        );
        if case != "chain" {
            close(
                &out[0]["hess_phi_task"],
                &set["goal"]["hess_x_phi_goal"],
                &format!("{id} hess_x"),
                &mut failures,
            );
        }
        assert!(out[0]["phi"].as_f64().unwrap().abs() < ABS_TOL);
    }
    assert!(compared > 700, "{compared}");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn invalid_lines_get_an_error_and_a_nonzero_exit() {
    let toml = fovservo_sim::presets::get("case1-paper").unwrap();
    let lines = [
        "{\"x\": [0.3, 3.0]}",
        "not json",
        "{\"x\": [1]}",
        "{\"z\": [1, 2]}",
        "[1, 2]",
        "{\"x\": [0.3, 3.0], \"y\": [0.1, 0.2]}",
        "{\"x\": [\"a\", 1]}",
        "{\"y\": [0.2, 0.1]}",
        "{\"x\": [0.0, -3.0]}",
    ]
    .map(String::from);
    let (out, code) = run_eval(toml, &lines, false);
    assert_eq!(code, 1);
    assert_eq!(out.len(), lines.len());
    assert!(out[0]["error"].is_null());
    for o in &out[1..7] {
        assert!(o["error"].as_str().unwrap().starts_with("line "), "{o}");
    }
    // Valid input outside the domain: fields null, error says why.
    assert!(
        out[7]["phi"].is_null() && out[7]["error"].is_string(),
        "{}",
        out[7]
    );
    assert!(out[8]["error"].as_str().unwrap().contains("behind"), "{}", out[8]);
}

#[test]
fn bad_scenario_exits_2_with_the_key() {
    let out = Command::new(env!("CARGO_BIN_EXE_fovservo"))
        .args(["eval", "no-such-preset"])
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("paper-case1"), "{err}");
}
