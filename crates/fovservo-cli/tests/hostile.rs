//! A hostile but fair user and a hostile environment (issue 12): nothing is
//! lost, nothing hangs, every refusal says what is wrong. One test a family:
//! names, temporaries, full disk, read-only targets, closed stdout,
//! non-regular inputs, huge counts, co-process eval, overflow, partial
//! merges, concurrent runs, interrupted runs.

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

mod common;
use common::{bin, read_json, run, run_ok, signal, spawn, stderr, words};

fn scratch(name: &str) -> PathBuf {
    common::scratch("hostile", name)
}

/// Every entry below `dir`, as paths relative to it.
fn tree(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            out.push(p.strip_prefix(dir).unwrap().display().to_string());
            if p.is_dir() && !p.is_symlink() {
                stack.push(p);
            }
        }
    }
    out.sort();
    out
}

/// Every file below `dir` but the lock, with its bytes.
fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    tree(dir)
        .into_iter()
        .filter(|n| !n.starts_with(".fovservo.lock"))
        .map(|n| {
            let bytes = std::fs::read(dir.join(&n)).unwrap();
            (n, bytes)
        })
        .collect()
}

/// The shell command line `cmd` run to its end in `dir`.
fn sh(cmd: &str, dir: &Path) -> Output {
    Command::new("sh")
        .args(["-c", cmd])
        .current_dir(dir)
        .output()
        .unwrap()
}

/// No temporary or staging file anywhere below `dir`.
fn assert_no_debris(dir: &Path) {
    let debris: Vec<String> = tree(dir)
        .into_iter()
        .filter(|p| p.contains(".tmp") || p.contains(".fovservo-staging-"))
        .collect();
    assert!(debris.is_empty(), "debris left: {debris:?}");
}

/// Waits for `child` at most `limit`; kills it and fails when it hangs.
fn wait_within(mut child: Child, limit: Duration, what: &str) -> Output {
    let started = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            return child.wait_with_output().unwrap();
        }
        if started.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{what}: still running after {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn scenario_names_are_plain_file_names() {
    let dir = scratch("names");
    let work = dir.join("a/b/c");
    std::fs::create_dir_all(&work).unwrap();
    for name in [
        "name=\"../../../ESCAPED\"",
        "name=\"/tmp/fovservo-escaped-absolute\"",
        "name=\"\"",
        "name=\"two\\nlines\"",
        "name=\"..\"",
    ] {
        let o = run(&["simulate", "paper-case2", "--no-plots", "--set", name], &work);
        assert_eq!(o.status.code(), Some(2), "{name}: {}", stderr(&o));
        assert!(stderr(&o).contains("name: "), "{name}: {}", stderr(&o));
    }
    assert!(tree(&dir)
        .iter()
        .all(|p| !p.contains("ESCAPED") && !p.contains("fovservo-out")));
    assert!(!Path::new("/tmp/fovservo-escaped-absolute").exists());
    // check-rig takes its folder from the name too.
    let file = work.join("bad.toml");
    let src = fovservo_sim::presets::get("paper-case2")
        .unwrap()
        .replace("name = \"paper-case2\"", "name = \"../../x\"");
    std::fs::write(&file, src).unwrap();
    let o = run(&["check-rig", "bad.toml"], &work);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(tree(&dir).iter().all(|p| !p.ends_with("x-check-rig")));
}

#[test]
fn links_in_the_output_folder_are_replaced_not_followed() {
    let dir = scratch("links");
    std::fs::create_dir_all(dir.join("o")).unwrap();
    std::fs::write(dir.join("victim"), "precious").unwrap();
    std::os::unix::fs::symlink(dir.join("victim"), dir.join("o/summary.json")).unwrap();
    // Old-style predictable temporary names, pre-created as links.
    for n in [".summary.1.tmp.json", ".trace.1.tmp.csv"] {
        std::os::unix::fs::symlink(dir.join("victim"), dir.join("o").join(n)).unwrap();
    }
    let o = run(&["simulate", "paper-case2", "--no-plots", "--out", "o"], &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(dir.join("victim")).unwrap(), "precious");
    let meta = std::fs::symlink_metadata(dir.join("o/summary.json")).unwrap();
    assert!(meta.is_file(), "summary.json is still a link");
    // A link where the lock goes is refused, not followed.
    let d2 = dir.join("o2");
    std::fs::create_dir_all(&d2).unwrap();
    std::os::unix::fs::symlink(dir.join("victim"), d2.join(".fovservo.lock")).unwrap();
    let o = run(&["simulate", "paper-case2", "--no-plots", "--out", "o2"], &dir);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(dir.join("victim")).unwrap(), "precious");
}

/// A file-size limit (`ulimit -f`) makes every large write fail as a full
/// disk would: the command exits non-zero, leaves no temporary file, and the
/// previous run's set stays whole.
#[test]
fn a_failed_write_leaves_the_previous_set_whole_and_no_debris() {
    let dir = scratch("full");
    let o = run(&["simulate", "paper-case2", "--out", "o"], &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let before = files(&dir.join("o"));
    let bin = env!("CARGO_BIN_EXE_fovservo");
    for cmd in [
        // The limits [512-byte blocks] stop a run at its trace, an SVG, a PNG.
        format!("ulimit -f 8; exec {bin} simulate paper-case2 --set sim.t_end=20 --out o"),
        format!("ulimit -f 300; exec {bin} simulate paper-case2 --out o"),
        format!("ulimit -f 600; exec {bin} simulate paper-case2 --out o"),
        format!("ulimit -f 8; exec {bin} sweep paper-case2 --starts random:3000 --no-plots --quiet --out o"),
    ] {
        let o = sh(&cmd, &dir);
        assert!(!o.status.success(), "{cmd}: exit 0");
        let e = stderr(&o);
        assert!(e.contains("error") && e.contains("File too large"), "{cmd}: {e}");
        assert!(
            !e.contains('{') && !e.contains("staging"),
            "{cmd}: a Debug dump or a staging path: {e}"
        );
        assert_no_debris(&dir);
        let after = files(&dir.join("o"));
        assert!(after == before, "{cmd}: the previous run's files changed");
    }
    // A complete second run replaces the set: no plot of the first stays.
    let o = run(&["simulate", "paper-case2", "--no-plots", "--out", "o"], &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        !dir.join("o/task.svg").exists(),
        "a mixed set: the first run's plots stayed"
    );
}

#[test]
fn unwritable_targets_fail_with_a_message() {
    let dir = scratch("unwritable");
    std::fs::write(dir.join("a-file"), "keep").unwrap();
    for args in [
        words("check-rig paper-case2 --out a-file"),
        words("simulate paper-case2 --no-plots --out a-file"),
        words("sweep paper-case2 --starts random:10 --out a-file"),
        words("check-rig paper-case2 --out /proc/fovservo-no-such-place"),
    ] {
        let o = run(&args, &dir);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains("error: cannot"), "{args:?}: {}", stderr(&o));
        assert!(
            o.stdout.is_empty(),
            "{args:?}: {}",
            String::from_utf8_lossy(&o.stdout)
        );
    }
    assert_eq!(std::fs::read_to_string(dir.join("a-file")).unwrap(), "keep");
}

#[test]
fn stdout_errors_exit_1_and_a_closed_reader_stays_quiet() {
    let dir = scratch("stdout");
    let full = || Stdio::from(std::fs::OpenOptions::new().write(true).open("/dev/full").unwrap());
    for args in [
        words("sweep paper-case2 --starts random:20 --no-plots --json --out s"),
        words("check-rig paper-case2 --grid 10 --out c"),
        words("scenarios"),
    ] {
        let o = bin()
            .args(&args)
            .current_dir(&dir)
            .stdout(full())
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(1), "{args:?}: {}", stderr(&o));
        assert!(
            stderr(&o).contains("cannot write to stdout"),
            "{args:?}: {}",
            stderr(&o)
        );
    }
    // eval with stdout closed: refused instead of answering into nothing.
    let cmd = format!(
        "echo '{{\"x\": [0.3, 3.0]}}' | {} eval case1-paper >&-",
        env!("CARGO_BIN_EXE_fovservo")
    );
    let o = Command::new("sh").args(["-c", &cmd]).output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("stdout is closed"), "{}", stderr(&o));
    // A reader that goes away is no error.
    let mut child = bin()
        .args(["scenarios", "show", "case1-paper"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success() && o.stderr.is_empty(), "{}", stderr(&o));
}

#[test]
fn non_regular_scenarios_are_refused_at_once() {
    let dir = scratch("nonregular");
    let fifo = dir.join("fifo.toml");
    assert!(Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    std::fs::create_dir_all(dir.join("folder.toml")).unwrap();
    std::fs::write(dir.join("big.toml"), vec![b'#'; 2 << 20]).unwrap();
    for (what, expect) in [
        ("/dev/zero", "a device"),
        ("./fifo.toml", "a named pipe"),
        ("./folder.toml", "a folder"),
        ("./big.toml", "at most"),
    ] {
        for cmd in ["simulate", "check-rig", "eval"] {
            let child = bin()
                .args([cmd, what])
                .current_dir(&dir)
                .stdin(Stdio::null())
                .stdout(Stdio::piped())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap();
            let o = wait_within(child, Duration::from_secs(20), &format!("{cmd} {what}"));
            assert_eq!(o.status.code(), Some(2), "{cmd} {what}: {}", stderr(&o));
            assert!(stderr(&o).contains(expect), "{cmd} {what}: {}", stderr(&o));
        }
    }
}

#[test]
fn a_long_or_deeply_nested_line_is_cited_not_echoed() {
    let dir = scratch("longline");
    let deep = format!("a = {}{}\n", "[".repeat(5000), "]".repeat(5000));
    let long = format!("[rig]\nkind = \"{}\n", "a".repeat(20_000));
    for (file, text, expect) in [("deep.toml", deep, "recursion"), ("long.toml", long, "line 2")] {
        std::fs::write(dir.join(file), text).unwrap();
        let o = run(&["simulate", &format!("./{file}")], &dir);
        assert_eq!(o.status.code(), Some(2), "{file}: {}", stderr(&o));
        assert!(stderr(&o).contains(expect), "{file}: {}", stderr(&o));
        assert!(
            stderr(&o).len() < 400,
            "{file}: a {} byte message",
            stderr(&o).len()
        );
    }
}

#[test]
fn huge_counts_and_rates_are_refused_with_the_argument_named() {
    let dir = scratch("huge");
    for (args, expect) in [
        (
            "sweep paper-case2 --starts grid:18446744073709551615",
            "too large",
        ),
        (
            "sweep paper-case2 --starts grid:18446744073709551616",
            "too large",
        ),
        (
            "sweep paper-case2 --starts random:18446744073709551615 --shard 2/2",
            "too large",
        ),
        ("sweep paper-case2 --shard 1/18446744073709551616", "too large"),
        ("check-rig paper-case2 --grid 0", "--grid 0"),
        ("check-rig paper-case2 --grid 18446744073709551615", "--grid"),
        ("check-rig paper-case2 --flows 4294967296", "--flows"),
        ("check-rig paper-case2 --flows 0", "--flows 0"),
        ("check-rig stereo-basic --flows 0", "--flows 0"),
        ("simulate sampled-case1 --set camera.rate=1e308", "camera.rate"),
        ("sweep sampled-case1 --set camera.rate=1e12", "camera.rate"),
        (
            "simulate paper-case2 --set sim.t_end=1e20 --set sim.sample_dt=1e14",
            "sim.t_end",
        ),
        ("simulate case1-paper --set sim.max_step=1e-300", "sim.max_step"),
        ("sweep case1-paper --max-speed 1e308", "--max-speed"),
        // Every start would be too stiff to integrate: refused first.
        (
            "simulate paper-case1 --set plant.friction=1e6 --set plant.mass=1e-6",
            "plant.friction: 1e6 N s/m with plant.mass = 1e-6 kg is not allowed",
        ),
        ("sweep paper-case1 --set sim.max_steps=0", "sim.max_steps"),
        // An option that cannot apply is refused, not ignored.
        (
            "compare case1-paper --starts random:10 --shield-classical",
            "--shield-classical",
        ),
        (
            "compare stereo-basic --starts random:10 --shield-classical",
            "--shield-classical",
        ),
    ] {
        let args = words(args);
        let child = spawn(&args, &dir, Stdio::piped());
        let o = wait_within(child, Duration::from_secs(30), &format!("{args:?}"));
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(expect), "{args:?}: {}", stderr(&o));
    }
    assert!(
        !dir.join("fovservo-out").exists(),
        "a refused run wrote something"
    );
}

#[test]
fn set_values_are_toml_values_and_a_bad_one_names_its_argument() {
    let dir = scratch("set");
    for (set, expect) in [
        (
            "sim.seed=18446744073709551615",
            "--set \"sim.seed=18446744073709551615\"",
        ),
        ("controller.gain=[1,", "--set \"controller.gain=[1,\""),
        ("controller.gain=\"abc\"", "[controller] gain = \"abc\""),
        ("controller.gain=2 x", "--set \"controller.gain=2 x\""),
    ] {
        let o = run(&["simulate", "paper-case2", "--no-plots", "--set", set], &dir);
        assert_eq!(o.status.code(), Some(2), "{set}: {}", stderr(&o));
        assert!(stderr(&o).contains(expect), "{set}: {}", stderr(&o));
        assert!(
            !stderr(&o).contains("(line ") && !stderr(&o).contains("at line"),
            "{set}: a line of re-serialised text: {}",
            stderr(&o)
        );
    }
    // A bare word is a string (the shell strips the quotes of kind="nf").
    let o = run(
        &words("simulate classical-escape --no-plots --quiet --set controller.kind=nf --set controller.alpha=100 --set controller.damping=critical --set controller.gain= --set controller.jacobian= --set sim.t_end=1"),
        &dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    // A huge calibration error reaches the scenario as a float, not as a
    // string of digits.
    let key = fovservo_cli::cmd::robustness::error_key("focal", 1e19);
    assert_eq!(key, "camera.calibration.focal_error=1e19");
}

#[test]
fn starts_are_numbered_from_0_everywhere() {
    let dir = scratch("numbering");
    let table = run_ok(&["simulate", "paper-case2", "--no-plots", "--out", "o"], &dir);
    let first = table.lines().nth(1).unwrap();
    assert_eq!(first.split_whitespace().nth(1), Some("0"), "{table}");
    let csv = std::fs::read_to_string(dir.join("o/trace.csv")).unwrap();
    assert!(csv.lines().nth(1).unwrap().starts_with("0,"), "trace.csv");
    run_ok(
        &words("sweep paper-case2 --starts random:5 --no-plots --quiet --out s"),
        &dir,
    );
    let rows = std::fs::read_to_string(dir.join("s/starts.csv")).unwrap();
    assert!(
        rows.lines().nth(1).unwrap().starts_with("0,"),
        "starts.csv: {rows}"
    );
}

#[test]
fn a_file_named_like_a_preset_is_mentioned() {
    let dir = scratch("shadow");
    std::fs::write(dir.join("paper-case2"), "not a scenario").unwrap();
    let o = run(&["simulate", "paper-case2", "--no-plots", "--quiet"], &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("using the built-in preset paper-case2"),
        "{}",
        stderr(&o)
    );
    let o = run(&["simulate", "./paper-case2", "--no-plots", "--quiet"], &dir);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}

#[test]
fn eval_answers_a_co_process_line_by_line() {
    let mut child = bin()
        .args(["eval", "case1-paper"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let stdout = child.stdout.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines() {
            if tx.send(line.unwrap()).is_err() {
                break;
            }
        }
    });
    for x in ["0.3", "0.2", "0.1"] {
        writeln!(stdin, "{{\"x\": [{x}, 3.0]}}").unwrap();
        stdin.flush().unwrap();
        let answer = rx
            .recv_timeout(Duration::from_secs(20))
            .expect("no answer while the writer waits: eval buffers its output");
        let v: Value = serde_json::from_str(&answer).unwrap();
        assert!(v["phi"].is_number(), "{answer}");
    }
    drop(stdin);
    assert!(child.wait().unwrap().success());
}

#[test]
fn eval_goes_on_after_a_bad_line_and_explains_every_null() {
    let mut child = bin()
        .args(["eval", "case1-paper"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    stdin
        .write_all(
            b"{\"x\": [0.3, 3.0]}\n\xff\xfe not utf-8\n{\"x\": [0.3, 3.0, 1.0]}\n{\"x\": [0.2, 3.0]}\n",
        )
        .unwrap();
    drop(stdin);
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    let lines: Vec<Value> = String::from_utf8(o.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 4, "{lines:?}");
    assert!(lines[1]["error"]
        .as_str()
        .unwrap()
        .starts_with("line 2: not valid UTF-8"));
    assert!(lines[2]["error"].as_str().unwrap().starts_with("line 3: "));
    assert!(
        lines[3]["phi"].is_number(),
        "the line after the bad ones was not evaluated"
    );
    // With --hessian a null Hessian comes with an error saying why.
    for (scenario, y) in [
        ("paper-case2", "[-0.5, 0.0]"),
        ("stereo-basic", "[-0.1, -0.05, 0.05]"),
    ] {
        let (_, v) = eval_one(
            &["eval", scenario, "--hessian"],
            Path::new("."),
            &format!("{{\"y\": {y}}}"),
        );
        for k in ["hess_phi_image", "hess_phi_task"] {
            if v[k].is_null() {
                assert!(
                    v["error"].as_str().is_some_and(|e| e.contains(k)),
                    "{scenario}: {k} null without a reason: {v}"
                );
            }
        }
    }
}

/// A point of the wrong dimension is an invalid line (an error object with
/// its line number, exit 1) on every kind of scenario: a 3-vector on a
/// planar rig (above), a 2-vector on the stereo pair, a 2-vector on a
/// 1-D chain NF without a rig.
#[test]
fn eval_refuses_a_point_of_the_wrong_dimension_on_every_kind_of_scenario() {
    let dir = scratch("eval-dimension");
    std::fs::write(
        dir.join("chain1.toml"),
        "name = \"chain1\"\n[goal]\nimage = [0.0]\n[nav]\nkind = \"chain\"\nlower = -1.0\nupper = 1.0\ncollars = [0.1, 0.1]\nk = 3.0\n",
    )
    .unwrap();
    for (scenario, line, expect) in [
        (
            "stereo-basic",
            "{\"x\": [0.1, 0.2]}",
            "line 1: \"x\" must have 3 numbers",
        ),
        (
            "chain1.toml",
            "{\"y\": [0.1, 0.2]}",
            "line 1: \"y\" must have 1 number for this chain NF, got 2",
        ),
    ] {
        let (code, v) = eval_one(&["eval", scenario], &dir, line);
        assert_eq!(code, Some(1), "{scenario}");
        assert!(
            v["error"].as_str().is_some_and(|e| e.starts_with(expect)),
            "{scenario}: {v}"
        );
        assert!(v["phi"].is_null(), "{scenario}: {v}");
    }
    // The right dimension on the same 1-D chain is evaluated.
    let (code, v) = eval_one(&["eval", "chain1.toml"], &dir, "{\"y\": [0.1]}");
    assert_eq!(code, Some(0));
    assert!(v["phi"].is_number(), "{v}");
}

/// `fovservo eval args…` in `dir` given the one input line `line`: its exit
/// code and its answer.
fn eval_one(args: &[&str], dir: &Path, line: &str) -> (Option<i32>, Value) {
    let mut child = bin()
        .args(args)
        .current_dir(dir)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    writeln!(child.stdin.take().unwrap(), "{line}").unwrap();
    let o = child.wait_with_output().unwrap();
    let answer = serde_json::from_str(String::from_utf8(o.stdout).unwrap().trim()).unwrap();
    (o.status.code(), answer)
}

/// Two shards of a 40-start sweep, `s1` and `s2`.
fn shards(dir: &Path) {
    for (i, out) in [("1/2", "s1"), ("2/2", "s2")] {
        let o = run(
            &[
                "sweep",
                "paper-case2",
                "--starts",
                "random:40",
                "--seed",
                "3",
                "--shard",
                i,
                "--quiet",
                "--no-plots",
                "--out",
                out,
            ],
            dir,
        );
        assert!(o.status.success(), "{}", stderr(&o));
    }
}

fn edit(path: &Path, f: impl FnOnce(String) -> String) {
    let text = std::fs::read_to_string(path).unwrap();
    std::fs::write(path, f(text)).unwrap();
}

#[test]
fn merge_refuses_shards_that_do_not_hold_exactly_their_range() {
    let dir = scratch("merge");
    let merge = |dir: &Path, extra: &[&str]| {
        let mut args = words("merge s1 s2 --no-plots --quiet --out m");
        args.extend_from_slice(extra);
        run(&args, dir)
    };
    type Spoil = Box<dyn Fn(&Path)>;
    let cases: Vec<(&str, Spoil, &str)> = vec![
        (
            "three rows cut",
            Box::new(|d: &Path| {
                edit(&d.join("s1/starts.csv"), |t| {
                    let lines: Vec<&str> = t.lines().collect();
                    lines[..lines.len() - 3].join("\n") + "\n"
                })
            }),
            "rows, but its summary.json counts",
        ),
        (
            "a malformed row",
            Box::new(|d: &Path| {
                edit(&d.join("s1/starts.csv"), |t| {
                    let mut lines: Vec<String> = t.lines().map(String::from).collect();
                    let mut f: Vec<String> = lines[2].split(',').map(String::from).collect();
                    // t_end, after index, x, v, y, outcome, time_to_converge.
                    f[9] = "\"1,5\"".into();
                    lines[2] = f.join(",");
                    lines.join("\n") + "\n"
                })
            }),
            "starts.csv: line 3: column t_end: \"1,5\" is not a number",
        ),
        (
            "a row duplicated",
            Box::new(|d: &Path| {
                edit(&d.join("s2/starts.csv"), |t| {
                    let last = t.lines().last().unwrap().to_string();
                    format!("{t}{last}\n")
                })
            }),
            "each once",
        ),
        (
            "another shard's rows",
            Box::new(|d: &Path| {
                std::fs::copy(d.join("s1/starts.csv"), d.join("s2/starts.csv")).unwrap();
            }),
            "outside this shard's range",
        ),
        (
            "the interrupted key deleted",
            Box::new(|d: &Path| {
                edit(&d.join("s2/summary.json"), |t| {
                    let mut v: Value = serde_json::from_str(&t).unwrap();
                    v.as_object_mut().unwrap().remove("interrupted");
                    v.to_string()
                })
            }),
            "interrupted",
        ),
        (
            "a shard missing",
            Box::new(|d: &Path| {
                std::fs::remove_dir_all(d.join("s2")).unwrap();
                std::fs::create_dir_all(d.join("s2")).unwrap();
                std::fs::copy(d.join("s1/starts.csv"), d.join("s2/starts.csv")).unwrap();
                std::fs::copy(d.join("s1/summary.json"), d.join("s2/summary.json")).unwrap();
            }),
            "overlap",
        ),
    ];
    for (what, spoil, expect) in cases {
        let d = dir.join(what.replace(' ', "-"));
        std::fs::create_dir_all(&d).unwrap();
        shards(&d);
        let o = merge(&d, &[]);
        assert!(o.status.success(), "{what}: the untouched shards: {}", stderr(&o));
        spoil(&d);
        let o = merge(&d, &[]);
        assert_eq!(o.status.code(), Some(2), "{what}: {}", stderr(&o));
        assert!(stderr(&o).contains(expect), "{what}: {}", stderr(&o));
    }
    // One shard of two: refused, or merged with --partial and said so.
    let d = dir.join("partial");
    std::fs::create_dir_all(&d).unwrap();
    shards(&d);
    let o = run(&["merge", "s1", "--no-plots", "--quiet", "--out", "m"], &d);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("starts 20..40 are missing"), "{}", stderr(&o));
    let o = run(
        &["merge", "s1", "--no-plots", "--quiet", "--partial", "--out", "m"],
        &d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let v: Value = read_json(&d.join("m/summary.json"));
    assert_eq!(v["partial"], true);
    assert_eq!(v["sweep"]["shard"]["missing_ranges"][0][0], 20);
}

#[test]
fn a_busy_output_folder_is_refused_naming_its_holder() {
    let dir = scratch("busy");
    let held = fovservo_cli::output::OutDir::create(&dir.join("o")).unwrap();
    for args in [
        words("simulate paper-case2 --no-plots --out o"),
        words("sweep paper-case2 --starts random:10 --out o"),
        words("check-rig paper-case2 --grid 10 --out o"),
    ] {
        let o = run(&args, &dir);
        assert_eq!(o.status.code(), Some(1), "{args:?}");
        let e = stderr(&o);
        assert!(
            e.contains("in use by another fovservo run")
                && e.contains(&format!("pid {}", std::process::id())),
            "{args:?}: {e}"
        );
    }
    drop(held);
    let o = run(&["simulate", "paper-case2", "--no-plots", "--out", "o"], &dir);
    assert!(o.status.success(), "{}", stderr(&o));
}

/// Runs `args` in `dir`, sends `sig` after 2.5 s, and checks the exit
/// `code`, that `file` is whole and marked interrupted, and that no debris
/// is left.
fn stop_a_long_run(dir: &Path, args: &[&str], file: &str, sig: &str, code: i32) {
    let child = spawn(args, dir, Stdio::null());
    std::thread::sleep(Duration::from_millis(2500));
    signal(&child, sig);
    let o = wait_within(child, Duration::from_secs(60), &format!("{args:?} after {sig}"));
    assert_eq!(o.status.code(), Some(code), "{args:?}: {}", stderr(&o));
    let v: Value = read_json(&dir.join(file));
    assert_eq!(v["interrupted"], true, "{file}");
    assert_no_debris(dir);
}

#[test]
fn sigterm_stops_a_long_run_inside_a_start() {
    let dir = scratch("sigterm");
    // One start that runs long: a tight step bound and a long horizon.
    let args = words(
        "simulate paper-case2 --no-plots --set sim.t_end=100000 --set sim.stop_on_goal=false \
         --set sim.sample_dt=100 --set sim.max_step=0.001 --out o",
    );
    let child = spawn(&args, &dir, Stdio::null());
    std::thread::sleep(Duration::from_millis(1500));
    signal(&child, "-TERM");
    let o = wait_within(child, Duration::from_secs(20), "simulate after SIGTERM");
    assert_eq!(o.status.code(), Some(143), "{}", stderr(&o));
    assert!(stderr(&o).contains("interrupted"), "{}", stderr(&o));
    assert!(!dir.join("o").exists(), "an interrupted simulate left a folder");
}

/// A start the integrator cannot finish (here: over `sim.max_steps`) is an
/// outcome of that start, counted and named in every table; the other
/// starts go on, and shards of such a sweep merge.
#[test]
fn a_start_that_fails_to_integrate_is_an_outcome_of_that_start() {
    let dir = scratch("failed-start");
    // paper-case2's runs take 110 to 160 steps.
    let set = ["--set", "sim.max_steps=120"];
    let mut args = words("sweep paper-case2 --starts random:30 --no-plots --out s");
    args.extend(set);
    let text = run_ok(&args, &dir);
    assert!(text.contains("integration_failed"), "{text}");
    assert!(!text.contains('{') && !text.contains("StepSize"), "{text}");
    let v: Value = read_json(&dir.join("s/summary.json"));
    let failed = v["outcomes"]["integration_failed"].as_u64().unwrap();
    let converged = v["outcomes"]["converged"].as_u64().unwrap();
    assert!(failed > 0 && converged > 0, "{}", v["outcomes"]);
    assert_eq!(v["total"], 30);
    assert_eq!(v["worst"]["integration_failed"]["failure"], "too_many_steps");
    let rows = std::fs::read_to_string(dir.join("s/starts.csv")).unwrap();
    assert!(rows.lines().next().unwrap().ends_with(",failure"));
    let named = rows
        .lines()
        .filter(|l| l.contains(",integration_failed,") && l.ends_with(",too_many_steps"))
        .count();
    assert_eq!(named as u64, failed);
    // Shards of it merge into the same counts.
    for (i, out) in [("1/2", "a"), ("2/2", "b")] {
        let mut args = vec![
            "sweep",
            "paper-case2",
            "--starts",
            "random:30",
            "--no-plots",
            "--quiet",
            "--shard",
            i,
            "--out",
            out,
        ];
        args.extend(set);
        let o = run(&args, &dir);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let o = run(&["merge", "a", "b", "--no-plots", "--quiet", "--out", "m"], &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let m: Value = read_json(&dir.join("m/summary.json"));
    assert_eq!(m["outcomes"], v["outcomes"]);
    assert_eq!(
        std::fs::read_to_string(dir.join("m/starts.csv")).unwrap(),
        rows,
        "merged rows differ from the unsharded sweep's"
    );
    // compare: a column of the table, counted per controller.
    let mut args = words("compare paper-case2 --starts random:8 --no-plots --out c");
    args.extend(set);
    let o = run(&args, &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let md = std::fs::read_to_string(dir.join("c/compare.md")).unwrap();
    assert!(md.contains("| integration failed % |"), "{md}");
    let c: Value = read_json(&dir.join("c/compare.json"));
    assert!(
        c["controllers"][0]["outcomes"]["integration_failed"]
            .as_u64()
            .unwrap()
            > 0
    );
    // simulate: the run's failure in its summary and in the table.
    let mut args = words("simulate paper-case2 --no-plots --out r");
    args.extend(set);
    let o = run(&args, &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let r: Value = read_json(&dir.join("r/summary.json"));
    let failures: Vec<&Value> = r["runs"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|run| run["outcome"] == "integration_failed")
        .collect();
    assert!(!failures.is_empty());
    for f in failures {
        assert_eq!(f["failure"]["kind"], "too_many_steps");
    }
}

/// Ctrl-C (SIGINT, exit 130) stops compare and robustness, and SIGTERM
/// (exit 143) stops sweep, compare and robustness alike: files whole,
/// marked interrupted, no debris.
#[test]
fn interrupted_and_terminated_runs_write_what_is_done() {
    // One folder a signal, shared by its runs.
    let (interrupt, term) = (scratch("interrupt"), scratch("term"));
    for (args, file, sig, code) in [
        (
            "compare case1-paper --starts random:400000 --quiet --no-plots --out c",
            "c/compare.json",
            "-INT",
            130,
        ),
        (
            "robustness case1-paper --error baseline --sizes=0,0.1 --starts random:400000 --out r",
            "r/robustness.json",
            "-INT",
            130,
        ),
        (
            "sweep paper-case1 --starts random:400000 --quiet --no-plots --out s",
            "s/summary.json",
            "-TERM",
            143,
        ),
        (
            "compare paper-case1 --starts random:400000 --quiet --no-plots --out c",
            "c/compare.json",
            "-TERM",
            143,
        ),
        (
            "robustness paper-case1 --error baseline --sizes=0,0.1 --starts random:400000 --out r",
            "r/robustness.json",
            "-TERM",
            143,
        ),
    ] {
        let dir = if sig == "-INT" { &interrupt } else { &term };
        stop_a_long_run(dir, &words(args), file, sig, code);
    }
}

/// A second Ctrl-C exits at once: a sweep stopped by the first one is
/// drawing its basin maps (seconds in a debug build) when the second comes,
/// and exits 130 right away without writing its set. compare and
/// robustness exit 130 too, and never leave a torn file.
#[test]
fn a_second_ctrl_c_exits_at_once() {
    let dir = scratch("second");
    for (args, file) in [
        (
            "sweep paper-case1 --starts random:400000 --quiet --out s",
            "s/summary.json",
        ),
        (
            "compare paper-case1 --starts random:400000 --quiet --out c",
            "c/compare.json",
        ),
        (
            "robustness paper-case1 --error baseline --sizes=0,0.1 --starts random:400000 --out r",
            "r/robustness.json",
        ),
    ] {
        let args = words(args);
        let child = spawn(&args, &dir, Stdio::null());
        std::thread::sleep(Duration::from_millis(2500));
        signal(&child, "-INT");
        std::thread::sleep(Duration::from_millis(300));
        let second = Instant::now();
        let _ = Command::new("kill")
            .args(["-INT", &child.id().to_string()])
            .status();
        let o = wait_within(
            child,
            Duration::from_secs(30),
            &format!("{args:?} after two Ctrl-C"),
        );
        assert_eq!(o.status.code(), Some(130), "{args:?}: {}", stderr(&o));
        assert!(
            second.elapsed() < Duration::from_secs(10),
            "{args:?}: {:?} after the second Ctrl-C",
            second.elapsed()
        );
        let path = dir.join(file);
        if args[0] == "sweep" {
            assert!(
                !path.exists(),
                "the sweep went on writing its set after the second Ctrl-C"
            );
        } else if path.exists() {
            let v: Value = read_json(&path);
            assert_eq!(v["interrupted"], true, "{file}");
        }
    }
}

/// `merge` onto a full disk (a file-size limit): non-zero, a plain message,
/// no temporary file, and the previous merge's set whole.
#[test]
fn a_merge_that_cannot_write_leaves_no_debris() {
    let dir = scratch("merge-full");
    shards(&dir);
    let o = run(&["merge", "s1", "s2", "--out", "m"], &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let before = std::fs::read(dir.join("m/summary.json")).unwrap();
    let bin = env!("CARGO_BIN_EXE_fovservo");
    let cmd = format!("ulimit -f 8; exec {bin} merge s1 s2 --out m");
    let o = sh(&cmd, &dir);
    assert!(!o.status.success(), "{cmd}: exit 0");
    let e = stderr(&o);
    assert!(e.contains("File too large") && !e.contains('{'), "{e}");
    assert_no_debris(&dir);
    assert_eq!(std::fs::read(dir.join("m/summary.json")).unwrap(), before);
}
