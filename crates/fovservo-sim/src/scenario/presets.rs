//! Built-in scenarios, embedded in the binary so a fresh install has them.

/// (name, TOML source) of every preset.
const PRESETS: &[(&str, &str)] = &[
    ("paper-case1", include_str!("../../presets/paper-case1.toml")),
    ("case1-paper", include_str!("../../presets/case1-paper.toml")),
    ("paper-case2", include_str!("../../presets/paper-case2.toml")),
    ("general-quad", include_str!("../../presets/general-quad.toml")),
    ("arm-case1", include_str!("../../presets/arm-case1.toml")),
    (
        "classical-escape",
        include_str!("../../presets/classical-escape.toml"),
    ),
    (
        "case1-kinematic",
        include_str!("../../presets/case1-kinematic.toml"),
    ),
    ("sampled-case1", include_str!("../../presets/sampled-case1.toml")),
    (
        "sampled-case1-1khz",
        include_str!("../../presets/sampled-case1-1khz.toml"),
    ),
    (
        "sampled-point-mass",
        include_str!("../../presets/sampled-point-mass.toml"),
    ),
    ("stereo-basic", include_str!("../../presets/stereo-basic.toml")),
    (
        "stereo-point-mass",
        include_str!("../../presets/stereo-point-mass.toml"),
    ),
    (
        "stereo-sampled",
        include_str!("../../presets/stereo-sampled.toml"),
    ),
];

/// The names of all presets.
pub fn names() -> Vec<&'static str> {
    PRESETS.iter().map(|(n, _)| *n).collect()
}

/// The TOML source of a preset.
pub fn get(name: &str) -> Option<&'static str> {
    PRESETS.iter().find(|(n, _)| *n == name).map(|(_, s)| *s)
}

/// The one-line description of a preset (its `description` key).
pub fn description(name: &str) -> Option<String> {
    let src = get(name)?;
    let v: toml::Table = toml::from_str(src).ok()?;
    v.get("description")?.as_str().map(str::to_string)
}
