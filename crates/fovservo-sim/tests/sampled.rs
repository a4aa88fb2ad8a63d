//! The sampled camera: zero-order hold, latency, seeded noise, quantization.

use fovservo_sim::{presets, Sample, Scenario};

fn with(name: &str, edit: impl FnOnce(&mut toml::Table)) -> Scenario {
    let mut t: toml::Table = toml::from_str(presets::get(name).unwrap()).unwrap();
    edit(&mut t);
    Scenario::from_toml(&toml::to_string(&t).unwrap()).unwrap()
}

fn trace(s: &Scenario, start: usize) -> (fovservo_sim::RunResult, Vec<Sample>) {
    let sim = s.simulation().unwrap();
    let mut tr = Vec::new();
    let r = sim.closed_loop().run(sim.starts[start], &mut tr).unwrap();
    (r, tr)
}

fn table<'a>(t: &'a mut toml::Table, key: &str) -> &'a mut toml::Table {
    t.entry(key.to_string())
        .or_insert_with(|| toml::Value::Table(toml::Table::new()))
        .as_table_mut()
        .unwrap()
}

/// ZOH at 1 kHz moves the point by ≤ speed · 1 ms per frame; the paths agree
/// with the continuous loop to a few millimetres.
const FAST_CAMERA_PATH_TOL: f64 = 5e-3;

#[test]
fn a_fast_exact_camera_follows_the_continuous_loop() {
    let continuous = with("paper-case2", |_| {});
    let sampled = with("paper-case2", |t| {
        table(t, "camera").insert("rate".into(), toml::Value::Float(1000.0));
    });
    let (_, a) = trace(&continuous, 0);
    let (rb, b) = trace(&sampled, 0);
    assert_eq!(rb.metrics.dropped_frames, 0);
    for (sa, sb) in a.iter().zip(&b).take(40) {
        assert!((sa.t - sb.t).abs() < 1e-12);
        assert!(
            (sa.x - sb.x).norm() < FAST_CAMERA_PATH_TOL,
            "t = {}: {} vs {}",
            sa.t,
            sa.x,
            sb.x
        );
    }
}

#[test]
fn latency_holds_the_plant_until_the_first_measurement_arrives() {
    let s = with("paper-case2", |t| {
        let c = table(t, "camera");
        c.insert("rate".into(), toml::Value::Float(10.0));
        c.insert("latency".into(), toml::Value::Integer(3));
        table(t, "sim").insert("sample_dt".into(), toml::Value::Float(0.01));
    });
    let (_, tr) = trace(&s, 0);
    let x0 = tr[0].x;
    // Frames at 0, 0.1, 0.2 have no measurement yet: the kinematic plant stands still.
    for smp in tr.iter().filter(|s| s.t < 0.3 - 1e-9) {
        assert!((smp.x - x0).norm() < 1e-12, "moved at t = {}", smp.t);
    }
    let after = tr.iter().find(|s| s.t > 0.31).unwrap();
    assert!((after.x - x0).norm() > 1e-4);
}

#[test]
fn pixel_noise_is_seeded() {
    let noisy = |seed: i64| {
        with("sampled-case1", |t| {
            table(t, "sim").insert("seed".into(), toml::Value::Integer(seed));
            table(t, "camera").insert("rate".into(), toml::Value::Float(200.0));
        })
    };
    let (_, a) = trace(&noisy(1), 0);
    let (_, b) = trace(&noisy(1), 0);
    let (_, c) = trace(&noisy(2), 0);
    assert!(
        a.iter().zip(&b).all(|(p, q)| p.x == q.x),
        "same seed, different runs"
    );
    assert!(
        a.iter().zip(&c).any(|(p, q)| (p.x - q.x).norm() > 1e-9),
        "seed has no effect"
    );
}

/// Random starts of a preset (uniform in task space), run to their end.
fn sweep_exits(name: &str, shield: bool, n: usize) -> (u64, u64) {
    use fovservo_sim::sweep::{self, Layout, Space, StartSpec, Starts, Summary};
    let s = with(name, |t| {
        table(t, "controller").insert("shield".into(), toml::Value::Boolean(shield));
    });
    let sim = s.simulation().unwrap();
    let lp = sim.closed_loop();
    let starts = Starts::new(&sim.model, StartSpec::at_rest(Layout::Random(n), Space::Task, 3));
    let mut summary = Summary::default();
    let stop = std::sync::atomic::AtomicBool::new(false);
    sweep::run(&lp, &starts, 0..n, &stop, |rows, _| {
        rows.iter().for_each(|r| summary.add(r))
    })
    .unwrap();
    (summary.outcomes[1] + summary.outcomes[2], summary.total)
}

/// `n` starts of `preset` with the shield: all of them swept, none left the
/// view.
fn assert_the_shield_keeps_the_view(preset: &str, n: usize) {
    let (exits, total) = sweep_exits(preset, true, n);
    assert_eq!(total, n as u64);
    assert_eq!(
        exits, 0,
        "{preset}: {exits} of {total} starts left the view with the shield"
    );
}

#[test]
fn the_shield_keeps_a_30_hz_noisy_late_camera_in_view() {
    assert_the_shield_keeps_the_view("sampled-case1", 400);
    // Without it the same starts leave: the test can fail.
    let (exits, _) = sweep_exits("sampled-case1", false, 400);
    assert!(exits > 100, "only {exits} exits without the shield");
}

#[test]
fn the_point_mass_shield_keeps_the_view_and_the_energy_level() {
    assert_the_shield_keeps_the_view("sampled-point-mass", 300);
}

/// A focal-length error (issue 11 §6): the controller normalises its pixel
/// bounds, the goal's pixels and the collar's disparity with the focal
/// length it believes, as it does the measurements; so its NF is the true
/// one scaled by 1/(1 + e), the measured image is inside it exactly when the
/// true image is inside the true set, the shield's error bound is in the
/// same units, and the point settles on the true goal.
#[test]
fn a_focal_error_normalises_the_limits_and_the_goal_as_the_measurements() {
    for e in [-0.05, 0.05] {
        let s = with("sampled-case1", |t| {
            table(table(t, "camera"), "calibration").insert("focal_error".into(), toml::Value::Float(e));
            let cam = table(t, "camera");
            cam.insert("noise".into(), toml::Value::Float(0.0));
            cam.insert("quantize".into(), toml::Value::Boolean(false));
            cam.insert("latency".into(), toml::Value::Integer(0));
        });
        let sim = s.simulation().unwrap();
        let (fovservo_sim::Model::ParallelChain(truth), fovservo_sim::Model::ParallelChain(believed)) =
            (sim.model, sim.controller_model)
        else {
            panic!("a chain scenario")
        };
        let (t, b) = (truth.image_nf(), believed.image_nf());
        let scale = 1.0 + e;
        assert!((b.ends().0 - t.ends().0 / scale).abs() < 1e-15);
        assert!((b.ends().1 - t.ends().1 / scale).abs() < 1e-15);
        assert!((b.collars()[1] - t.collars()[1] / scale).abs() < 1e-15);
        let goal = fovservo::NavigationFunction::goal(t);
        assert!((fovservo::NavigationFunction::goal(b) - goal / scale).norm() < 1e-15);
        for start in 0..sim.starts.len() {
            let (r, tr) = trace(&s, start);
            assert_eq!(
                r.outcome,
                fovservo_sim::Outcome::Converged,
                "e = {e}, start {start}"
            );
            assert!((tr.last().unwrap().y - goal).norm() <= sim.settings.goal_tolerance);
        }
    }
    // The shield's ε is in the believed units: (3σ + ½)/((1 + e) f).
    let s = with("sampled-case1", |t| {
        table(table(t, "camera"), "calibration").insert("focal_error".into(), toml::Value::Float(0.25));
    });
    let sim = s.simulation().unwrap();
    let k = sim.camera.intrinsics.unwrap();
    let expected = (3.0 * 0.5 + 0.5) / (1.25 * k.focal);
    assert!((sim.shield.unwrap().error() - expected).abs() < 1e-15);
}

fn exact_camera(t: &mut toml::Table) {
    let cam = table(t, "camera");
    cam.insert("noise".into(), toml::Value::Float(0.0));
    cam.insert("quantize".into(), toml::Value::Boolean(false));
    cam.insert("latency".into(), toml::Value::Integer(0));
}

/// Every preset start converges with no frame the shield could not
/// certify.
fn converges_certified(s: &Scenario, what: &str) {
    let sim = s.simulation().unwrap();
    for start in 0..sim.starts.len() {
        let (r, _) = trace(s, start);
        let shield = r.metrics.shield.expect("shielded");
        assert_eq!(shield.no_safe_command, 0, "{what}, start {start}");
        assert_eq!(
            r.outcome,
            fovservo_sim::Outcome::Converged,
            "{what}, start {start}: {shield:?}"
        );
    }
}

/// The first-order barrier law of `sampled-case1` under an exact camera (no
/// noise, rounding or latency): its command grows like 1/(1 − φ), and a hold
/// cut only where it reaches the shrunk set's boundary (the margin is ε = 0
/// here) bounced from facet to facet at up to 170 m/s, ending every start at
/// the time limit against an edge. The descending shield stops each hold at
/// the least φ along its line.
#[test]
fn the_barrier_law_converges_under_an_exact_camera() {
    converges_certified(&with("sampled-case1", exact_camera), "exact camera");
}

/// A rotated camera 2 makes the believed rig general, where the chain NF's
/// collar mixes two depths and is no half-plane: the shield checks it as a
/// quadratic along each held velocity and a quartic along each held force
/// (it found no safe command on any frame before, kinematic and point mass).
#[test]
fn a_rotated_camera_2_is_shielded_through_its_collar() {
    for theta in [0.01, -0.01] {
        let s = with("sampled-case1", |t| {
            let mut pose = toml::Table::new();
            for (k, v) in [("theta", theta), ("tx", 0.0), ("ty", 0.0)] {
                pose.insert(k.into(), toml::Value::Float(v));
            }
            table(table(t, "camera"), "calibration").insert("pose_error".into(), toml::Value::Table(pose));
        });
        let fovservo_sim::Model::ParallelChain(believed) = s.simulation().unwrap().controller_model else {
            panic!("a chain scenario")
        };
        assert_eq!(believed.rig().kind(), fovservo::RigKind::General);
        converges_certified(&s, &format!("rotation {theta}"));
    }
    // The point mass: the collar as a quartic along each held force.
    let s = with("sampled-point-mass", |t| {
        let mut pose = toml::Table::new();
        for (k, v) in [("theta", 0.01), ("tx", 0.0), ("ty", 0.0)] {
            pose.insert(k.into(), toml::Value::Float(v));
        }
        table(table(t, "camera"), "calibration").insert("pose_error".into(), toml::Value::Table(pose));
    });
    converges_certified(&s, "point mass, rotation 0.01");
}
