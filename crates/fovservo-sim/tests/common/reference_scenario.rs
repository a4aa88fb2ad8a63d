//! The scenario file for a reference closed loop (shared by the library and
//! command-line reference tests): `stop_on_goal = false`, `sample_dt = 0.5`;
//! the classical runs, which carry no NF parameters, omit `[nav]`.

use serde_json::Value;

/// A scenario file reproducing reference run `run`.
pub fn scenario_for(run: &Value) -> String {
    let p = &run["params"];
    let law = run["law"].as_str().unwrap();
    let rig = if run["case"] == "case1" {
        format!(
            "[rig]\nkind = \"parallel\"\nbaseline = {}\nfov = [{}, {}]\n",
            p["delta"], p["ymin"], p["ymax"]
        )
    } else {
        format!(
            "[rig]\nkind = \"orthogonal\"\nbaseline = {}\nfov = [{}, {}]\n",
            p["delta"], p["ymin"], p["ymax"]
        )
    };
    // The classical runs come without NF parameters: their scenarios omit [nav].
    let nav = match (run["case"].as_str().unwrap(), law.starts_with("nf")) {
        ("case1", true) => format!("[nav]\nkind = \"chain\"\nk = {}\ncollar = {}\n", p["k"], p["rho"]),
        ("case2", true) => format!("[nav]\nkind = \"box\"\ngain = {}\n", p["K"]),
        _ => String::new(),
    };
    let (plant, controller) = match law {
        "nf_first_order" => (
            "kind = \"kinematic\"".to_string(),
            "kind = \"nf\"\norder = 1\ngain = 1.0\nmetric = \"identity\"".to_string(),
        ),
        "nf_second_order" => (
            format!("kind = \"point-mass\"\nmass = {}", run["m"]),
            format!(
                "kind = \"nf\"\norder = 2\nalpha = {}\ndamping = {}",
                run["alpha"], run["b"]
            ),
        ),
        "classical_pinv" => (
            "kind = \"kinematic\"".into(),
            format!(
                "kind = \"classical\"\norder = 1\ngain = {}\njacobian = \"current\"",
                run["lambda"]
            ),
        ),
        "classical_transpose" => (
            "kind = \"kinematic\"".into(),
            format!(
                "kind = \"classical\"\norder = 1\ngain = {}\njacobian = \"transpose\"",
                run["lambda"]
            ),
        ),
        "classical_pinv_second_order" => (
            format!("kind = \"point-mass\"\nmass = {}", run["m"]),
            format!(
                "kind = \"classical\"\norder = 2\ngain = {}\njacobian = \"current\"\ndamping = {}",
                run["lambda"], run["b"]
            ),
        ),
        other => panic!("{other}"),
    };
    format!(
        "{rig}{nav}[goal]\nimage = {}\n[plant]\n{plant}\n[controller]\n{controller}\n[start]\npoint = {}\n[sim]\nt_end = {}\nsample_dt = 0.5\nstop_on_goal = false\n",
        p["goal_y"], run["x0"], run["T"]
    )
}
