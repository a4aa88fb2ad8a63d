//! The Panda's kinematics and dynamics: internal identities by finite
//! differences, and agreement with MuJoCo 3.17.0 on the same URDF at random
//! states (MuJoCo's numbers are stored in
//! `data/franka_panda/mujoco_reference.json`, written by
//! `examples/mujoco/dynamics_reference.py`).

use fovservo::stereo::Vec3;
use fovservo::Mechanism;
use fovservo_sim::arm::panda::{Panda, M7, Q7};
use fovservo_sim::arm::urdf::{chain_from_urdf, UrdfError};

/// A small deterministic generator (xorshift64*), so the states are the same on every run.
struct Rng(u64);
impl Rng {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let u = (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64;
        lo + (hi - lo) * u
    }
    fn state(&mut self, panda: &Panda) -> (Q7, Q7) {
        let (lo, hi) = (panda.lower(), panda.upper());
        let q = Q7::from_fn(|i, _| self.uniform(lo[i], hi[i]));
        let qd = Q7::from_fn(|_, _| self.uniform(-1.5, 1.5));
        (q, qd)
    }
}

/// `n` random states (q within the joint limits, |q̇_i| ≤ 1.5) of `panda` from `seed`.
fn states(panda: &Panda, seed: u64, n: usize) -> Vec<(Q7, Q7)> {
    let mut rng = Rng(seed);
    (0..n).map(|_| rng.state(panda)).collect()
}

fn rel(a: f64, scale: f64) -> f64 {
    a / scale.max(1.0)
}

#[test]
fn the_vendored_urdf_gives_seven_joints_with_the_published_limits() {
    let p = Panda::vendored();
    let published_lower_4: f64 = "-3.1416".parse().unwrap();
    assert!((p.limits[3].lower - published_lower_4).abs() < 1e-12 && p.limits[3].upper.abs() < 1e-12);
    assert!((p.limits[5].upper - 3.8223).abs() < 1e-12);
    assert!((p.limits[0].effort - 87.0).abs() < 1e-12 && (p.limits[6].effort - 12.0).abs() < 1e-12);
    // Links 1..7 plus hand (0.81) and fingers (2 × 0.1) lumped into link 7.
    let expected = 2.7 + 2.73 + 2.04 + 2.08 + 3.0 + 1.3 + 0.2 + 0.81 + 0.2;
    assert!(
        (p.chain.moving_mass() - expected).abs() < 1e-12,
        "{}",
        p.chain.moving_mass()
    );
    // At q = 0 the arm stands straight up; the flange is 0.333 + 0.316 + 0.384 − 0.107 m high, 0.088 m out.
    let x = p.feature_point(Q7::zeros());
    assert!((x - Vec3::new(0.088, 0.0, 0.926)).norm() < 1e-9, "{x}");
}

#[derive(serde::Deserialize)]
struct Reference {
    mujoco: String,
    gravity: [f64; 3],
    flange_offset_link7_z: f64,
    states: Vec<State>,
}

#[derive(serde::Deserialize)]
struct State {
    q: Vec<f64>,
    q_dot: Vec<f64>,
    mass_matrix: Vec<Vec<f64>>,
    bias: Vec<f64>,
    inverse_at_zero_acceleration: Vec<f64>,
    gravity: Vec<f64>,
    flange: Vec<f64>,
    flange_jacobian: Vec<Vec<f64>>,
}

#[test]
fn dynamics_agree_with_mujoco_at_random_states() {
    let text = include_str!("../data/franka_panda/mujoco_reference.json");
    let r: Reference = serde_json::from_str(text).unwrap();
    assert_eq!(r.mujoco, "3.17.0");
    assert_eq!(r.states.len(), 24);
    let p = Panda::from_urdf(
        fovservo_sim::arm::panda::PANDA_URDF,
        Vec3::new(r.gravity[0], r.gravity[1], r.gravity[2]),
    )
    .unwrap();
    assert!((p.marker[2] - r.flange_offset_link7_z).abs() < 1e-15);
    let (mut worst_m, mut worst_b, mut worst_g, mut worst_x, mut worst_j) =
        (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for s in &r.states {
        let q = Q7::from_column_slice(&s.q);
        let qd = Q7::from_column_slice(&s.q_dot);
        let m_ref = M7::from_fn(|i, j| s.mass_matrix[i][j]);
        let bias_ref = Q7::from_column_slice(&s.bias);
        let inv_ref = Q7::from_column_slice(&s.inverse_at_zero_acceleration);
        let g_ref = Q7::from_column_slice(&s.gravity);
        let m = p.mass_matrix(q);
        let bias = p.chain.bias(&q, &qd);
        let g = p.gravity(q);
        worst_m = worst_m.max(rel((m - m_ref).amax(), m_ref.amax()));
        worst_b = worst_b.max(rel((bias - bias_ref).amax(), bias_ref.amax()));
        worst_b = worst_b.max(rel((bias - inv_ref).amax(), inv_ref.amax()));
        worst_g = worst_g.max(rel((g - g_ref).amax(), g_ref.amax()));
        let (x, j) = p.marker_and_jacobian(&q);
        worst_x = worst_x.max((x - Vec3::from_column_slice(&s.flange)).amax());
        for row in 0..3 {
            for col in 0..7 {
                worst_j = worst_j.max((j[(row, col)] - s.flange_jacobian[row][col]).abs());
            }
        }
    }
    eprintln!("worst relative: M {worst_m:.1e}, bias {worst_b:.1e}, gravity {worst_g:.1e}; flange {worst_x:.1e} m, Jacobian {worst_j:.1e}");
    // MuJoCo computes in double precision from the same numbers; the
    // differences are rounding (measured: at most 3.1e-15 relative).
    assert!(worst_m < 1e-10, "mass matrix: {worst_m}");
    assert!(worst_b < 1e-10, "bias force: {worst_b}");
    assert!(worst_g < 1e-10, "gravity: {worst_g}");
    assert!(worst_x < 1e-12, "flange position: {worst_x}");
    assert!(worst_j < 1e-12, "flange Jacobian: {worst_j}");
}

#[test]
fn the_mass_matrix_is_symmetric_positive_definite() {
    let p = Panda::vendored();
    for (q, _) in states(&p, 0x9E37_79B9_7F4A_7C15, 200) {
        let m = p.mass_matrix(q);
        assert!((m - m.transpose()).amax() < 1e-14);
        let e = m.symmetric_eigenvalues().min();
        assert!(e > 1e-3, "smallest eigenvalue {e} at {q}");
    }
}

#[test]
fn gravity_is_the_gradient_of_the_potential() {
    let p = Panda::vendored();
    let h = 1e-6;
    for (q, _) in states(&p, 11, 50) {
        let fd = Q7::from_fn(|i, _| central(q, i, h, |q| p.chain.potential(&q)));
        let g = p.gravity(q);
        assert!((fd - g).amax() < 1e-6 * g.amax().max(1.0), "{fd} vs {g}");
    }
}

#[test]
fn the_feature_jacobian_matches_finite_differences() {
    let p = Panda::vendored();
    let h = 1e-6;
    for (q, _) in states(&p, 12, 50) {
        let j = p.feature_jacobian(q);
        for i in 0..7 {
            let fd = central(q, i, h, |q| p.feature_point(q));
            assert!(
                (fd - j.column(i)).amax() < 1e-8,
                "column {i}: {fd} vs {}",
                j.column(i)
            );
        }
        // The geometric Jacobian's linear rows are the same; its angular
        // rows give the rotation's rate.
        let g = p.chain.geometric_jacobian(&q, 6, p.marker);
        assert!((g.fixed_rows::<3>(3) - j).amax() < 1e-14);
        for i in 0..7 {
            let dr = central(q, i, h, |q| p.hand_rotation(&q));
            let w = dr * p.hand_rotation(&q).transpose();
            let omega = Vec3::new(w[(2, 1)], w[(0, 2)], w[(1, 0)]);
            assert!((omega - g.fixed_view::<3, 1>(0, i)).amax() < 1e-8);
        }
    }
}

/// `∂f/∂q_k` at `q` by the central difference of step `h`.
fn central<T>(q: Q7, k: usize, h: f64, f: impl Fn(Q7) -> T) -> T
where
    T: std::ops::Sub<Output = T> + std::ops::Div<f64, Output = T>,
{
    let e = Q7::from_fn(|i, _| if i == k { h } else { 0.0 });
    (f(q + e) - f(q - e)) / (2.0 * h)
}

/// `∂M/∂q_k` by central differences.
fn mass_derivatives(p: &Panda, q: Q7, h: f64) -> [M7; 7] {
    core::array::from_fn(|k| central(q, k, h, |q| p.mass_matrix(q)))
}

#[test]
fn coriolis_is_the_christoffel_one_and_m_dot_minus_2c_is_skew() {
    let p = Panda::vendored();
    let h = 1e-6;
    for (q, qd) in states(&p, 13, 30) {
        let dm = mass_derivatives(&p, q, h);
        // C_ij = Σ_k ½ (∂M_ij/∂q_k + ∂M_ik/∂q_j − ∂M_jk/∂q_i) q̇_k.
        let c = M7::from_fn(|i, j| {
            (0..7)
                .map(|k| 0.5 * (dm[k][(i, j)] + dm[j][(i, k)] - dm[i][(j, k)]) * qd[k])
                .sum()
        });
        let m_dot: M7 = (0..7).map(|k| dm[k] * qd[k]).sum();
        let rnea = p.bias_force(q, qd);
        let scale = rnea.amax().max(1.0);
        assert!((c * qd - rnea).amax() < 1e-6 * scale, "{} vs {rnea}", c * qd);
        let n = m_dot - c * 2.0;
        assert!((n + n.transpose()).amax() < 1e-6 * m_dot.amax().max(1.0));
        // The power identity the energy argument uses, with the RNEA's own C q̇:
        // q̇ᵀ (C q̇) = ½ q̇ᵀ Ṁ q̇.
        let power = qd.dot(&rnea) - 0.5 * qd.dot(&(m_dot * qd));
        assert!(power.abs() < 1e-6 * scale * qd.norm(), "{power}");
    }
}

#[test]
fn inverse_and_forward_dynamics_are_inverse_to_each_other() {
    let p = Panda::vendored();
    let mut rng = Rng(14);
    for _ in 0..50 {
        let (q, qd) = rng.state(&p);
        let qdd = Q7::from_fn(|_, _| rng.uniform(-3.0, 3.0));
        let tau = p.chain.inverse_dynamics(&q, &qd, &qdd);
        // RNEA against CRBA: τ = M q̈ + bias.
        let direct = p.mass_matrix(q) * qdd + p.chain.bias(&q, &qd);
        assert!((tau - direct).amax() < 1e-10 * tau.amax().max(1.0));
        assert!((p.acceleration(q, qd, tau) - qdd).amax() < 1e-9);
    }
}

#[test]
fn bad_urdf_input_is_refused_with_the_name_at_fault() {
    let g = Vec3::new(0.0, 0.0, -9.81);
    let text = fovservo_sim::arm::panda::PANDA_URDF;
    let e = chain_from_urdf::<7>(text, "panda_link0", "panda_link9", g).unwrap_err();
    assert_eq!(e, UrdfError::NoSuchLink("panda_link9".into()));
    let e = chain_from_urdf::<6>(text, "panda_link0", "panda_link8", g).unwrap_err();
    assert!(
        e.to_string().contains("has 7 revolute joints, the model needs 6"),
        "{e}"
    );
    let e = chain_from_urdf::<8>(text, "panda_link0", "panda_leftfinger", g).unwrap_err();
    assert!(
        e.to_string().contains("panda_finger_joint1") && e.to_string().contains("prismatic"),
        "{e}"
    );
    let e = chain_from_urdf::<7>(text, "panda_link8", "panda_link0", g).unwrap_err();
    assert!(matches!(e, UrdfError::NotBelow { .. }), "{e}");
    let bad = text.replacen("<mass value=\"2.7\"/>", "<mass value=\"-2.7\"/>", 1);
    let e = chain_from_urdf::<7>(&bad, "panda_link0", "panda_link8", g).unwrap_err();
    assert!(
        e.to_string().contains("panda_link1") && e.to_string().contains("-2.7"),
        "{e}"
    );
    let e = chain_from_urdf::<7>("<robot", "a", "b", g).unwrap_err();
    assert!(matches!(e, UrdfError::Parse(_)), "{e}");
}

#[test]
fn the_mass_matrix_stays_above_its_proven_floor() {
    let p = Panda::vendored();
    let floor = p.mass_matrix_floor();
    assert!((floor - 0.025).abs() < 1e-12, "{floor}");
    let mut least = f64::INFINITY;
    for (q, _) in states(&p, 0x5EED_F100, 500) {
        least = least.min(p.mass_matrix(q).symmetric_eigenvalues().min());
    }
    println!("λ_min(M) over 500 random states: {least:.4} kg m² (proven floor {floor})");
    assert!(least >= floor, "{least} < {floor}");
}
