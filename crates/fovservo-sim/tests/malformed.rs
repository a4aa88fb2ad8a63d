//! Every file in `malformed/` is refused with the error its first line
//! announces (`# expect: <text>`): the key, the value and what is allowed.

use fovservo_sim::{AnyScenario, ScenarioError};

/// Validates everything a file has: the geometry, and the simulation tables
/// when any is present (planar or stereo).
pub fn validate(source: &str) -> Result<(), ScenarioError> {
    let s = AnyScenario::from_toml(source)?;
    let f = match &s {
        AnyScenario::Planar(p) => &p.file,
        AnyScenario::Stereo(p) => &p.file,
    };
    if f.controller.is_some()
        || f.start.is_some()
        || f.plant.is_some()
        || f.camera.is_some()
        || f.sim.is_some()
    {
        match &s {
            AnyScenario::Planar(p) => drop(p.simulation()?),
            AnyScenario::Stereo(p) => drop(p.simulation()?),
        }
    }
    Ok(())
}

#[test]
fn every_malformed_file_gives_its_documented_error() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/malformed");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    assert!(files.len() >= 20, "only {} malformed files", files.len());
    let mut failures = Vec::new();
    for path in &files {
        let source = std::fs::read_to_string(path).unwrap();
        let expect = source
            .lines()
            .next()
            .and_then(|l| l.strip_prefix("# expect: "))
            .unwrap_or_else(|| panic!("{} has no '# expect:' line", path.display()));
        match validate(&source) {
            Ok(()) => failures.push(format!("{}: accepted", path.display())),
            Err(e) => {
                let text = e.to_string();
                if !text.contains(expect) {
                    failures.push(format!("{}: expected {expect:?} in:\n    {text}", path.display()));
                }
                // A key inside a table (not a whole missing table) is located.
                if e.key.contains('.')
                    && e.line.is_none()
                    && source.contains(e.key.rsplit('.').next().unwrap())
                {
                    failures.push(format!("{}: no line for key {}", path.display(), e.key));
                }
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn value_errors_carry_the_line_of_the_key() {
    let src = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/malformed/03_k_too_small.toml"
    ))
    .unwrap();
    let e = validate(&src).unwrap_err();
    let line = src.lines().position(|l| l.starts_with("k = ")).unwrap() + 1;
    assert_eq!(e.line, Some(line), "{e}");
}
