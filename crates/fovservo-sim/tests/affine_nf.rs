//! The affine-factor NF form (`[nav] form = "affine"`, issue 11 §5) through
//! scenario files: selected and validated like every key, certified
//! numerically on the rigs of the presets (evidence; the proof is in
//! docs/proofs.md).

use fovservo::{Form, NavigationFunction};
use fovservo_sim::certify::{certify, certify_box, Effort};
use fovservo_sim::scenario::source_of;
use fovservo_sim::{AnyScenario, Model, Scenario};

/// A preset's source with extra `[nav]` keys (the `k` line replaced when given).
fn with_nav(name: &str, form: &str, k: Option<f64>) -> String {
    let src = source_of(name).unwrap();
    let mut out = String::new();
    let mut in_nav = false;
    for line in src.lines() {
        let trimmed = line.trim_start();
        if trimmed.starts_with('[') {
            in_nav = trimmed.starts_with("[nav]");
            out.push_str(line);
            out.push('\n');
            if in_nav {
                out.push_str(&format!("form = \"{form}\"\n"));
                if let Some(k) = k {
                    out.push_str(&format!("k = {k:?}\n"));
                }
            }
            continue;
        }
        if in_nav && ((k.is_some() && trimmed.starts_with("k ")) || trimmed.starts_with("form ")) {
            continue;
        }
        out.push_str(line);
        out.push('\n');
    }
    out
}

#[test]
fn the_form_key_selects_the_affine_nf_on_every_rig_kind() {
    let s = Scenario::from_toml(&with_nav("paper-case1", "affine", Some(2.0))).unwrap();
    let Model::ParallelChain(p) = s.model else {
        panic!()
    };
    assert_eq!(p.image_nf().form(), Form::Affine);
    assert!((p.image_nf().k() - 2.0).abs() < 1e-15);
    let s = Scenario::from_toml(&with_nav("paper-case2", "affine", Some(2.0))).unwrap();
    let Model::RigBox(p) = s.model else { panic!() };
    assert_eq!(p.image_nf().form(), Form::Affine);
    assert!(p.image_nf().k().is_some_and(|k| (k - 2.0).abs() < 1e-15));
    let s = Scenario::from_toml(&with_nav("paper-case1", "paper", None)).unwrap();
    let Model::ParallelChain(p) = s.model else {
        panic!()
    };
    assert_eq!(p.image_nf().form(), Form::Paper);
    let AnyScenario::Stereo(s) =
        AnyScenario::from_toml(&with_nav("stereo-basic", "affine", Some(2.5))).unwrap()
    else {
        panic!()
    };
    assert_eq!(s.model.image_nf().form(), Form::Affine);
}

#[test]
fn bad_forms_and_exponents_name_the_key_the_value_and_what_is_allowed() {
    let e = Scenario::from_toml(&with_nav("paper-case1", "squared", None)).unwrap_err();
    assert_eq!(e.key, "nav.form");
    assert!(
        e.message.contains("\"squared\"") && e.message.contains("\"affine\""),
        "{e}"
    );
    let e = Scenario::from_toml(&with_nav("paper-case1", "affine", Some(1.2))).unwrap_err();
    assert_eq!(e.key, "nav.k");
    assert!(e.message.contains("1.2") && e.message.contains("1.5"), "{e}");
    let e = Scenario::from_toml(&with_nav("paper-case2", "affine", Some(1.5))).unwrap_err();
    assert_eq!(e.key, "nav.k");
    assert!(e.message.contains("1.5") && e.message.contains("= 2"), "{e}");
    let e = Scenario::from_toml(&with_nav("paper-case2", "affine", None)).unwrap_err();
    assert_eq!(e.key, "nav.k", "{e}");
    let e = AnyScenario::from_toml(&with_nav("stereo-basic", "affine", Some(2.0))).unwrap_err();
    assert_eq!(e.key, "nav.k");
    assert!(e.message.contains("2.5"), "{e}");
    // The paper's box NF takes no k.
    let e = Scenario::from_toml(&with_nav("paper-case2", "paper", Some(2.0))).unwrap_err();
    assert_eq!(e.key, "nav.k", "{e}");
}

/// `check-rig`'s numerical certificate (lattice gradient ratio, Newton runs,
/// flows) on the affine box NF of the Case 2 and general presets: evidence
/// beside the proof.
#[test]
fn the_affine_box_nf_certifies_on_the_box_presets() {
    for name in ["paper-case2", "general-quad"] {
        for k in [2.0, 4.0] {
            let s = Scenario::from_toml(&with_nav(name, "affine", Some(k))).unwrap();
            let Model::RigBox(p) = s.model else { panic!() };
            let effort = Effort {
                grid: 24,
                flows: 25,
                seed: 3,
                keep_paths: 0,
            };
            let c = certify_box(p.rig(), *p.image_nf(), effort).unwrap();
            assert!(c.holds(), "{name}, k = {k}: {c:?}");
            assert!(c.newton.0 > 0, "{name}: no Newton run converged: {c:?}");
            assert!(p.image_nf().value(&p.image_nf().goal()).unwrap().abs() < 1e-15);
        }
    }
}

#[test]
fn the_affine_prism_nf_certifies() {
    for k in [2.5, 4.0] {
        let AnyScenario::Stereo(s) =
            AnyScenario::from_toml(&with_nav("stereo-basic", "affine", Some(k))).unwrap()
        else {
            panic!()
        };
        let c = certify(
            &s.model,
            Effort {
                flows: 300,
                grid: 16,
                seed: 3,
                keep_paths: 0,
            },
        );
        assert!(c.holds(), "k = {k}: {c:?}");
        assert!(c.newton.0 > 0, "k = {k}: no Newton run converged: {c:?}");
    }
}

/// Issue 16, certificates for every start: with `Settings::alpha_per_start`
/// the second-order law raises α where a moving start's certificate fails;
/// then every start (inside the safe set, finite speed) is certified and none
/// of them leaves the view.
#[test]
fn alpha_per_start_certifies_every_moving_start() {
    use fovservo_sim::closed_loop::Outcome;
    use fovservo_sim::sweep::{Layout, Space, StartSpec, Starts};
    use fovservo_sim::AnyLoop;
    let sc = Scenario::load("paper-case1").unwrap();
    let mut sim = sc.simulation().unwrap();
    sim.settings.t_end = 20.0;
    let spec = StartSpec {
        layout: Layout::Random(200),
        space: Space::Task,
        seed: 3,
        max_speed: 4.0,
    };
    let starts = Starts::new(&sc.model, spec);
    let run_all = |sim: &fovservo_sim::Simulation| {
        let AnyLoop::Chain(lp) = sim.closed_loop() else {
            panic!()
        };
        let (mut uncertified, mut raised, mut exits) = (0, 0, 0);
        for i in 0..starts.count() {
            let Some(start) = starts.start(i) else { continue };
            let r = lp.run(start, &mut ()).unwrap();
            let m = &r.metrics;
            if m.raised_alpha.is_some() {
                raised += 1;
            } else if !m.certificate.is_some_and(|c| c.holds()) {
                uncertified += 1;
            }
            if matches!(r.outcome, Outcome::LeftFov | Outcome::BehindCamera) {
                exits += 1;
            }
        }
        (uncertified, raised, exits)
    };
    let (uncertified, raised, _) = run_all(&sim);
    assert!(
        uncertified > 20,
        "the test needs starts the plain α does not certify: {uncertified}"
    );
    assert_eq!(raised, 0);
    sim.settings.alpha_per_start = Some(0.05);
    let (uncertified_after, raised_after, exits_after) = run_all(&sim);
    eprintln!(
        "paper-case1, 200 random starts up to 4 m/s: {uncertified} uncertified at α = 100; with α per start \
         {raised_after} raised, {uncertified_after} uncertified, {exits_after} exits"
    );
    assert_eq!(uncertified_after, 0);
    assert_eq!(raised_after, uncertified);
    assert_eq!(exits_after, 0);
}
