//! The affine-factor NF form (`[nav] form = "affine"`, issue 11 §5) through
//! scenario files: selected and validated like every key, certified
//! numerically on the rigs of the presets (evidence; the proof is in
//! docs/proofs.md).

use fovservo::{Form, NavigationFunction};
use fovservo_sim::certify::certify_nf;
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
        if in_nav && k.is_some() && trimmed.starts_with("k ") {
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
    assert_eq!(p.image_nf().k(), 2.0);
    let s = Scenario::from_toml(&with_nav("paper-case2", "affine", Some(2.0))).unwrap();
    let Model::RigBox(p) = s.model else { panic!() };
    assert_eq!(p.image_nf().form(), Form::Affine);
    assert_eq!(p.image_nf().k(), Some(2.0));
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
    assert_eq!(s.phi.image_nf().form(), Form::Affine);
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
            let c = certify_nf(p.rig(), *p.image_nf(), 24, 5).unwrap();
            assert!(c.holds(), "{name}, k = {k}: {c:?}");
            assert!(c.newton.0 > 0, "{name}: no Newton run converged: {c:?}");
            assert!(p.image_nf().value(&p.image_nf().goal()).unwrap() == 0.0);
        }
    }
}

#[test]
fn the_affine_prism_nf_certifies() {
    use fovservo_sim::stereo::certify::{certify, Effort};
    for k in [2.5, 4.0] {
        let AnyScenario::Stereo(s) =
            AnyScenario::from_toml(&with_nav("stereo-basic", "affine", Some(k))).unwrap()
        else {
            panic!()
        };
        let c = certify(
            &s.phi,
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
