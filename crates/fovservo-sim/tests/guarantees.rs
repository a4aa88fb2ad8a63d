//! The paper's guarantees, checked by simulation: with the NF controllers
//! the point never leaves the view, φ never rises (first order) and the
//! energy E = αφ + ½q̇ᵀMq̇ never rises (second order).

use fovservo::Vec2;
use fovservo_sim::closed_loop::Outcome;
use fovservo_sim::noise::Gaussian;
use fovservo_sim::{presets, Law, Model, Sample, Scenario, Simulation};

/// How much φ or E may rise between trace samples: the integrator's error
/// (rtol 1e-10) on values of order α.
const RISE_TOL: f64 = 1e-7;

fn check_run(sim: &Simulation, start: fovservo_sim::Start, what: &str) {
    let mut trace: Vec<Sample> = Vec::new();
    let r = sim.closed_loop().run(start, &mut trace).unwrap();
    assert!(
        r.exit.is_none() && r.outcome != Outcome::LeftFov && r.outcome != Outcome::BehindCamera,
        "{what}: {start:?} left the view: {:?}",
        r.exit
    );
    assert!(trace.iter().all(|s| s.margin >= 0.0), "{what}: negative margin");
    match sim.law {
        Law::NfFirst(_) => {
            for w in trace.windows(2) {
                let (a, b) = (w[0].phi.unwrap(), w[1].phi.unwrap());
                assert!(
                    b <= a + RISE_TOL,
                    "{what}: φ rose from {a} to {b} at t = {}",
                    w[1].t
                );
            }
        }
        Law::NfSecond(l) => {
            let rise = r.metrics.max_energy_rise.unwrap_or(0.0);
            assert!(rise <= RISE_TOL * l.alpha(), "{what}: energy rose by {rise}");
            let e0 = trace[0].energy.unwrap();
            assert!(
                trace.iter().all(|s| s.phi.unwrap() <= e0 / l.alpha() + RISE_TOL),
                "{what}: φ > E(0)/α"
            );
        }
        _ => {}
    }
}

#[test]
fn nf_presets_never_leave_the_view_and_never_gain_energy() {
    for name in presets::names() {
        // Stereo presets: tests/stereo_loop.rs.
        let Ok(fovservo_sim::AnyScenario::Planar(s)) = fovservo_sim::AnyScenario::load(name) else {
            continue;
        };
        let sim = s.simulation().unwrap();
        // The guarantee is the paper's: continuous time, exact measurement.
        // Sampled cameras are where it can fail (`sampled-case1` shows it).
        if !matches!(sim.law, Law::NfFirst(_) | Law::NfSecond(_)) || sim.camera.sampling.is_some() {
            continue;
        }
        for start in &sim.starts {
            check_run(&sim, *start, name);
        }
    }
}

/// Random starts uniform in the safe image set, triangulated.
fn random_starts(model: &Model, n: usize, seed: u64) -> Vec<Vec2> {
    let mut g = Gaussian::new(seed);
    let mut out = Vec::new();
    while out.len() < n {
        let y = match model {
            Model::ParallelChain(p) => {
                let (lo, hi) = p.image_nf().ends();
                let rho = p.image_nf().collars()[1];
                let y = Vec2::new(lo + (hi - lo) * g.uniform(), lo + (hi - lo) * g.uniform());
                if y[1] - y[0] <= rho {
                    continue;
                }
                y
            }
            Model::RigBox(p) => {
                let (lo, hi) = (p.image_nf().lower(), p.image_nf().upper());
                Vec2::new(
                    lo[0] + (hi[0] - lo[0]) * g.uniform(),
                    lo[1] + (hi[1] - lo[1]) * g.uniform(),
                )
            }
            Model::ImageChain(_) => unreachable!(),
        };
        out.push(model.rig().unwrap().triangulate(y).unwrap());
    }
    out
}

#[test]
fn nf_controllers_never_leave_the_view_from_random_starts() {
    // The first-order law on a kinematic plant, with the default and the
    // image metric.
    let kinematic = [
        "controller.order=1",
        "controller.alpha=",
        "controller.damping=",
        "plant.kind=\"kinematic\"",
        "plant.mass=",
    ];
    let kinematic_image = [&kinematic[..], &["controller.metric=\"image\""]].concat();
    let cases: &[(&str, &[&str])] = &[
        ("paper-case1", &[]),
        ("case1-paper", &[]),
        ("case1-paper", &kinematic),
        ("case1-paper", &kinematic_image),
        ("paper-case2", &[]),
        ("general-quad", &[]),
    ];
    for (k, (name, sets)) in cases.iter().enumerate() {
        let mut table: toml::Table = toml::from_str(presets::get(name).unwrap()).unwrap();
        for s in *sets {
            let (key, value) = s.split_once('=').unwrap();
            let (tab, field) = key.split_once('.').unwrap();
            let t = table.get_mut(tab).unwrap().as_table_mut().unwrap();
            if value.is_empty() {
                t.remove(field);
            } else {
                t.insert(
                    field.into(),
                    toml::from_str::<toml::Table>(&format!("v = {value}")).unwrap()["v"].clone(),
                );
            }
        }
        table
            .get_mut("sim")
            .unwrap()
            .as_table_mut()
            .unwrap()
            .insert("t_end".into(), toml::Value::Float(15.0));
        table.remove("start");
        let base = Scenario::from_toml(&toml::to_string(&table).unwrap()).unwrap();
        let starts = random_starts(&base.model, 40, 100 + k as u64);
        table.insert(
            "start".into(),
            toml::Value::Table(toml::toml! { points = [[0.0, 0.0]] }),
        );
        let mut points = toml::value::Array::new();
        for p in &starts {
            points.push(toml::Value::Array(vec![
                toml::Value::Float(p[0]),
                toml::Value::Float(p[1]),
            ]));
        }
        table["start"]
            .as_table_mut()
            .unwrap()
            .insert("points".into(), toml::Value::Array(points));
        let s = Scenario::from_toml(&toml::to_string(&table).unwrap()).unwrap();
        let sim = s.simulation().unwrap();
        for start in &sim.starts {
            check_run(&sim, *start, &format!("{name} {sets:?}"));
        }
    }
}

#[test]
fn the_barrier_keeps_the_guarantees_and_reaches_the_goal() {
    // Second order on ψ = ln((1 + ε)/(1 + ε − φ)): E = αψ + ½q̇ᵀMq̇ never
    // rises, no start leaves the view, and the flat layer at k = 4 no longer
    // stalls the paper's Case 1 and the arm.
    // arm-case1's preset law has the barrier already (affine form, k = 1.5,
    // shaped); here it runs on the paper's form at k = 4 like case1-paper.
    let arm_at_k4 = presets::get("arm-case1")
        .unwrap()
        .replace("form = \"affine\"", "form = \"paper\"")
        .replace("k = 1.5", "k = 4.0")
        .replace("shaping = 32.0", "shaping = 0.0")
        .replace("shaped_damping = true", "shaped_damping = false");
    assert!(
        arm_at_k4.contains("barrier = true")
            && arm_at_k4.contains("shaping = 0.0")
            && arm_at_k4.contains("shaped_damping = false")
    );
    let case1 = presets::get("case1-paper")
        .unwrap()
        .replace("[controller]\n", "[controller]\nbarrier = true\n");
    for (name, source) in [("case1-paper", case1), ("arm-case1", arm_at_k4)] {
        let sim = Scenario::from_toml(&source).unwrap().simulation().unwrap();
        let Law::NfSecond(l) = sim.law else {
            panic!("{name} is not a second-order NF scenario")
        };
        assert!(l.barrier());
        for start in &sim.starts {
            check_run(&sim, *start, name);
            let r = sim.closed_loop().run(*start, &mut ()).unwrap();
            assert_eq!(r.outcome, Outcome::Converged, "{name} from {:?}", start.point);
        }
    }
}
