//! Every shield against its held motion (issue 11 §1–2): random states,
//! commands and measurement errors; each hold the shield certifies (no
//! event) is checked densely (`DENSE` points) from a true start anywhere in
//! the measurement's error box: it must stay in the shrunk safe set, and, for
//! a point mass whose start the shield certifies, below the energy level.
//!
//! Shields: kinematic and point mass, each on Case 1 (chain NF), Case 1's
//! chain NF on a rig with camera 2 turned (its collar a facet of two
//! depths), Case 2 (box NF, the cameras do not share their depth) and a
//! rectified stereo pair placed off the world origin (prism NF). The
//! kinematic properties drive both [`Shield::scale_velocity`] and, on the
//! NF's own direction, [`Shield::scale_velocity_descending`]. The number of cases per property
//! is proptest's default (256) unless `PROPTEST_CASES` says otherwise; the
//! issue's 10⁶ per shield is `PROPTEST_CASES=1000000 cargo test --release -p
//! fovservo --test shield_holds -- NAME`, one property at a time
//! (docs/sampled.md lists the runs and what has been measured).

use fovservo::control::{AffineRatios, PolytopeNf, SafeImage, Shield};
use fovservo::stereo::{Mat3, PrismNf, StereoPullback, StereoRig, Vec3};
use fovservo::{ChainNf, Fov, Mat2, MatN, PlanarCamera, Pose2, Pullback, Real, Rig, SecondOrder, Vec2, VecN};
use proptest::prelude::*;

mod common;
use common::case2;

/// Points checked along each hold.
const DENSE: usize = 1000;
/// The frame period \[s\].
const HOLD: Real = 1.0 / 30.0;
/// Rounding allowance of a distance (normalised image units): the shield's
/// checks are exact, so only floating-point error separates them from the
/// dense check.
const DISTANCE_ROUNDING: Real = 1e-9;
/// Rounding allowance of the energy, relative to the level.
const ENERGY_ROUNDING: Real = 1e-9;

fn case1() -> Pullback<ChainNf<2>> {
    common::case1(1.0, (-0.5, 0.5), 0.1, Vec2::new(-0.1, 0.15))
}

/// Case 1's chain NF on a rig whose camera 2 is turned by 0.05 rad: the
/// cameras no longer share their depth, so the collar is a facet of two
/// depths (no half-plane).
fn turned() -> Pullback<ChainNf<2>> {
    let fov = Fov::new(-0.5, 0.5).unwrap();
    let case1 = Rig::parallel(1.0, fov).unwrap();
    let [c1, c2] = *case1.cameras();
    let t = c2.cam_from_world.translation();
    let c2 = PlanarCamera::new(Pose2::new(c2.cam_from_world.angle() + 0.05, t[0], t[1]), fov);
    let rig = Rig::general(c1, c2).unwrap();
    let nf = ChainNf::new(-0.5, 0.5, &[0.0, 0.1, 0.0], 4.0, Vec2::new(-0.1, 0.15)).unwrap();
    Pullback::new(rig, nf).unwrap()
}

fn stereo() -> StereoPullback {
    let (columns, rows) = (Fov::new(-0.6, 0.6).unwrap(), Fov::new(-0.45, 0.45).unwrap());
    // Tilted 30° about the world y axis and moved off the origin.
    let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
    let orientation = Mat3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c);
    let rig = StereoRig::new(0.2, columns, rows)
        .unwrap()
        .with_pose(orientation, Vec3::new(1.0, 0.5, -2.0))
        .unwrap();
    let nf = PrismNf::new(columns, rows, 0.05, 6.0, Vec3::new(-0.1, 0.1, 0.0)).unwrap();
    StereoPullback::new(rig, nf).unwrap()
}

/// An image inside the Case 1 triangle from unit numbers.
fn case1_image(u: &[Real]) -> Vec2 {
    let (lo, hi, rho) = (-0.5, 0.5, 0.1);
    let y1 = lo + u[0] * (hi - lo - rho);
    Vec2::new(y1, y1 + rho + u[1] * (hi - y1 - rho))
}

fn case2_image(u: &[Real]) -> Vec2 {
    Vec2::new(-0.5 + u[0], -0.5 + u[1])
}

fn stereo_image(u: &[Real]) -> Vec3 {
    let (lo, hi, rho) = (-0.6, 0.6, 0.05);
    let y1 = lo + u[0] * (hi - lo - rho);
    Vec3::new(y1, y1 + rho + u[1] * (hi - y1 - rho), -0.45 + 0.9 * u[2])
}

/// The inputs of one case: the measured image, the error bound and margin,
/// where in the error box the truth is, and the command.
#[derive(Debug, Clone)]
struct Case {
    unit_image: Vec<Real>,
    error: Real,
    margin: Real,
    truth: Vec<Real>,
    command: Vec<Real>,
    velocity: Vec<Real>,
    barrier: bool,
}

fn cases(n: usize) -> impl Strategy<Value = Case> {
    (
        prop::collection::vec(0.0..1.0f64, n),
        prop_oneof![Just(0.0), 0.0..0.004f64],
        prop_oneof![Just(0.0), 0.0..0.01f64],
        prop::collection::vec(-1.0..1.0f64, n),
        prop::collection::vec(-1.0..1.0f64, n),
        prop::collection::vec(-1.0..1.0f64, n),
        any::<bool>(),
    )
        .prop_map(
            |(unit_image, error, margin, truth, command, velocity, barrier)| Case {
                unit_image,
                error,
                margin,
                truth,
                command,
                velocity,
                barrier,
            },
        )
}

fn vector<const N: usize>(v: &[Real], scale: Real) -> VecN<N> {
    VecN::<N>::from_fn(|i, _| v[i] * scale)
}

/// The least distance over the error box's corners (what the shield calls
/// `now`), or `None` when a corner does not triangulate.
fn least_corner_distance<const N: usize, P: SafeImage<N>>(phi: &P, y: VecN<N>, error: Real) -> Option<Real> {
    let count = if error > 0.0 { 1 << N } else { 1 };
    let mut now = Real::INFINITY;
    for k in 0..count {
        let corner = VecN::<N>::from_fn(|i, _| if (k >> i) & 1 == 1 { 1.0 } else { -1.0 });
        let x = phi.triangulate(if count == 1 { y } else { y + corner * error })?;
        now = now.min(phi.distance(x));
    }
    Some(now)
}

/// The true starts to check: the sampled one, and every corner of the box.
fn true_starts<const N: usize, P: SafeImage<N>>(phi: &P, y: VecN<N>, c: &Case) -> Vec<VecN<N>> {
    let mut out: Vec<_> = phi
        .triangulate(y + vector::<N>(&c.truth, c.error))
        .into_iter()
        .collect();
    if c.error > 0.0 {
        for k in 0..1usize << N {
            let corner = VecN::<N>::from_fn(|i, _| if (k >> i) & 1 == 1 { 1.0 } else { -1.0 });
            out.extend(phi.triangulate(y + corner * c.error));
        }
    }
    out
}

/// The kinematic shield: a certified hold `x + s σ u` stays in the shrunk set.
fn check_velocity<const N: usize, P: SafeImage<N>>(
    phi: &P,
    y: VecN<N>,
    c: &Case,
) -> Result<(), TestCaseError> {
    let Some(now) = least_corner_distance(phi, y, c.error) else {
        return Ok(());
    };
    let shield = Shield::new(HOLD, c.error, c.margin).unwrap();
    let u = vector::<N>(&c.command, 60.0);
    let safe = shield.scale_velocity(phi, y, VecN::<N>::zeros(), u);
    // The descending variant (the NF law's) on the NF's own direction.
    let descent = phi
        .triangulate(y)
        .and_then(|x| phi.gradient(x).ok())
        .map(|g| -g * (u.norm() / g.norm().max(Real::MIN_POSITIVE)));
    let descending = descent.map(|d| (d, shield.scale_velocity_descending(phi, y, VecN::<N>::zeros(), d)));
    for (u, s) in core::iter::once((u, safe)).chain(descending) {
        check_velocity_hold(phi, y, c, now, u, s)?;
    }
    if let Some((d, s)) = descending {
        // Never beyond the safe factor.
        let plain = shield.scale_velocity(phi, y, VecN::<N>::zeros(), d);
        prop_assert!(
            s.factor <= plain.factor,
            "descending {} above safe {}",
            s.factor,
            plain.factor
        );
    }
    Ok(())
}

/// One kinematic hold checked densely from every true start.
fn check_velocity_hold<const N: usize, P: SafeImage<N>>(
    phi: &P,
    y: VecN<N>,
    c: &Case,
    now: Real,
    u: VecN<N>,
    s: fovservo::control::Shielded<N>,
) -> Result<(), TestCaseError> {
    prop_assert!((s.command - u * s.factor).norm() <= 1e-12 * u.norm(), "turned");
    if s.event.is_some() {
        return Ok(());
    }
    let need = c.margin.min(now);
    // The band, or at worst the safe set itself (never further out than now).
    prop_assert!(s.kept >= need.min(0.0), "kept {} below {}", s.kept, need.min(0.0));
    prop_assert!(s.kept <= need, "kept {} above {need}", s.kept);
    for x0 in true_starts(phi, y, c) {
        for k in 0..=DENSE {
            let t = HOLD * k as Real / DENSE as Real;
            let d = phi.distance(x0 + s.command * t);
            prop_assert!(
                d >= s.kept - DISTANCE_ROUNDING,
                "distance {d} < {} at s = {t}, factor {}",
                s.kept,
                s.factor
            );
        }
    }
    Ok(())
}

/// The point-mass shield: a certified hold `x + v s + ½ a s²` stays in the
/// shrunk set and, from a start the shield certifies, below the level.
fn check_force<const N: usize, F: PolytopeNf<N>, C: AffineRatios<N>>(
    phi: &Pullback<F, C, N>,
    y: VecN<N>,
    c: &Case,
) -> Result<(), TestCaseError> {
    let Some(now) = least_corner_distance(phi, y, c.error) else {
        return Ok(());
    };
    let law = SecondOrder::<N>::new(100.0, MatN::<N>::identity() * 20.0, None)
        .unwrap()
        .with_barrier(c.barrier);
    let mass = 1.0;
    let shield = Shield::new(HOLD, c.error, c.margin).unwrap();
    let Some(at) = phi.triangulate(y).and_then(|x| phi.evaluate(x).ok()) else {
        return Ok(());
    };
    let v = vector::<N>(&c.velocity, 6.0);
    let nf = -at.grad_task * (law.alpha() * law.gradient_scale(at.phi));
    let rest = -(law.damping() * v);
    let s = shield.scale_force(phi, y, VecN::<N>::zeros(), v, nf, rest, &law, mass, |f| f / mass);
    if s.event.is_some() {
        return Ok(());
    }
    let a = s.command / mass;
    let need = c.margin.min(now);
    // The band, or at worst the safe set itself (never further out than now).
    prop_assert!(s.kept >= need.min(0.0), "kept {} below {}", s.kept, need.min(0.0));
    prop_assert!(s.kept <= need, "kept {} above {need}", s.kept);
    let level = law.certificate_from(1.0, 0.0).level;
    let box_bound = phi.value_bound(y - VecN::<N>::repeat(c.error), y + VecN::<N>::repeat(c.error));
    let certified = law
        .certificate_from(box_bound.min(1.0), 0.5 * mass * v.norm_squared())
        .energy
        < level;
    for x0 in true_starts(phi, y, c) {
        for k in 0..=DENSE {
            let t = HOLD * k as Real / DENSE as Real;
            let x = x0 + v * t + a * (0.5 * t * t);
            let d = phi.distance(x);
            prop_assert!(
                d >= s.kept - DISTANCE_ROUNDING,
                "distance {d} < {} at s = {t}, factor {}",
                s.kept,
                s.factor
            );
            if certified {
                let e = law.certificate_from(phi.value(x).unwrap(), 0.5 * mass * (v + a * t).norm_squared());
                prop_assert!(
                    e.energy < level * (1.0 + ENERGY_ROUNDING),
                    "energy {} ≥ {level} at s = {t}, factor {}",
                    e.energy,
                    s.factor
                );
            }
        }
    }
    Ok(())
}

/// One property a row: the test's name, the dimension, the NF, the image
/// from unit numbers, and the shield checked (`check_velocity`: kinematic,
/// `check_force`: point mass).
macro_rules! shield_properties {
    ($($name:ident: $n:literal, $phi:ident, $image:ident, $check:ident;)*) => {
        proptest! {
            $(
                #[test]
                fn $name(c in cases($n)) {
                    $check(&$phi(), $image(&c.unit_image), &c)?;
                }
            )*
        }
    };
}

shield_properties! {
    kinematic_shield_case1: 2, case1, case1_image, check_velocity;
    kinematic_shield_turned_chain: 2, turned, case1_image, check_velocity;
    point_mass_shield_turned_chain: 2, turned, case1_image, check_force;
    kinematic_shield_case2_box: 2, case2, case2_image, check_velocity;
    kinematic_shield_stereo: 3, stereo, stereo_image, check_velocity;
    point_mass_shield_case1: 2, case1, case1_image, check_force;
    point_mass_shield_case2_box: 2, case2, case2_image, check_force;
    point_mass_shield_stereo: 3, stereo, stereo_image, check_force;
}

/// The shrunk set's half-spaces agree with the image-space distance at
/// random points (the table in the shield's `facets` module).
#[test]
fn half_spaces_are_the_shrunk_set() {
    fn agree<const N: usize, P: SafeImage<N>>(phi: &P, mut points: impl Iterator<Item = VecN<N>>) {
        for need in [-0.05, 0.0, 0.01, 0.05] {
            let planes = phi.safe_half_spaces(need).expect("a half-space form");
            for x in points.by_ref().take(2000) {
                let d = phi.distance(x);
                if (d - need).abs() < 1e-9 {
                    continue;
                }
                assert_eq!(
                    planes.contains(x),
                    d >= need,
                    "x = {x}, distance {d}, need {need}"
                );
            }
        }
    }
    let mut seed = 0x2545_f491_4f6c_dd1d_u64;
    let mut unit = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as Real / (1u64 << 53) as Real
    };
    let c1 = case1();
    let c2 = case2();
    let tc = turned();
    let st = stereo();
    let mut u = || unit();
    let planar: Vec<Vec2> = (0..8000)
        .map(|_| Vec2::new(-15.0 + 30.0 * u(), -2.0 + 16.0 * u()))
        .collect();
    agree(&c1, planar.iter().copied());
    agree(&c2, planar.iter().copied());
    agree(&tc, planar.iter().copied());
    let spatial: Vec<Vec3> = (0..8000)
        .map(|_| Vec3::new(-6.0 + 12.0 * u(), -4.0 + 8.0 * u(), -8.0 + 12.0 * u()))
        .collect();
    agree(&st, spatial.iter().copied());
}

/// The shields are not vacuous: most random holds are certified.
#[test]
fn most_random_holds_are_certified() {
    let phi = case1();
    let shield = Shield::new(HOLD, 0.002, 0.004).unwrap();
    let law = SecondOrder::new(100.0, Mat2::identity() * 20.0, None).unwrap();
    let (mut certified, mut total) = (0, 0);
    for i in 0..400 {
        let u = [(i % 20) as Real / 20.0 + 0.025, (i / 20) as Real / 20.0 + 0.025];
        let y = case1_image(&u);
        let x = phi.rig().triangulate(y).unwrap();
        let at = phi.evaluate(x).unwrap();
        let v = Vec2::new(1.0, -0.5);
        let s = shield.scale_force(
            &phi,
            y,
            Vec2::zeros(),
            v,
            -at.grad_task * 100.0,
            -v * 20.0,
            &law,
            1.0,
            |f| f,
        );
        total += 1;
        certified += usize::from(s.event.is_none());
    }
    assert!(certified * 10 >= total * 9, "{certified} of {total}");
}
