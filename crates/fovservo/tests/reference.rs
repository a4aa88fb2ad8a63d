//! Every vector of the independent reference derivation (`data/public.json`,
//! schema in the project's reference notes) through the library.

use fovservo::{
    BoxNf, ChainNf, Fov, Mat2, NavigationFunction, PlanarCamera, Pose2, Pullback, Real, Rig, Vec2, VecN,
};
use serde_json::Value;

/// Relative tolerance asked of every reference quantity (the reference was
/// computed at 60 digits; float64 cancellation near the boundary costs ~1e-12).
const REL_TOL: Real = 1e-9;
/// Absolute floor for quantities that are zero or O(1e-17) (the goal region).
const ABS_TOL: Real = 1e-12;

fn load() -> Value {
    serde_json::from_str(include_str!("data/public.json")).expect("reference JSON parses")
}

fn num(v: &Value) -> Real {
    v.as_f64().expect("number")
}

fn vec2(v: &Value) -> Vec2 {
    Vec2::new(num(&v[0]), num(&v[1]))
}

fn mat2(v: &Value) -> Mat2 {
    Mat2::new(num(&v[0][0]), num(&v[0][1]), num(&v[1][0]), num(&v[1][1]))
}

struct Checker {
    failures: Vec<String>,
    compared: usize,
}

impl Checker {
    fn scalar(&mut self, id: &str, what: &str, got: Real, want: Real) {
        self.compared += 1;
        let ok = (got - want).abs() <= REL_TOL * want.abs() + ABS_TOL;
        if !ok {
            self.failures
                .push(format!("{id} {what}: got {got:e}, want {want:e}"));
        }
    }
    fn slice(&mut self, id: &str, what: &str, got: &[Real], want: &Value) {
        let want = want.as_array().expect("array");
        assert_eq!(got.len(), want.len(), "{id} {what} length");
        for (i, (g, w)) in got.iter().zip(want).enumerate() {
            self.scalar(id, &format!("{what}[{i}]"), *g, num(w));
        }
    }
    fn v2(&mut self, id: &str, what: &str, got: Vec2, want: &Value) {
        self.slice(id, what, got.as_slice(), want);
    }
    fn m2(&mut self, id: &str, what: &str, got: Mat2, want: &Value) {
        let w = mat2(want);
        for r in 0..2 {
            for c in 0..2 {
                self.scalar(id, &format!("{what}[{r}][{c}]"), got[(r, c)], w[(r, c)]);
            }
        }
    }
}

enum Nf {
    Chain(ChainNf<2>),
    Box(BoxNf),
}

fn rig_and_nf(case: &str, p: &Value) -> (Rig, Nf) {
    let goal = vec2(&p["goal_y"]);
    match case {
        "case1" => {
            let fov = Fov::new(num(&p["ymin"]), num(&p["ymax"])).unwrap();
            let rig = Rig::parallel(num(&p["delta"]), fov).unwrap();
            let nf = ChainNf::new(
                fov.min(),
                fov.max(),
                &[0.0, num(&p["rho"]), 0.0],
                num(&p["k"]),
                goal,
            )
            .unwrap();
            (rig, Nf::Chain(nf))
        }
        "case2" => {
            let fov = Fov::new(num(&p["ymin"]), num(&p["ymax"])).unwrap();
            let rig = Rig::orthogonal(num(&p["delta"]), fov).unwrap();
            let nf = BoxNf::new([fov.min(); 2], [fov.max(); 2], mat2(&p["K"]), goal).unwrap();
            (rig, Nf::Box(nf))
        }
        "general" => {
            let cams: Vec<PlanarCamera> = (0..2)
                .map(|i| {
                    let c = &p["cameras"][i];
                    PlanarCamera::new(
                        Pose2::new(num(&c["theta"]), num(&c["tx"]), num(&c["ty"])),
                        Fov::new(num(&p["ymin"][i]), num(&p["ymax"][i])).unwrap(),
                    )
                })
                .collect();
            let rig = Rig::general(cams[0], cams[1]).unwrap();
            let nf = BoxNf::new(
                [num(&p["ymin"][0]), num(&p["ymin"][1])],
                [num(&p["ymax"][0]), num(&p["ymax"][1])],
                mat2(&p["K"]),
                goal,
            )
            .unwrap();
            (rig, Nf::Box(nf))
        }
        other => panic!("unknown case {other}"),
    }
}

fn check_rig_vector<F: NavigationFunction<2>>(
    ck: &mut Checker,
    id: &str,
    rig: Rig,
    nf: F,
    x: Vec2,
    o: &Value,
) {
    let phi = Pullback::new(rig, nf).unwrap();
    let y = rig.image(x).unwrap();
    ck.v2(id, "y", y, &o["y"]);
    ck.m2(id, "Dc", rig.jacobian(x).unwrap(), &o["Dc"]);
    ck.scalar(id, "det_Dc", rig.det_jacobian(x).unwrap(), num(&o["det_Dc"]));
    ck.v2(
        id,
        "cinv_y",
        rig.triangulate(vec2(&o["y"])).unwrap(),
        &o["cinv_y"],
    );
    ck.v2(id, "depths", rig.depths(x), &o["depths"]);
    let at = phi.evaluate(x).unwrap();
    ck.scalar(id, "phitilde", at.phi, num(&o["phitilde"]));
    ck.v2(id, "grad_y_phitilde", at.grad_image, &o["grad_y_phitilde"]);
    ck.v2(id, "grad_x_phi", at.grad_task, &o["grad_x_phi"]);
    ck.scalar(
        id,
        "boundary_distance",
        phi.image_nf().boundary_distance(&y),
        num(&o["boundary_distance"]),
    );
    ck.v2(id, "goal_x", phi.goal_point(), &o["goal_x"]);
    let y_goal = phi.image_nf().goal();
    ck.m2(
        id,
        "hess_y_phitilde_goal",
        phi.image_nf().hessian(&y_goal).unwrap(),
        &o["hess_y_phitilde_goal"],
    );
    ck.m2(
        id,
        "hess_x_phi_goal",
        phi.hessian(phi.goal_point()).unwrap(),
        &o["hess_x_phi_goal"],
    );
}

#[test]
fn every_public_vector_matches() {
    let data = load();
    let mut ck = Checker {
        failures: Vec::new(),
        compared: 0,
    };
    let vectors = data["vectors"].as_array().unwrap();
    for v in vectors {
        let id = v["id"].as_str().unwrap();
        let case = v["case"].as_str().unwrap();
        let p = &v["inputs"]["params"];
        let o = &v["outputs"];
        if case == "chain" {
            check_chain(&mut ck, id, p, &v["inputs"]["y"], o);
            continue;
        }
        let x = vec2(&v["inputs"]["x"]);
        match rig_and_nf(case, p) {
            (rig, Nf::Chain(nf)) => {
                let y = rig.image(x).unwrap();
                let slacks: Vec<Real> = (0..3).map(|i| nf.slack(&y, i)).collect();
                ck.slice(id, "slacks", &slacks, &o["slacks"]);
                check_rig_vector(&mut ck, id, rig, nf, x, o);
            }
            (rig, Nf::Box(nf)) => {
                let y = rig.image(x).unwrap();
                ck.slice(id, "slacks", &nf.slacks(&y), &o["slacks"]);
                ck.v2(id, "s", nf.rescale(&y), &o["s"]);
                ck.v2(
                    id,
                    "grad_s_phitilde",
                    nf.value_and_gradient_rescaled(&y).unwrap().1,
                    &o["grad_s_phitilde"],
                );
                ck.v2(id, "goal_s", nf.goal_rescaled(), &o["goal_s"]);
                ck.m2(
                    id,
                    "hess_s_phitilde_goal",
                    nf.hessian_rescaled(&nf.goal()).unwrap(),
                    &o["hess_s_phitilde_goal"],
                );
                check_rig_vector(&mut ck, id, rig, nf, x, o);
            }
        }
    }
    assert_eq!(vectors.len(), 92);
    eprintln!("{} reference comparisons", ck.compared);
    assert!(ck.compared > 2000, "only {} comparisons", ck.compared);
    assert!(
        ck.failures.is_empty(),
        "{} of {} comparisons failed:\n{}",
        ck.failures.len(),
        ck.compared,
        ck.failures.join("\n")
    );
}

fn check_chain(ck: &mut Checker, id: &str, p: &Value, y: &Value, o: &Value) {
    let n = p["n"].as_u64().unwrap() as usize;
    let rho: Vec<Real> = p["rho"].as_array().unwrap().iter().map(num).collect();
    let ys: Vec<Real> = y.as_array().unwrap().iter().map(num).collect();
    let goal: Vec<Real> = p["goal_y"].as_array().unwrap().iter().map(num).collect();
    match n {
        1 => chain_n::<1>(ck, id, p, &rho, &ys, &goal, o),
        2 => chain_n::<2>(ck, id, p, &rho, &ys, &goal, o),
        3 => chain_n::<3>(ck, id, p, &rho, &ys, &goal, o),
        _ => panic!("chain n = {n} not in the reference"),
    }
}

fn chain_n<const N: usize>(
    ck: &mut Checker,
    id: &str,
    p: &Value,
    rho: &[Real],
    y: &[Real],
    goal: &[Real],
    o: &Value,
) {
    let nf = ChainNf::<N>::new(
        num(&p["ymin"]),
        num(&p["ymax"]),
        rho,
        num(&p["k"]),
        VecN::<N>::from_column_slice(goal),
    )
    .unwrap();
    let y = VecN::<N>::from_column_slice(y);
    let (v, g) = nf.value_and_gradient(&y).unwrap();
    ck.scalar(id, "phitilde", v, num(&o["phitilde"]));
    ck.slice(id, "grad_y_phitilde", g.as_slice(), &o["grad_y_phitilde"]);
    let slacks: Vec<Real> = (0..=N).map(|i| nf.slack(&y, i)).collect();
    ck.slice(id, "slacks", &slacks, &o["slacks"]);
    ck.scalar(
        id,
        "boundary_distance",
        nf.boundary_distance(&y),
        num(&o["boundary_distance"]),
    );
    let h = nf.hessian(&nf.goal()).unwrap();
    let want = &o["hess_y_phitilde_goal"];
    for r in 0..N {
        for c in 0..N {
            ck.scalar(id, &format!("hess[{r}][{c}]"), h[(r, c)], num(&want[r][c]));
        }
    }
}

#[test]
fn general_rigs_satisfy_conjecture_hypotheses_with_reference_corners() {
    let data = load();
    for set in data["param_sets"].as_array().unwrap() {
        if set["case"] != "general" {
            continue;
        }
        let (rig, _) = rig_and_nf("general", &set["params"]);
        let v = rig.visible_set();
        assert!(v.hypothesis().all(), "{:?}", v.hypothesis());
        let quad = v.quadrilateral().unwrap();
        let checks = &set["rig_checks"];
        for (i, corner) in quad.iter().enumerate() {
            let want = vec2(&checks["corners_x"][i]);
            assert!((corner - want).norm() < 1e-9, "corner {i}: {corner} vs {want}");
        }
        assert!((v.area() - num(&checks["quad_area"])).abs() < 1e-9);
        let ys = rig.singular_image().unwrap();
        assert!((ys - vec2(&checks["y_singular"])).norm() < 1e-9, "{ys}");
        for (i, p) in v.pinholes().iter().enumerate() {
            assert!((p - vec2(&checks["pinholes"][i])).norm() < 1e-9);
        }
    }
}
