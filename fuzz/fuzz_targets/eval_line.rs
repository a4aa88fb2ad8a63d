//! `fovservo eval` input lines: any line gives one JSON object, no panic,
//! no NaN.
#![no_main]

use std::sync::OnceLock;

use libfuzzer_sys::fuzz_target;

fn models() -> &'static Vec<fovservo_sim::Model> {
    static MODELS: OnceLock<Vec<fovservo_sim::Model>> = OnceLock::new();
    MODELS.get_or_init(|| {
        let chain = "[nav]\nkind = \"chain\"\nlower = -1.0\nupper = 1.0\ncollars = [0.05, 0.1, 0.1, 0.05]\nk = 5.0\n[goal]\nimage = [-0.5, 0.0, 0.4]\n";
        ["paper-case1", "paper-case2", "general-quad"]
            .iter()
            .map(|p| fovservo_sim::Scenario::load(p).unwrap().model)
            .chain(std::iter::once(fovservo_sim::Scenario::from_toml(chain).unwrap().model))
            .collect()
    })
}

fuzz_target!(|data: &[u8]| {
    let line = String::from_utf8_lossy(data);
    for model in models() {
        for hessian in [false, true] {
            let (out, _) = fovservo_cli::cmd::eval::evaluate_line(model, &line, hessian);
            assert!(!out.contains('\n'));
            let v: serde_json::Value = serde_json::from_str(&out).expect("output is JSON");
            assert!(v.is_object());
        }
    }
});
