//! Scenario files: parse, validate, build the core objects.
//!
//! A scenario is TOML (every key in `docs/scenario.md`). [`Scenario::from_toml`]
//! parses it strictly (unknown keys and wrong types are errors with line and
//! column) and validates every value into a [`Model`]; an invalid value is a
//! [`ScenarioError`] that names the key, the value, what is allowed, and the
//! line it is on.

mod arm;
mod camera;
mod controller;
mod file;
mod model;
mod nav;
mod plant;
pub mod presets;
mod rig;
mod settings;
mod shield;
mod simulation;
mod start;
mod values;

pub use camera::measurement_error_bound;
pub use file::{
    BaseSection, CalibrationSection, CameraModelSection, ControllerSection, IntrinsicsSection, PlantSection,
    ScalarOrMatrix, ScalarOrPair, SimSection, StartSection,
};
pub use file::{
    CameraSection, GoalSection, NavSection, PoseSection, RigSection, ScenarioFile, StereoIntrinsicsSection,
    StereoPoseSection,
};
pub use model::{ChainModel, Model};
pub use simulation::{AnyLoop, Simulation, StereoLoop, StereoSimulation};
pub use values::short;

use std::fmt;

use fovservo::stereo::StereoPullback;

/// A validated scenario: the file as written and the objects built from it,
/// for either kind of rig (`M`: [`Model`] for the planar rigs and the
/// image-space chain, [`StereoPullback`] for the stereo pair).
#[derive(Debug, Clone)]
pub struct ScenarioOf<M> {
    /// The file as parsed (for echoing into reports).
    pub file: ScenarioFile,
    /// The rig, NF and goal, validated.
    pub model: M,
    /// The source text (for locating keys in errors).
    source: String,
}

/// A validated planar scenario (a planar rig, or an image-space NF alone).
pub type Scenario = ScenarioOf<Model>;

/// The validated simulation of the planar built-in preset `name` (for unit tests).
#[cfg(test)]
pub(crate) fn preset_simulation(name: &str) -> Simulation {
    Scenario::load(name).unwrap().simulation().unwrap()
}

/// A validated stereo scenario.
pub type StereoScenario = ScenarioOf<StereoPullback>;

/// The validated geometry and NF of one kind of rig, and how its
/// simulation tables are built: the per-rig part of [`ScenarioOf`].
pub trait RigModel: Sized {
    /// The validated simulation tables.
    type Simulation;
    /// Validates `[rig]`, `[nav]` and `[goal]`.
    ///
    /// # Errors
    /// A [`ScenarioError`] naming the key.
    fn build(file: &ScenarioFile) -> Result<Self, ScenarioError>;
    /// Validates the simulation tables against the model.
    ///
    /// # Errors
    /// A [`ScenarioError`] naming the key.
    fn simulation(&self, file: &ScenarioFile) -> Result<Self::Simulation, ScenarioError>;
}

impl RigModel for Model {
    type Simulation = Simulation;
    fn build(file: &ScenarioFile) -> Result<Self, ScenarioError> {
        Model::build(file)
    }
    fn simulation(&self, file: &ScenarioFile) -> Result<Simulation, ScenarioError> {
        simulation::planar(file, self)
    }
}

impl RigModel for StereoPullback {
    type Simulation = StereoSimulation;
    fn build(file: &ScenarioFile) -> Result<Self, ScenarioError> {
        model::stereo(file)
    }
    fn simulation(&self, file: &ScenarioFile) -> Result<StereoSimulation, ScenarioError> {
        simulation::stereo(file, self)
    }
}

/// What is wrong with a scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioError {
    /// The key, as `table.key` (empty for a syntax error).
    pub key: String,
    /// What is wrong and what is allowed.
    pub message: String,
    /// The 1-based line of the key in the file, when known.
    pub line: Option<usize>,
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.key.is_empty() {
            write!(f, "{}", self.message)
        } else {
            write!(f, "{}: {}", self.key, self.message)?;
            if let Some(line) = self.line {
                write!(f, " (line {line})")?;
            }
            Ok(())
        }
    }
}

impl std::error::Error for ScenarioError {}

impl ScenarioError {
    pub(crate) fn new(key: &str, message: impl Into<String>) -> Self {
        Self {
            key: key.to_string(),
            message: message.into(),
            line: None,
        }
    }
}

/// The longest source line quoted in a TOML error \[characters\]; a longer
/// one (a deeply nested array, a binary file) is cited by line and column.
const MAX_QUOTED_LINE: usize = 200;

/// A TOML error as text: the parser's message with the offending line and
/// a caret, or — when that line is long — the line and column only, so that
/// a message never echoes kilobytes of input.
///
/// An empty file (blank lines and comments only) says so, and a value of the wrong type names its key
/// (`nav.k: invalid type: string "four", expected a number`) in the
/// project's words rather than serde's (`f64`, `u64`, `sequence`).
pub fn toml_error(e: &toml::de::Error, source: &str) -> String {
    if source
        .lines()
        .all(|l| l.trim().is_empty() || l.trim().starts_with('#'))
    {
        return "the file is empty (nothing but blank lines and comments): start from a preset, e.g. `fovservo scenarios show paper-case1 > my.toml`".into();
    }
    let Some(span) = e.span().filter(|sp| sp.start <= source.len()) else {
        return in_our_words(&e.to_string());
    };
    let before = source.get(..span.start).unwrap_or("");
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let line_text = source[line_start..].lines().next().unwrap_or("");
    let message = in_our_words(e.message().trim());
    let keyed = match key_of_value(source, span.start) {
        Some(key) if message.starts_with("invalid type") || message.starts_with("invalid value") => {
            format!("{key}: {message}")
        }
        _ => message,
    };
    if line_text.chars().count() <= MAX_QUOTED_LINE {
        // The parser's text with its line and caret, the message ours.
        let text = e.to_string();
        let quoted = text
            .trim_end()
            .rsplit_once('\n')
            .map_or(text.as_str(), |(q, _)| q);
        return format!("{quoted}\n{keyed}");
    }
    let column = before[line_start..].chars().count() + 1;
    format!("at line {line}, column {column}: {keyed}")
}

/// Serde's type names in the words of a scenario file.
fn in_our_words(message: &str) -> String {
    message
        .replace("expected f64", "expected a number")
        .replace("expected f32", "expected a number")
        .replace("expected u64", "expected a whole number ≥ 0")
        .replace("expected u32", "expected a whole number ≥ 0")
        .replace("expected usize", "expected a whole number ≥ 0")
        .replace("expected u8", "expected a whole number ≥ 0")
        .replace("expected a sequence", "expected a list such as [0.1, 4.0]")
        .replace("expected a boolean", "expected true or false")
}

/// The dotted key (`section.key`) whose value starts at byte `at`, read off
/// the line (`key = value`) and the last `[section]` header above it; None
/// when the line is not a plain `key = value`.
fn key_of_value(source: &str, at: usize) -> Option<String> {
    let before = source.get(..at)?;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let (key, _) = source[line_start..].lines().next()?.split_once('=')?;
    let key = key.trim();
    if key.is_empty() || key.starts_with('#') || key.starts_with('[') || key.contains(['{', '"']) {
        return None;
    }
    let section = before[..line_start].lines().rev().find_map(|l| {
        let t = l.trim();
        (t.starts_with('[') && !t.starts_with("[[")).then(|| t.trim_matches(['[', ']']).trim().to_string())
    });
    Some(match section {
        Some(s) if !s.is_empty() => format!("{s}.{key}"),
        _ => key.to_string(),
    })
}

/// The longest scenario name \[characters\].
pub const MAX_NAME_CHARS: usize = 100;

/// Checks `name`: it becomes a folder name (`fovservo-out/<name>`), so it
/// must be a plain file name — not empty, no `/` or `\`, not `.` or `..`,
/// no control characters, at most [`MAX_NAME_CHARS`] characters.
///
/// # Errors
/// A [`ScenarioError`] for key `name` with the value and what is allowed.
pub fn check_name(name: Option<&str>) -> Result<(), ScenarioError> {
    let Some(n) = name else { return Ok(()) };
    let shown: String = n
        .chars()
        .take(MAX_NAME_CHARS)
        .collect::<String>()
        .escape_debug()
        .to_string();
    let why = if n.trim().is_empty() {
        Some("is empty")
    } else if n == "." || n == ".." {
        Some("is a folder reference")
    } else if n.contains(['/', '\\']) {
        Some("contains a path separator")
    } else if n.chars().any(char::is_control) {
        Some("contains a control character")
    } else if n.chars().count() > MAX_NAME_CHARS {
        Some("is too long")
    } else {
        None
    };
    match why {
        None => Ok(()),
        Some(why) => Err(ScenarioError::new(
            "name",
            format!(
                "\"{shown}\" {why}; the name names the output folder, so it must be a plain file name \
                 (letters, digits, '-', '_', '.', spaces; not '.' or '..'; at most {MAX_NAME_CHARS} characters)"
            ),
        )),
    }
}

/// A planar or a stereo scenario, as `[rig] kind` says.
#[derive(Debug, Clone)]
pub enum AnyScenario {
    /// A planar rig (parallel, orthogonal, general) or an image-space NF.
    Planar(Scenario),
    /// A 3-D rectified stereo pair.
    Stereo(StereoScenario),
}

/// Whether a parsed file describes a stereo rig.
pub fn is_stereo(file: &ScenarioFile) -> bool {
    file.rig.as_ref().is_some_and(|r| r.kind == "stereo")
}

impl AnyScenario {
    /// The scenario without its source text (see [`Scenario::without_source`]).
    pub fn without_source(self) -> Self {
        match self {
            AnyScenario::Planar(s) => AnyScenario::Planar(s.without_source()),
            AnyScenario::Stereo(s) => AnyScenario::Stereo(s.without_source()),
        }
    }

    /// Parses and validates a scenario of either kind.
    ///
    /// # Errors
    /// As [`Scenario::from_toml`].
    pub fn from_toml(source: &str) -> Result<Self, ScenarioError> {
        let file: ScenarioFile = toml::from_str(source).map_err(|e| ScenarioError {
            key: String::new(),
            message: format!("invalid scenario file: {}", toml_error(&e, source)),
            line: None,
        })?;
        if is_stereo(&file) {
            StereoScenario::from_source(file, source).map(AnyScenario::Stereo)
        } else {
            Scenario::from_source(file, source).map(AnyScenario::Planar)
        }
    }

    /// A built-in preset by name, or a file path, of either kind.
    ///
    /// # Errors
    /// As [`Scenario::load`].
    pub fn load(name_or_path: &str) -> Result<Self, ScenarioError> {
        let source = source_of(name_or_path)?;
        Self::from_toml(&source).map_err(|e| ScenarioError {
            message: if presets::get(name_or_path).is_some() {
                format!("built-in preset {name_or_path}: {}", e.message)
            } else if e.key.is_empty() {
                format!("{name_or_path}: {}", e.message)
            } else {
                e.message
            },
            ..e
        })
    }
}

/// The text of a preset or a file: a bare preset name is the preset, and
/// anything else a path (a regular file of at most
/// [`crate::files::MAX_SCENARIO_BYTES`]).
///
/// # Errors
/// A [`ScenarioError`] saying why the file cannot be read.
pub fn source_of(name_or_path: &str) -> Result<String, ScenarioError> {
    match presets::get(name_or_path) {
        Some(s) => Ok(s.to_string()),
        None => {
            let path = std::path::Path::new(name_or_path);
            if !path.exists() && !name_or_path.contains(std::path::MAIN_SEPARATOR) {
                return Err(ScenarioError::new(
                    "",
                    format!(
                        "no scenario {name_or_path:?}: no such file, and no preset of that name; the presets are: {}; and the Panda presets (simulate, compare, sweep only): {}",
                        presets::names().join(", "),
                        crate::arm::preset::PRESETS.join(", ")
                    ),
                ));
            }
            crate::files::read_bounded(path, crate::files::MAX_SCENARIO_BYTES)
                .map_err(|e| ScenarioError::new("", format!("scenario: {e}")))
        }
    }
}

/// Reads a scenario file (preset name or path) without validating it.
///
/// # Errors
/// A [`ScenarioError`] for an unreadable file or a syntax or type error.
pub fn read_file(name_or_path: &str) -> Result<ScenarioFile, ScenarioError> {
    let source = source_of(name_or_path)?;
    let file: ScenarioFile = toml::from_str(&source).map_err(|e| {
        ScenarioError::new(
            "",
            format!(
                "{name_or_path}: invalid scenario file: {}",
                toml_error(&e, &source)
            ),
        )
    })?;
    check_name(file.name.as_deref()).map_err(|mut e| {
        e.line = locate_top(&source, "name");
        e
    })?;
    Ok(file)
}

impl<M: RigModel> ScenarioOf<M> {
    /// Validates a parsed scenario file.
    ///
    /// # Errors
    /// A [`ScenarioError`] naming the key.
    pub fn from_file(file: ScenarioFile) -> Result<Self, ScenarioError> {
        let model = M::build(&file)?;
        Ok(Self {
            file,
            model,
            source: String::new(),
        })
    }

    /// As [`ScenarioOf::from_file`], with errors located in `source`.
    ///
    /// # Errors
    /// A [`ScenarioError`] naming the key and its line.
    pub fn from_source(file: ScenarioFile, source: &str) -> Result<Self, ScenarioError> {
        let mut s = Self::from_file(file).map_err(|mut e| {
            e.line = locate(source, &e.key);
            e
        })?;
        s.source = source.to_string();
        Ok(s)
    }

    /// Parses and validates a scenario.
    ///
    /// # Errors
    /// A [`ScenarioError`] for a syntax error, an unknown key, a wrong type
    /// or an invalid value.
    pub fn from_toml(source: &str) -> Result<Self, ScenarioError> {
        let file: ScenarioFile = toml::from_str(source).map_err(|e| ScenarioError {
            key: String::new(),
            message: format!("invalid scenario file: {}", toml_error(&e, source)),
            line: None,
        })?;
        Self::from_source(file, source)
    }

    /// The simulation tables, validated: plant, controller, camera, starts,
    /// settings.
    ///
    /// # Errors
    /// A [`ScenarioError`] naming the key.
    pub fn simulation(&self) -> Result<M::Simulation, ScenarioError> {
        self.model.simulation(&self.file).map_err(|mut e| {
            e.line = locate(&self.source, &e.key);
            e
        })
    }

    /// The TOML source (empty when built from a parsed file).
    pub fn source(&self) -> &str {
        &self.source
    }

    /// The name (`scenario` when the file has none).
    pub fn name(&self) -> String {
        self.file.name.clone().unwrap_or_else(|| "scenario".into())
    }

    /// The scenario without its source text, so that errors found later
    /// carry no line number (for a scenario rebuilt from overrides, whose
    /// lines are not the user's).
    pub fn without_source(self) -> Self {
        Self {
            source: String::new(),
            ..self
        }
    }

    /// A built-in preset by name, or a file path.
    ///
    /// # Errors
    /// A [`ScenarioError`] when the file cannot be read, or as
    /// [`ScenarioOf::from_toml`].
    pub fn load(name_or_path: &str) -> Result<Self, ScenarioError> {
        if let Some(source) = presets::get(name_or_path) {
            return Self::from_toml(source).map_err(|e| ScenarioError {
                message: format!("built-in preset {name_or_path}: {}", e.message),
                ..e
            });
        }
        let source = source_of(name_or_path)?;
        Self::from_toml(&source).map_err(|e| ScenarioError {
            message: if e.key.is_empty() {
                format!("{name_or_path}: {}", e.message)
            } else {
                e.message
            },
            ..e
        })
    }
}

/// The 1-based line of a top-level `key =` (before any table header).
pub(crate) fn locate_top(source: &str, key: &str) -> Option<usize> {
    for (i, line) in source.lines().enumerate() {
        let t = line.trim();
        if t.starts_with('[') {
            return None;
        }
        if t.split_once('=').is_some_and(|(lhs, _)| lhs.trim() == key) {
            return Some(i + 1);
        }
    }
    None
}

/// The 1-based line where `table.key` is set: the first `key =` line after
/// the table's header (or inline in `[[table]]` arrays).
pub(crate) fn locate(source: &str, dotted: &str) -> Option<usize> {
    let Some((table, _)) = dotted.rsplit_once('.') else {
        return locate_top(source, dotted);
    };
    // A key of an inline table (`intrinsics = { focal = … }`) is on the
    // line of the table's own key.
    locate_in_table(source, dotted).or_else(|| locate(source, table))
}

fn locate_in_table(source: &str, dotted: &str) -> Option<usize> {
    let (table, key) = dotted.rsplit_once('.')?;
    let key = key.split('[').next()?;
    let mut in_table = false;
    for (i, line) in source.lines().enumerate() {
        let t = line.trim();
        if t.starts_with('[') {
            let name = t.trim_matches(|c| c == '[' || c == ']').trim();
            if name == dotted {
                // A sub-table or an array of tables, `[[rig.camera]]`.
                return Some(i + 1);
            }
            in_table = name == table || name.starts_with(&format!("{table}."));
            continue;
        }
        if in_table {
            if let Some((lhs, _)) = t.split_once('=') {
                if lhs.trim() == key {
                    return Some(i + 1);
                }
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_preset_validates() {
        for name in presets::names() {
            match AnyScenario::load(name).unwrap_or_else(|e| panic!("{name}: {e}")) {
                AnyScenario::Planar(s) => {
                    assert_eq!(s.file.name.as_deref(), Some(name));
                    s.simulation().unwrap_or_else(|e| panic!("{name}: {e}"));
                }
                AnyScenario::Stereo(s) => {
                    assert_eq!(s.file.name.as_deref(), Some(name));
                    s.simulation().unwrap_or_else(|e| panic!("{name}: {e}"));
                }
            }
        }
    }

    #[test]
    fn errors_name_key_value_and_line() {
        let src = presets::get("case1-paper").unwrap().replace("k = 4.0", "k = 3.0");
        let e = Scenario::from_toml(&src).unwrap_err();
        assert_eq!(e.key, "nav.k");
        assert!(e.message.contains("3"), "{e}");
        assert!(e.line.is_some(), "{e}");
        let src = presets::get("case1-paper")
            .unwrap()
            .replace("collar = 0.1", "collr = 0.1");
        let e = Scenario::from_toml(&src).unwrap_err();
        assert!(e.to_string().contains("collr"), "{e}");
    }
}
