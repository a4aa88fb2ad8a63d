//! The 3-D closed loop: presets converge and never leave the view; the
//! energy never rises for the second-order law; a sweep of random starts
//! shows no FOV exit.

use std::sync::atomic::AtomicBool;

use fovservo_sim::stereo::sweep::{self, StereoStarts};
use fovservo_sim::stereo::StereoScenario;
use fovservo_sim::sweep::{Layout, Space, StartSpec, Summary};
use fovservo_sim::{AnyScenario, Outcome};

fn stereo(name: &str) -> StereoScenario {
    match AnyScenario::load(name).unwrap() {
        AnyScenario::Stereo(s) => s,
        AnyScenario::Planar(_) => panic!("{name} is not a stereo preset"),
    }
}

#[test]
fn presets_converge_in_view() {
    for name in ["stereo-basic", "stereo-point-mass"] {
        let sc = stereo(name);
        let sim = sc.simulation().unwrap();
        let lp = sc.closed_loop(&sim);
        for start in &sim.starts {
            let mut trace = Vec::new();
            let r = lp.run(*start, Some(&mut trace)).unwrap();
            assert_eq!(r.outcome, Outcome::Converged, "{name} from {:?}", start.point);
            assert!(trace.iter().all(|s| s.margin > 0.0));
            if let Some(rise) = r.metrics.max_energy_rise {
                assert!(rise < 1e-6, "{name}: energy rose by {rise}");
            }
        }
    }
}

#[test]
fn a_random_sweep_never_leaves_the_view() {
    // All but 0.1% must reach the goal within t_end.
    for (name, n, converged) in [("stereo-basic", 1000, 0.999), ("stereo-point-mass", 300, 0.999)] {
        let sc = stereo(name);
        let sim = sc.simulation().unwrap();
        let lp = sc.closed_loop(&sim);
        let starts = StereoStarts::new(
            &sc.phi,
            StartSpec {
                layout: Layout::Random(n),
                space: Space::Task,
                seed: 7,
                max_speed: 0.0,
            },
        );
        let mut summary = Summary::default();
        let stop = AtomicBool::new(false);
        sweep::run(&lp, &starts, 0..starts.count(), &stop, |rows, _| {
            for r in rows {
                summary.add(r);
            }
        })
        .unwrap();
        assert_eq!(summary.total, n as u64);
        assert_eq!(summary.outcomes[1] + summary.outcomes[2], 0, "{name}: exits");
        assert!(
            summary.outcomes[0] as f64 >= converged * n as f64,
            "{name}: {:?}",
            summary.outcomes
        );
        assert_eq!(summary.certified_exits, 0, "{name}");
    }
}

#[test]
fn the_prism_nf_certifies_on_a_smaller_sample() {
    use fovservo_sim::stereo::certify::{certify, Effort};
    for name in ["stereo-basic", "stereo-point-mass"] {
        let sc = stereo(name);
        let c = certify(
            &sc.phi,
            Effort {
                flows: 500,
                grid: 16,
                seed: 3,
                keep_paths: 5,
            },
        );
        assert!(c.holds(), "{name}: {c:?}");
        assert_eq!(c.flows.0, 500);
        assert!(c.newton.0 > 0, "{name}: no Newton run converged: {c:?}");
    }
}

#[test]
fn stereo_rows_round_trip_through_csv() {
    use fovservo_sim::stereo::sweep::StereoRow;
    let sc = stereo("stereo-basic");
    let sim = sc.simulation().unwrap();
    let lp = sc.closed_loop(&sim);
    let start = sim.starts[0];
    let r = lp.run(start, None).unwrap();
    let image = sc.phi.rig().image(start.point).unwrap();
    use fovservo::NavigationFunction;
    let row = StereoRow::from_run(4, start, image, sc.phi.image_nf().goal(), &r);
    assert_eq!(StereoRow::from_csv(&row.to_csv()).unwrap(), row);
    assert_eq!(
        StereoRow::HEADER.split(',').count(),
        row.to_csv().split(',').count()
    );
}
