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
    let starts = Starts::new(
        &sim.model,
        StartSpec {
            layout: Layout::Random(n),
            space: Space::Task,
            seed: 3,
            max_speed: 0.0,
        },
    );
    let mut summary = Summary::default();
    let stop = std::sync::atomic::AtomicBool::new(false);
    sweep::run(&lp, &starts, 0..n, &stop, |rows, _| {
        rows.iter().for_each(|r| summary.add(r))
    })
    .unwrap();
    (summary.outcomes[1] + summary.outcomes[2], summary.total)
}

#[test]
fn the_shield_keeps_a_30_hz_noisy_late_camera_in_view() {
    let (exits, total) = sweep_exits("sampled-case1", true, 400);
    assert_eq!(total, 400);
    assert_eq!(
        exits, 0,
        "{exits} of {total} starts left the view with the shield"
    );
    // Without it the same starts leave: the test can fail.
    let (exits, _) = sweep_exits("sampled-case1", false, 400);
    assert!(exits > 100, "only {exits} exits without the shield");
}

#[test]
fn the_point_mass_shield_keeps_the_view_and_the_energy_level() {
    let (exits, total) = sweep_exits("sampled-point-mass", true, 300);
    assert_eq!(total, 300);
    assert_eq!(
        exits, 0,
        "{exits} of {total} point-mass starts left the view with the shield"
    );
}
