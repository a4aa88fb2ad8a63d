//! Conjecture 2.1 numerically: every random rig that satisfies the
//! hypotheses has a certified pulled-back box NF.

use fovservo::{BoxNf, Fov, Mat2, PlanarCamera, Pose2, Rig, Vec2};
use fovservo_sim::certify::{certify_box, Effort};
use fovservo_sim::noise::Gaussian;

/// Perturbations of the orthogonal rig of §2.2 (camera 2 near (1, 1),
/// looking along −x1), with random asymmetric fields of view.
fn random_rig(g: &mut Gaussian) -> Option<Rig> {
    let mut u = |a: f64, b: f64| a + (b - a) * g.uniform();
    let fov1 = Fov::new(u(-0.6, -0.15), u(0.15, 0.6)).ok()?;
    let fov2 = Fov::new(u(-0.6, -0.15), u(0.15, 0.6)).ok()?;
    let th1 = u(-0.25, 0.25);
    let p2 = Vec2::new(1.0 + u(-0.3, 0.3), 1.0 + u(-0.3, 0.3));
    let th2 = -std::f64::consts::FRAC_PI_2 + u(-0.35, 0.35);
    let pose2 = {
        let r = Pose2::new(th2, 0.0, 0.0).rotation();
        let t = -(r * p2);
        Pose2::new(th2, t[0], t[1])
    };
    Rig::general(
        PlanarCamera::new(Pose2::new(th1, 0.0, 0.0), fov1),
        PlanarCamera::new(pose2, fov2),
    )
    .ok()
}

#[test]
fn a_thousand_random_rigs_that_satisfy_the_hypotheses_all_certify() {
    let mut g = Gaussian::new(2024);
    let (mut certified, mut tried, mut failing) = (0, 0, [0usize; 3]);
    while certified < 1000 {
        tried += 1;
        assert!(tried < 20_000, "too few rigs satisfy the hypotheses");
        let Some(rig) = random_rig(&mut g) else { continue };
        let h = rig.visible_set().hypothesis();
        if !h.all() {
            failing[0] += usize::from(!h.compact);
            failing[1] += usize::from(!h.ray_corner_quadrilateral);
            failing[2] += usize::from(!h.baseline_misses);
            continue;
        }
        let [f1, f2] = rig.fovs();
        // A goal away from the centre, K coupled.
        let goal = Vec2::new(f1.min() + 0.3 * f1.width(), f2.min() + 0.6 * f2.width());
        let nf = BoxNf::new(
            [f1.min(), f2.min()],
            [f1.max(), f2.max()],
            Mat2::new(1.0, 0.3, 0.3, 0.7),
            goal,
        )
        .unwrap();
        let effort = Effort {
            grid: 10,
            flows: 9,
            seed: certified as u64,
            keep_paths: 0,
        };
        let c = certify_box(&rig, nf, effort).unwrap();
        assert!(c.holds(), "rig {rig:?} does not certify: {c:?}");
        certified += 1;
    }
    eprintln!("{certified} certified of {tried} random rigs; failing hypotheses (compact, quadrilateral, baseline): {failing:?}");
}

/// The one certifier serves the chain NF of the parallel rig too (which
/// needs no Conjecture 2.1): the paper's form (`paper-case1`) and the
/// affine-factor form with k = 1.5 (`case1-kinematic`).
#[test]
fn the_chain_nf_certifies_on_the_case1_presets_in_both_forms() {
    use fovservo_sim::certify::certify;
    use fovservo_sim::scenario::Model;
    for name in ["paper-case1", "case1-kinematic"] {
        let s = fovservo_sim::Scenario::load(name).unwrap();
        let Model::ParallelChain(p) = s.model else {
            panic!("{name} is not a Case 1 chain scenario")
        };
        let c = certify(
            &p,
            Effort {
                grid: 24,
                flows: 200,
                seed: 5,
                keep_paths: 3,
            },
        );
        assert!(c.holds(), "{name}: {c:?}");
        assert!(c.rig.is_none(), "the chain NF has no Conjecture 2.1 checks");
        assert!(c.newton.0 > 0 && c.boundary_points > 1000, "{name}: {c:?}");
        assert_eq!(c.paths.len(), 3);
        // A kept path runs from its start to the goal point.
        let last = c.paths[0].last().unwrap();
        assert!((last - p.goal_point()).norm() < 1e-9, "{name}: {last:?}");
    }
}

/// A certificate with no flow run does not hold (an empty check is no
/// evidence).
#[test]
fn no_flows_is_no_certificate() {
    use fovservo_sim::certify::certify;
    use fovservo_sim::scenario::Model;
    let s = fovservo_sim::Scenario::load("paper-case2").unwrap();
    let Model::RigBox(p) = s.model else { panic!() };
    let c = certify(
        &p,
        Effort {
            grid: 8,
            flows: 0,
            seed: 1,
            keep_paths: 0,
        },
    );
    assert!(!c.flows_hold() && !c.holds(), "{c:?}");
}
