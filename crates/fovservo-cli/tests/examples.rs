//! Every example a user is shown runs: the `Example:` lines of each
//! command's `--help` and every `fovservo …` command line in the README and
//! docs/. Each runs through `sh` (quotes, redirections and `\` continuations
//! as a user types them) in a scratch folder with the freshly built binary
//! first on PATH; start counts above 4 are cut to 4 so the test stays
//! short in a debug build, where `compare`'s MPC solves a QP at every step
//! (every flag, value and preset is exercised as written).

use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_fovservo"))
}

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("fovservo-examples-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The subcommands, from the top-level help.
fn subcommands() -> Vec<String> {
    let out = Command::new(bin()).arg("--help").output().unwrap();
    let text = String::from_utf8(out.stdout).unwrap();
    text.lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().next())
        .filter(|c| *c != "help")
        .map(str::to_string)
        .collect()
}

/// The example lines of a help text: the indented `fovservo …` lines (and
/// pipelines into it) after an `Example:` or `Examples:` heading.
fn help_examples(help: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut inside = false;
    for l in help.lines() {
        if l.trim_start().starts_with("Example") && l.trim_end().ends_with(':') {
            inside = true;
            continue;
        }
        if inside {
            if l.starts_with("  ") && l.contains("fovservo ") {
                out.push(l.trim().to_string());
            } else if !l.starts_with("  ") {
                inside = false;
            }
        }
    }
    out
}

/// The `fovservo …` command lines in a Markdown file's code blocks
/// (`$ ` prompts dropped, `\` continuations joined); the README's
/// `cargo run --release -p fovservo-cli -- X` is `fovservo X`.
fn doc_examples(md: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut in_code = false;
    let mut pending = String::new();
    for l in md.lines() {
        if l.trim_start().starts_with("```") {
            in_code = !in_code;
            continue;
        }
        if !in_code {
            continue;
        }
        let t = l.trim();
        let t = t.strip_prefix("$ ").unwrap_or(t);
        let t = t.replace("cargo run --release -p fovservo-cli -- ", "fovservo ");
        if pending.is_empty() && !(t.starts_with("fovservo ") || t.contains("| fovservo ")) {
            continue;
        }
        // A trailing comment is not part of the command.
        let t = match t.find("  #") {
            Some(i) => t[..i].trim_end().to_string(),
            None => t,
        };
        if let Some(head) = t.strip_suffix('\\') {
            pending.push_str(head.trim_end());
            pending.push(' ');
            continue;
        }
        pending.push_str(&t);
        out.push(std::mem::take(&mut pending));
    }
    out
}

/// Whether a line is a usage pattern rather than a command (placeholders
/// in capitals such as PRESET, DIR, N).
fn is_pattern(cmd: &str) -> bool {
    cmd.split(|c: char| !c.is_ascii_alphanumeric() && c != '_')
        .any(|w| w.len() >= 3 && w.chars().all(|c| c.is_ascii_uppercase() || c == '_') && w != "TOML")
        || cmd.contains('…')
        || cmd.contains("...")
}

/// The most starts an example runs.
const CUT: usize = 4;

/// Cuts `random:N` and `grid:N` above `CUT` to `CUT`.
fn shorten(cmd: &str) -> String {
    let mut out = String::new();
    let mut rest = cmd;
    while let Some(i) = rest.find(['r', 'g']) {
        out.push_str(&rest[..i]);
        rest = &rest[i..];
        let prefix = ["random:", "grid:"].into_iter().find(|p| rest.starts_with(p));
        match prefix {
            Some(p) => {
                let digits: String = rest[p.len()..].chars().take_while(char::is_ascii_digit).collect();
                let n: usize = digits.parse().unwrap_or(0);
                out.push_str(p);
                out.push_str(&n.min(CUT).to_string());
                rest = &rest[p.len() + digits.len()..];
            }
            None => {
                out.push_str(&rest[..1]);
                rest = &rest[1..];
            }
        }
    }
    out.push_str(rest);
    out
}

/// Runs one example line in `dir`; returns a failure description.
fn run(cmd: &str, dir: &Path) -> Option<String> {
    let path = format!(
        "{}:{}",
        bin().parent().unwrap().display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let line = shorten(cmd);
    let out = Command::new("sh")
        .arg("-c")
        .arg(&line)
        .current_dir(dir)
        .env("PATH", path)
        .output()
        .unwrap();
    // check-rig exits 1 on a rig that fails a hypothesis (it ran); every
    // other failure is a broken example.
    let code = out.status.code();
    let ok = code == Some(0) || (line.contains("check-rig") && code == Some(1));
    (!ok).then(|| {
        format!(
            "`{line}` exited {code:?}:\n{}",
            String::from_utf8_lossy(&out.stderr)
        )
    })
}

#[test]
fn every_help_example_runs() {
    let dir = scratch("help");
    let mut failures = Vec::new();
    let mut count = 0;
    for c in subcommands() {
        let out = Command::new(bin()).args([c.as_str(), "--help"]).output().unwrap();
        let help = String::from_utf8(out.stdout).unwrap();
        let examples = help_examples(&help);
        assert!(!examples.is_empty(), "`fovservo {c} --help` shows no example");
        for e in examples {
            count += 1;
            failures.extend(run(&e, &dir));
        }
    }
    assert!(count >= 10, "only {count} help examples");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn every_docs_example_runs() {
    let root = workspace();
    let mut files = vec![root.join("README.md")];
    let mut docs: Vec<PathBuf> = std::fs::read_dir(root.join("docs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .collect();
    docs.sort();
    files.extend(docs);
    let mut failures = Vec::new();
    let mut count = 0;
    for f in files {
        let text = std::fs::read_to_string(&f).unwrap();
        let name = f.file_stem().unwrap().to_string_lossy().into_owned();
        // One folder a file: later lines may use what earlier ones wrote.
        let dir = scratch(&format!("docs-{name}"));
        for e in doc_examples(&text) {
            if is_pattern(&e) {
                continue;
            }
            count += 1;
            failures.extend(run(&e, &dir).map(|m| format!("{}: {m}", f.display())));
        }
    }
    assert!(count >= 10, "only {count} docs examples");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn the_example_finder_reads_what_users_see() {
    let help = "Usage: x\n\nExamples:\n  fovservo sweep a --starts random:10000\n  echo '{}' | fovservo eval b\n\nOptions:\n  -h\n";
    assert_eq!(
        help_examples(help),
        vec![
            "fovservo sweep a --starts random:10000",
            "echo '{}' | fovservo eval b"
        ]
    );
    let md = "text\n```sh\n$ fovservo check-rig x\nout line\nfovservo sweep y --starts random:100 \\\n  --max-speed 6   # note\n```\nfovservo not-code\n";
    assert_eq!(
        doc_examples(md),
        vec![
            "fovservo check-rig x",
            "fovservo sweep y --starts random:100 --max-speed 6"
        ]
    );
    assert_eq!(
        shorten("sweep g --starts grid:2500 --out grid"),
        "sweep g --starts grid:4 --out grid"
    );
    assert!(is_pattern("fovservo sweep PRESET --starts random:10000"));
    assert!(!is_pattern("fovservo sweep paper-case1 --starts random:10000"));
}
