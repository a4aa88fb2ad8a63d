"""The core's rigs, NFs, pullback and laws as classes: the public reference
vectors, finite differences, equality with `Scenario.eval` and the servo,
the core's errors, and a Python loop of the classes against the simulator."""

import pydoc

import numpy as np
import pytest

import fovservo
from conftest import reference

REL_TOL = 1e-9
ABS_TOL = 1e-12
DATA = reference()


def close(got, want, what, rel=REL_TOL, abs_=ABS_TOL):
    got = np.asarray(got, dtype=float)
    want = np.asarray(want, dtype=float)
    assert got.shape == want.shape, what
    bad = np.abs(got - want) > rel * np.abs(want) + abs_
    assert not bad.any(), f"{what}: got {got}, want {want}"


def classes_of(case, p):
    """The rig (None for a bare chain) and the NF of a reference parameter set."""
    if case == "case1":
        rig = fovservo.Rig.parallel(p["delta"], (p["ymin"], p["ymax"]))
        return rig, fovservo.ChainNf(p["ymin"], p["ymax"], [0.0, p["rho"], 0.0], p["k"], p["goal_y"])
    if case == "case2":
        rig = fovservo.Rig.orthogonal(p["delta"], (p["ymin"], p["ymax"]))
        return rig, fovservo.BoxNf([p["ymin"]] * 2, [p["ymax"]] * 2, p["goal_y"], gain=p["K"])
    if case == "general":
        c = p["cameras"]
        rig = fovservo.Rig.general((c[0]["theta"], c[0]["tx"], c[0]["ty"]), (p["ymin"][0], p["ymax"][0]),
                                   (c[1]["theta"], c[1]["tx"], c[1]["ty"]), (p["ymin"][1], p["ymax"][1]))
        return rig, fovservo.BoxNf(p["ymin"], p["ymax"], p["goal_y"], gain=p["K"])
    assert case == "chain"
    return None, fovservo.ChainNf(p["ymin"], p["ymax"], p["rho"], p["k"], p["goal_y"])


@pytest.mark.parametrize("pset", DATA["param_sets"], ids=lambda s: s["id"])
def test_reference_vectors_through_the_classes(pset):
    rig, nf = classes_of(pset["case"], pset["params"])
    vectors = [v for v in DATA["vectors"] if v["param_set"] == pset["id"]]
    assert vectors
    phi = None if rig is None else fovservo.Pullback(rig, nf)
    for v in vectors:
        out, tag = v["outputs"], v["id"]
        if rig is None:
            y = v["inputs"]["y"]
        else:
            x = v["inputs"]["x"]
            y = rig.image(x)
            close(y, out["y"], f"{tag} y")
            close(rig.jacobian(x), out["Dc"], f"{tag} Dc")
            close(rig.det_jacobian(x), out["det_Dc"], f"{tag} det Dc")
            close(rig.triangulate(out["y"]), out["cinv_y"], f"{tag} c⁻¹")
            close(rig.depths(x), out["depths"], f"{tag} depths")
            assert rig.visible(x) and rig.visibility(x) is None
            close(phi.gradient(x), out["grad_x_phi"], f"{tag} ∇φ")
            close(phi.value(x), out["phitilde"], f"{tag} φ")
        close(nf.value(y), out["phitilde"], f"{tag} φ̃")
        close(nf.gradient(y), out["grad_y_phitilde"], f"{tag} ∇φ̃")
        close(nf.boundary_distance(y), out["boundary_distance"], f"{tag} distance")
    goal = pset["params"]["goal_y"]
    close(nf.hessian(goal), pset["goal"]["hess_y_phitilde_goal"], f"{pset['id']} ∇²φ̃(y*)")
    assert nf.value(goal) == 0.0
    if phi is not None:
        close(phi.goal_point, pset["goal"]["goal_x"], f"{pset['id']} x*")
        close(phi.hessian(pset["goal"]["goal_x"]), pset["goal"]["hess_x_phi_goal"], f"{pset['id']} ∇²φ(x*)")


def scenario_toml(case, p):
    from test_eval import scenario_toml as toml
    return toml(case, p)


@pytest.mark.parametrize("pset", DATA["param_sets"], ids=lambda s: s["id"])
def test_classes_equal_scenario_eval(pset):
    """The classes and `Scenario.eval` (the CLI's path) agree to 1e-12."""
    case, p = pset["case"], pset["params"]
    sc = fovservo.Scenario.from_toml(scenario_toml(case, p))
    rig, nf = classes_of(case, p)
    for v in [v for v in DATA["vectors"] if v["param_set"] == pset["id"]]:
        if rig is None:
            y = v["inputs"]["y"]
            want = sc.eval(y=y, hessian=True)
        else:
            x = v["inputs"]["x"]
            want = sc.eval(x=x, hessian=True)
            phi = fovservo.Pullback(rig, nf)
            at = phi.evaluate(x)
            y = at["y"]
            close(at["dc"], want["dc"], "dc", 1e-12, 1e-15)
            close(at["grad_task"], want["grad_phi_task"], "∇φ", 1e-12, 1e-15)
            close(phi.hessian(x), want["hess_phi_task"], "∇²φ", 1e-12, 1e-15)
        close(nf.value(y), want["phi"], "φ̃", 1e-12, 1e-15)
        close(nf.gradient(y), want["grad_phi_image"], "∇φ̃", 1e-12, 1e-15)
        close(nf.hessian(y), want["hess_phi_image"], "∇²φ̃", 1e-12, 1e-15)
        close(nf.boundary_distance(y), want["boundary_distance"], "distance", 1e-12, 1e-15)


STEREO_TOML = """
[rig]
kind = "stereo"
baseline = 0.2
intrinsics = { focal = 500.0, width = 640.0, height = 480.0 }
[nav]
kind = "prism"
form = "FORM"
k = K
collar = 0.05
[goal]
image = [-0.1, 0.1, 0.05]
"""


@pytest.mark.parametrize("form,k", [("paper", 6.0), ("affine", 2.5)])
def test_stereo_classes_equal_scenario_eval(form, k):
    sc = fovservo.Scenario.from_toml(STEREO_TOML.replace("FORM", form).replace("K", str(k)))
    rig = fovservo.StereoRig(0.2, (-0.64, 0.64), (-0.48, 0.48))
    nf = fovservo.PrismNf((-0.64, 0.64), (-0.48, 0.48), 0.05, k, [-0.1, 0.1, 0.05], form=form)
    assert nf.form == form and nf.k == k and nf.dim == 3
    phi = fovservo.Pullback(rig, nf)
    for x in [[0.0, 0.0, 1.0], [0.05, -0.02, 1.5], [-0.3, 0.2, 2.5], [0.1, 0.1, 0.6]]:
        want = sc.eval(x=x, hessian=True)
        at = phi.evaluate(x)
        close(at["y"], want["y"], "y", 1e-12, 1e-15)
        close(at["dc"], want["dc"], "dc", 1e-12, 1e-15)
        close(rig.det_jacobian(x), want["det_dc"], "det", 1e-12, 1e-15)
        close(rig.triangulate(at["y"]), x, "c⁻¹", 1e-12, 1e-15)
        close(at["phi"], want["phi"], "φ", 1e-12, 1e-15)
        close(at["grad_image"], want["grad_phi_image"], "∇φ̃", 1e-12, 1e-15)
        close(at["grad_task"], want["grad_phi_task"], "∇φ", 1e-12, 1e-15)
        close(nf.hessian(at["y"]), want["hess_phi_image"], "∇²φ̃", 1e-12, 1e-15)
        close(phi.hessian(x), want["hess_phi_task"], "∇²φ", 1e-12, 1e-15)
        assert rig.visible(x) == want["visible"]
    assert rig.visibility([0.0, 0.0, -1.0]) is not None and not rig.visible([0.0, 0.0, -1.0])


def fd_check(f, grad, x, h=1e-6, tol=1e-6):
    """Central differences of f against grad at x."""
    x = np.asarray(x, dtype=float)
    g = np.asarray(grad(x))
    fd = np.zeros_like(np.atleast_2d(g) if g.ndim == 2 else g)
    for j in range(len(x)):
        e = np.zeros_like(x)
        e[j] = h
        col = (np.asarray(f(x + e)) - np.asarray(f(x - e))) / (2 * h)
        if g.ndim == 2:
            fd[:, j] = col
        else:
            fd[j] = col
    scale = 1.0 + np.abs(g).max()
    assert np.abs(fd - g).max() < tol * scale, (g, fd)


NFS = [
    ("chain paper", lambda: fovservo.ChainNf(-0.5, 0.5, [0.0, 0.1, 0.0], 4.0, [-0.1, 0.15]), [[0.1, 0.35], [-0.3, 0.0]]),
    ("chain affine", lambda: fovservo.ChainNf(-0.5, 0.5, [0.0, 0.1, 0.0], 1.5, [-0.1, 0.15], form="affine"),
     [[0.1, 0.35], [-0.3, 0.0]]),
    ("chain 3-D", lambda: fovservo.ChainNf(-1.0, 1.0, [0.05, 0.1, 0.1, 0.05], 5.0, [-0.5, 0.0, 0.4]),
     [[-0.6, -0.2, 0.5]]),
    ("box paper", lambda: fovservo.BoxNf([-0.5, -0.5], [0.5, 0.5], [0.1, -0.2], gain=[[2.0, 0.5], [0.5, 1.0]]),
     [[0.3, 0.2], [-0.4, -0.1]]),
    ("box affine", lambda: fovservo.BoxNf([-0.5, -0.5], [0.5, 0.5], [0.1, -0.2], form="affine", k=2.0),
     [[0.3, 0.2], [-0.4, -0.1]]),
    ("prism paper", lambda: fovservo.PrismNf((-0.64, 0.64), (-0.48, 0.48), 0.05, 6.0, [-0.1, 0.1, 0.05]),
     [[-0.3, 0.2, 0.1], [0.1, 0.3, -0.3]]),
    ("prism affine", lambda: fovservo.PrismNf((-0.64, 0.64), (-0.48, 0.48), 0.05, 2.5, [-0.1, 0.1, 0.05],
                                              form="affine"), [[-0.3, 0.2, 0.1], [0.1, 0.3, -0.3]]),
    ("interval", lambda: fovservo.IntervalNf(0.1), [[0.3], [-0.5]]),
]


@pytest.mark.parametrize("name,make,points", NFS, ids=[n[0] for n in NFS])
def test_nf_derivatives_by_finite_differences(name, make, points):
    nf = make()
    assert isinstance(nf, fovservo.NavigationFunction)
    for y in points:
        assert nf.contains(y) and 0.0 < nf.value(y) < 1.0
        v, g = nf.value_and_gradient(y)
        assert v == nf.value(y)
        np.testing.assert_array_equal(g, nf.gradient(y))
        fd_check(nf.value, nf.gradient, y)
        fd_check(nf.gradient, nf.hessian, y)
        h = nf.hessian(y)
        np.testing.assert_array_equal(h, h.T)
    np.testing.assert_array_equal(nf.gradient(nf.goal), np.zeros(nf.dim))


@pytest.mark.parametrize("rig,nf,points", [
    (lambda: fovservo.Rig.parallel(1.0, (-0.5, 0.5)),
     lambda: fovservo.ChainNf(-0.5, 0.5, [0.0, 0.1, 0.0], 1.5, [-0.1, 0.15], form="affine"), [[0.3, 3.0]]),
    (lambda: fovservo.Rig.orthogonal(1.0, (-0.5, 0.5)),
     lambda: fovservo.BoxNf([-0.5, -0.5], [0.5, 0.5], [0.1, -0.2]), [[0.2, 0.7]]),
    (lambda: fovservo.StereoRig(0.2, (-0.64, 0.64), (-0.48, 0.48)),
     lambda: fovservo.PrismNf((-0.64, 0.64), (-0.48, 0.48), 0.05, 2.5, [-0.1, 0.1, 0.05], form="affine"),
     [[0.1, -0.1, 1.5]]),
], ids=["case1", "case2", "stereo"])
def test_pullback_and_rig_derivatives_by_finite_differences(rig, nf, points):
    rig, nf = rig(), nf()
    phi = fovservo.Pullback(rig, nf)
    for x in points:
        fd_check(phi.value, phi.gradient, x)
        fd_check(phi.gradient, phi.hessian, x, tol=1e-5)
        fd_check(rig.image, rig.jacobian, x)
        hs = rig.image_hessians(x)
        for i in range(len(x)):
            fd_check(lambda z: rig.image(z)[i], lambda z: rig.jacobian(z)[i], x)
            fd_check(lambda z: rig.jacobian(z)[i], lambda z: rig.image_hessians(z)[i], x)
            np.testing.assert_array_equal(hs[i], hs[i].T)
        y, dc = rig.image_and_jacobian(x)
        np.testing.assert_array_equal(y, rig.image(x))
        np.testing.assert_array_equal(dc, rig.jacobian(x))
    close(rig.triangulate(nf.goal), phi.goal_point, "x*", 1e-14, 1e-15)


def test_core_errors_are_value_errors_with_the_core_message():
    with pytest.raises(ValueError) as e:
        fovservo.ChainNf(-0.5, 0.5, [0.0, 0.1, 0.0], 3.5, [-0.1, 0.15])
    assert str(e.value) == "k = 3.5 is too small: Prop. 2.1 needs k > (2n + 3)/2 = 3.5"
    with pytest.raises(ValueError, match="affine") as e:
        fovservo.ChainNf(-0.5, 0.5, [0.0, 0.1, 0.0], 1.0, [-0.1, 0.15], form="affine")
    with pytest.raises(ValueError, match="goal"):
        fovservo.ChainNf(-0.5, 0.5, [0.0, 0.1, 0.0], 4.0, [0.2, 0.15])
    with pytest.raises(ValueError, match="collar"):
        fovservo.ChainNf(-0.5, 0.5, [0.0, -0.1, 0.0], 4.0, [-0.1, 0.15])
    with pytest.raises(ValueError, match="form"):
        fovservo.ChainNf(-0.5, 0.5, [0.0, 0.1, 0.0], 4.0, [-0.1, 0.15], form="squared")
    with pytest.raises(ValueError, match="1 to 6"):
        fovservo.ChainNf(-0.5, 0.5, [0.0] * 8, 40.0, [0.0] * 7)
    with pytest.raises(ValueError, match="no exponent"):
        fovservo.BoxNf([-0.5, -0.5], [0.5, 0.5], [0.1, -0.2], k=2.0)
    with pytest.raises(ValueError, match="affine"):
        fovservo.BoxNf([-0.5, -0.5], [0.5, 0.5], [0.1, -0.2], form="affine", k=1.0)
    with pytest.raises(ValueError, match="positive definite"):
        fovservo.BoxNf([-0.5, -0.5], [0.5, 0.5], [0.1, -0.2], gain=[[1.0, 0.0], [0.0, -1.0]])
    with pytest.raises(ValueError, match="5"):
        fovservo.PrismNf((-0.64, 0.64), (-0.48, 0.48), 0.05, 4.0, [-0.1, 0.1, 0.05])
    with pytest.raises(ValueError, match="collar"):
        fovservo.PrismNf((-0.64, 0.64), (-0.48, 0.48), -0.05, 6.0, [-0.1, 0.1, 0.05])
    with pytest.raises(ValueError, match="baseline"):
        fovservo.Rig.parallel(-1.0, (-0.5, 0.5))
    with pytest.raises(ValueError, match="fov"):
        fovservo.Rig.parallel(1.0, (0.5, -0.5))
    with pytest.raises(ValueError, match="must have 2 numbers"):
        fovservo.Rig.parallel(1.0, (-0.5, 0.5)).image([1.0, 2.0, 3.0])
    rig = fovservo.Rig.parallel(1.0, (-0.5, 0.5))
    with pytest.raises(ValueError, match="behind"):
        rig.image([0.0, -3.0])
    assert "behind" in rig.visibility([0.0, -3.0])
    assert rig.visibility([5.0, 1.0]) is not None and not rig.visible([5.0, 1.0])
    nf = fovservo.ChainNf(-0.5, 0.5, [0.0, 0.1, 0.0], 4.0, [-0.1, 0.15])
    with pytest.raises(ValueError, match="violates") as outside:
        nf.value([0.2, 0.1])
    assert "y2 − y1" in str(outside.value)  # the collar, in words
    rig_point = [0.0, 20.0]  # a disparity of δ/x2 = 0.05 < the collar 0.1
    with pytest.raises(ValueError, match="violates"):
        fovservo.Pullback(rig, nf).value(rig_point)
    with pytest.raises(ValueError) as checked:
        nf.check([0.2, 0.1])
    assert str(checked.value) == str(outside.value)
    assert not nf.contains([0.2, 0.1]) and nf.boundary_distance([0.2, 0.1]) < 0
    with pytest.raises(ValueError, match="BoxNf"):
        fovservo.Pullback(rig, fovservo.PrismNf((-0.64, 0.64), (-0.48, 0.48), 0.05, 6.0, [-0.1, 0.1, 0.05]))
    with pytest.raises(ValueError, match="PrismNf"):
        fovservo.Pullback(fovservo.StereoRig(0.2, (-0.64, 0.64), (-0.48, 0.48)), nf)
    with pytest.raises(ValueError, match="gain"):
        fovservo.FirstOrder(gain=-1.0)
    with pytest.raises(ValueError, match="metric"):
        fovservo.FirstOrder(metric="euclid")
    with pytest.raises(ValueError, match="damping"):
        fovservo.SecondOrder(1.0, [[1.0, 0.0], [0.0, -1.0]])
    with pytest.raises(ValueError, match="jacobian"):
        fovservo.Classical.for_point(rig, [-0.1, 0.15], jacobian="inverse")
    with pytest.raises(ValueError, match="rate"):
        fovservo.CbfVelocity(fovservo.Classical.for_point(rig, [-0.1, 0.15]), 0.0)
    with pytest.raises(ValueError, match="λΔ"):
        fovservo.Mpc.velocity([-0.1, 0.15], rate=40.0)
    stereo = fovservo.Pullback(fovservo.StereoRig(0.2, (-0.64, 0.64), (-0.48, 0.48)),
                               fovservo.PrismNf((-0.64, 0.64), (-0.48, 0.48), 0.05, 6.0, [-0.1, 0.1, 0.05]))
    with pytest.raises(ValueError, match="2-D"):
        fovservo.FirstOrder(metric=[[1.0, 0.0], [0.0, 1.0]]).command(stereo, [0.0, 0.0, 1.0])


def test_help_reads_well():
    text = pydoc.render_doc(fovservo.ChainNf, renderer=pydoc.plaintext)
    assert "Prop. 2.1" in text and "k ≥ (n + 1)/2" in text
    assert "value_and_gradient" in text and "NavigationFunction" in text  # inherited, with the base named
    for cls, cite in [(fovservo.Rig, "eq. 2.6"), (fovservo.Pullback, "2.14"), (fovservo.FirstOrder, "§4"),
                      (fovservo.SecondOrder, "footnote 1"), (fovservo.Classical, "eq. 1.1"),
                      (fovservo.BoxNf, "eq. 2.21"), (fovservo.PrismNf, "k ≥ 2.5"), (fovservo.CbfVelocity, "Ames"),
                      (fovservo.Mpc, "clarabel"), (fovservo.StereoRig, "δ/Z⁴")]:
        assert cite in pydoc.render_doc(cls, renderer=pydoc.plaintext), cls


def test_first_order_equals_the_simulators_servo():
    """case1-kinematic: affine chain, k = 1.5, image metric, barrier."""
    sc = fovservo.Scenario.preset("case1-kinematic").with_set({"controller.rate_floor": False, "controller.shaping": 0.0})
    servo = fovservo.Servo.from_scenario(sc)
    rig = fovservo.Rig.parallel(1.0, (-0.5, 0.5))
    goal = rig.image([0.1, 4.0])
    phi = fovservo.Pullback(rig, fovservo.ChainNf(-0.5, 0.5, [0.0, 0.1, 0.0], 1.5, goal, form="affine"))
    np.testing.assert_allclose(phi.goal_image, servo.goal_image, rtol=0, atol=1e-15)
    law = fovservo.FirstOrder(gain=1.0, metric="image", barrier=True)
    assert law.dim is None and law.barrier and law.metric == "image"
    for x in [[0.9, 3.0], [-1.2, 4.5], [0.3, 1.8], [0.05, 4.2]]:
        u = law.command(phi, x)
        y = sc.eval(x=x)["y"]
        close(u, servo.command_at_image(y), f"u at {x}", 1e-12, 1e-15)
        close(law.command_from(phi.evaluate(x)), u, "command_from", 1e-15, 0.0)
    # M = I: u = −g ∇φ, exactly.
    ident = fovservo.FirstOrder(gain=2.0, metric="identity")
    np.testing.assert_array_equal(ident.command(phi, [0.3, 1.8]), -2.0 * phi.gradient([0.3, 1.8]))


def test_second_order_equals_the_simulators_servo():
    sc = fovservo.Scenario.preset("case1-paper").with_set({"controller.damping": 15.0})
    servo = fovservo.Servo.from_scenario(sc)
    rig = fovservo.Rig.parallel(1.0, (-0.5, 0.5))
    phi = fovservo.Pullback(rig, fovservo.ChainNf(-0.5, 0.5, [0.0, 0.1, 0.0], 4.0, rig.image([0.1, 4.0])))
    law = fovservo.SecondOrder(alpha=100.0, damping=15.0)
    for x, v in [([0.9, 3.0], [0.0, 0.0]), ([0.3, 1.8], [0.2, -0.1])]:
        tau = law.torque(phi, x, v)
        close(tau, servo.command_at_image(sc.eval(x=x)["y"], q=x, q_dot=v), f"τ at {x}", 1e-12, 1e-15)
        close(law.torque_from(phi.gradient(x), v, [0.0, 0.0]), tau, "torque_from", 1e-15, 1e-15)
        cert = law.certificate(phi, x, v)
        assert cert["holds"] and cert["level"] == 100.0
        close(cert["energy"], 100.0 * phi.value(x) + 0.5 * np.dot(v, v), "E", 1e-15, 0.0)
        vmax = law.max_safe_speed(phi, x, [1.0, 0.0])
        assert law.certificate(phi, x, [0.99 * vmax, 0.0])["holds"]
        assert not law.certificate(phi, x, [1.01 * vmax, 0.0])["holds"]
    assert law.certifying_alpha(1.0, 1.0) is None and law.certifying_alpha(0.5, 1.0) == 100.0


def test_shaped_second_order_equals_the_simulators_servo():
    """The shaping and the shaped damping, as the class builds them and as a
    scenario does: the same torque; the damping's factor √(1 + c√φ)."""
    sc = fovservo.Scenario.preset("case1-paper").with_set(
        {"controller.damping": 15.0, "controller.shaping": 8.0, "controller.shaped_damping": True}
    )
    servo = fovservo.Servo.from_scenario(sc)
    rig = fovservo.Rig.parallel(1.0, (-0.5, 0.5))
    phi = fovservo.Pullback(rig, fovservo.ChainNf(-0.5, 0.5, [0.0, 0.1, 0.0], 4.0, rig.image([0.1, 4.0])))
    law = fovservo.SecondOrder(alpha=100.0, damping=15.0, shaping=8.0, shaped_damping=True)
    plain = fovservo.SecondOrder(alpha=100.0, damping=15.0, shaping=8.0)
    assert law.shaping == 8.0 and law.shaped_damping and not plain.shaped_damping
    assert "shaped_damping=True" in repr(law)
    for x, v in [([0.9, 3.0], [0.0, 0.0]), ([0.3, 1.8], [0.2, -0.1])]:
        tau = law.torque(phi, x, v)
        close(tau, servo.command_at_image(sc.eval(x=x)["y"], q=x, q_dot=v), f"τ at {x}", 1e-12, 1e-15)
        p = phi.value(x)
        d = np.sqrt(1.0 + 8.0 * np.sqrt(p))
        close(law.damping_scale(p), d, "factor", 1e-15, 0.0)
        assert plain.damping_scale(p) == 1.0
        # Only the damping term differs: −(d − 1) B v.
        close(tau - plain.torque(phi, x, v), -(d - 1.0) * 15.0 * np.asarray(v), "B(φ) − B", 1e-12, 1e-14)
    with pytest.raises(ValueError, match="shaped_damping=True needs shaping > 0"):
        fovservo.SecondOrder(alpha=100.0, damping=15.0, shaped_damping=True)
    with pytest.raises(ValueError, match="shaping"):
        fovservo.SecondOrder(alpha=100.0, damping=15.0, shaping=-1.0)


def test_laws_in_a_servo_built_from_the_classes():
    """Each law class, given to `Servo(...)`, gives what the class gives at
    the same exact image (the servo triangulates, then calls the core law)."""
    rig = fovservo.Rig.parallel(0.3, (-0.64, 0.64))
    nf = fovservo.ChainNf(-0.64, 0.64, [0.0, 0.05, 0.0], 16.0, [-0.2, 0.1])
    phi = fovservo.Pullback(rig, nf)
    nominal = fovservo.Classical.for_point(rig, nf.goal, gain=1.0, speed_limit=2.0)
    laws = {
        "nf-first-order": (fovservo.FirstOrder(), lambda l, x: l.command(phi, x)),
        "classical-velocity": (nominal, lambda l, x: l.velocity(*rig.image_and_jacobian(x))),
        "cbf-qp": (fovservo.CbfVelocity(nominal, 1.0), lambda l, x: l.velocity_at(phi, x)["command"]),
        "mpc": (fovservo.Mpc.velocity(nf.goal, rate=1.0), lambda l, x: l.plan(phi, x)["command"]),
    }
    for name, (law, call) in laws.items():
        servo = fovservo.Servo(phi, law, (500.0, 320.0, 640.0))
        assert servo.law == name and servo.dim == 2 and servo.order == 1
        for x in [[0.6, 1.5], [-1.0, 2.0], [0.45, 3.0]]:
            y = rig.image(x)
            tol = 1e-6 if name == "mpc" else 1e-12
            close(call(law, x), servo.command_at_image(y), f"{name} at {x}", tol, 1e-14)
            px = 320.0 + 500.0 * y
            out = servo.command(px, 0.0, 0.0)
            assert out["dropped"] is None
            close(out["command"], servo.command_at_image(y), f"{name} frame", 1e-9, 1e-12)
            servo.reset()
    # The CBF filter keeps ḣ ≥ −γ h on every facet, and reports the nominal command.
    cbf = fovservo.CbfVelocity(nominal, 1.0)
    x = [-0.55, 1.2]
    y, dc = rig.image_and_jacobian(x)
    out = cbf.velocity(y, dc, nf)
    np.testing.assert_array_equal(out["nominal"], nominal.velocity(y, dc))
    for w, c in nf.facets():
        assert w @ (dc @ out["command"]) >= -1.0 * (w @ y + c) - 1e-12
    # Second order on a point mass: the PD-CBF and the NF law.
    so = fovservo.SecondOrder(alpha=10.0, damping=[[4.0, 0.0], [0.0, 4.0]])
    cf = fovservo.CbfForce(nominal, 4.0, rate=3.0)
    for law, call in [(so, lambda x, v: so.torque(phi, x, v, mass=2.0)),
                      (cf, lambda x, v: cf.torque(phi, x, v, mass=2.0)["command"])]:
        servo = fovservo.Servo(phi, law, (500.0, 320.0, 640.0), mass=2.0)
        assert servo.order == 2
        for x, v in [([0.6, 1.5], [0.1, 0.0]), ([0.0, 2.5], [-0.1, 0.2])]:
            close(call(x, v), servo.command_at_image(rig.image(x), q=x, q_dot=v), f"{servo.law} at {x}",
                  1e-12, 1e-14)


def test_stereo_laws_and_mpc_plan():
    rig = fovservo.StereoRig(0.2, (-0.64, 0.64), (-0.48, 0.48))
    nf = fovservo.PrismNf((-0.64, 0.64), (-0.48, 0.48), 0.05, 2.5, [-0.1, 0.1, 0.05], form="affine")
    phi = fovservo.Pullback(rig, nf)
    x = [0.3, -0.2, 2.0]
    law = fovservo.FirstOrder(speed_limit=0.5, barrier=True)
    servo = fovservo.Servo(phi, law, (500.0, 640.0, 480.0))
    close(law.command(phi, x), servo.command_at_image(rig.image(x)), "stereo u", 1e-12, 1e-15)
    nominal = fovservo.Classical.for_point(rig, nf.goal)
    assert nominal.dim == 3 and nominal.jacobian == "current"
    y, dc = rig.image_and_jacobian(x)
    close(dc @ nominal.velocity(y, dc), -(y - nf.goal), "straight image path", 1e-12, 1e-14)
    mpc = fovservo.Mpc.velocity(nf.goal, rate=1.0, horizon=8)
    plan = mpc.plan(phi, x)
    assert plan["commands"].shape == (8, 3) and plan["predicted"].shape == (8, 3)
    np.testing.assert_array_equal(plan["command"], plan["commands"][0])
    for yk in plan["predicted"]:
        assert all(w @ yk + c >= -1e-9 for w, c in nf.facets())


def test_straight_metric_runs_the_image_straight():
    """metric="straight": the image moves along −g s (y − y*) on the affine
    prism (the law of stereo-basic), in the class, in Servo.stereo and in the
    preset's own servo; goal_image is required, and refused elsewhere."""
    rig = fovservo.StereoRig(0.2, (-0.64, 0.64), (-0.48, 0.48))
    goal = [-0.1, 0.1, 0.05]
    nf = fovservo.PrismNf((-0.64, 0.64), (-0.48, 0.48), 0.05, 2.5, goal, form="affine")
    phi = fovservo.Pullback(rig, nf)
    law = fovservo.FirstOrder(gain=3.0, metric="straight", goal_image=goal)
    assert law.dim == 3 and law.metric == "straight"
    np.testing.assert_array_equal(law.goal_image, goal)
    assert fovservo.FirstOrder().goal_image is None
    servo = fovservo.Servo.stereo(focal=500.0, width=640.0, height=480.0, baseline=0.2, goal=goal,
                                  form="affine", k=2.5, gain=3.0, metric="straight")
    for x in [[0.3, -0.2, 2.0], [-0.5, 0.4, 3.0], [0.0, 0.05, 0.6]]:
        u = law.command(phi, x)
        y, dc = rig.image_and_jacobian(x)
        close(dc @ u, -3.0 * (y - np.array(goal)), f"ẏ at {x}", 1e-12, 1e-14)
        close(servo.command_at_image(y), u, f"Servo.stereo at {x}", 1e-12, 1e-15)
        assert phi.evaluate(x)["grad_image"] @ (dc @ u) < 0.0
    preset = fovservo.Servo.from_scenario(fovservo.Scenario.preset("stereo-basic"))
    y = rig.image([0.3, -0.2, 2.0])
    assert np.linalg.norm(preset.command_at_image(y)) > 0
    with pytest.raises(ValueError, match="goal_image"):
        fovservo.FirstOrder(metric="straight")
    with pytest.raises(ValueError, match="goal_image"):
        fovservo.FirstOrder(metric="image", goal_image=goal)
    with pytest.raises(ValueError, match="goal_image"):
        fovservo.FirstOrder(metric="straight", goal_image=[0.0, 0.0, 0.0, 0.0])


def test_servo_refuses_a_straight_law_with_another_goal():
    """Servo(pullback, law, …) takes a metric="straight" law only with the
    pullback's goal image (within 1e-12 relative, rounding only): another
    goal_image would stop the point away from the goal. Planar and stereo;
    the other metrics and laws carry no goal of their own to check."""
    planar = fovservo.Rig.parallel(0.3, (-0.64, 0.64))
    planar_goal = planar.image([0.1, 2.0])
    chain = fovservo.Pullback(planar, fovservo.ChainNf(-0.64, 0.64, [0.0, 0.05, 0.0], 1.5, planar_goal,
                                                       form="affine"))
    stereo = fovservo.StereoRig(0.2, (-0.64, 0.64), (-0.48, 0.48))
    stereo_goal = [-0.1, 0.1, 0.05]
    prism = fovservo.Pullback(stereo, fovservo.PrismNf((-0.64, 0.64), (-0.48, 0.48), 0.05, 2.5, stereo_goal,
                                                       form="affine"))
    for phi, intrinsics, y in [(chain, (500.0, 320.0, 640.0), planar.image([0.5, 3.0])),
                               (prism, (500.0, 640.0, 480.0), stereo.image([0.3, -0.2, 2.0]))]:
        goal = np.asarray(phi.goal_image)
        same = fovservo.Servo(phi, fovservo.FirstOrder(gain=2.0, metric="straight", goal_image=phi.goal_image),
                              intrinsics)
        np.testing.assert_array_equal(same.goal_image, goal)
        rounded = goal * (1.0 + 4e-16) + 1e-16
        fovservo.Servo(phi, fovservo.FirstOrder(metric="straight", goal_image=rounded), intrinsics)
        other = goal + np.r_[1e-6, np.zeros(len(goal) - 1)]
        with pytest.raises(ValueError) as e:
            fovservo.Servo(phi, fovservo.FirstOrder(metric="straight", goal_image=other), intrinsics)
        msg = str(e.value)
        assert "law.goal_image" in msg and "pullback's goal image" in msg, msg
        assert repr(float(other[0])) in msg and repr(float(goal[0])) in msg, msg
        assert "goal_image=pullback.goal_image" in msg and 'metric="image"' in msg, msg
        fovservo.Servo(phi, fovservo.FirstOrder(metric="image"), intrinsics)
        assert np.linalg.norm(same.command_at_image(y)) > 0


def test_servo_planar_from_intrinsics_equals_the_scenarios_servo():
    """`Servo.planar` from pixel intrinsics is the simulator's servo of the
    same scenario (the sampled Case 1 with the shield off)."""
    sc = fovservo.Scenario.preset("sampled-case1").with_set(
        {"controller.shield": False, "nav.form": "paper", "nav.k": 16.0, "controller.barrier": False,
         "controller.rate_floor": False, "controller.shaping": 0.0})
    want = fovservo.Servo.from_scenario(sc)
    got = fovservo.Servo.planar(focal=500.0, width=640.0, baseline=0.3, goal=[-0.2, 0.1], collar=0.05, k=16.0)
    assert got.dim == 2 and got.law == "nf-first-order"
    np.testing.assert_array_equal(got.goal_image, want.goal_image)
    for y in [[-0.2, 0.3], [0.1, 0.35], [-0.5, 0.2]]:
        close(got.command_at_image(y), want.command_at_image(y), f"u at {y}", 1e-12, 1e-15)
    box = fovservo.Servo.planar(focal=500.0, width=640.0, baseline=1.0, goal=[0.1, -0.2], rig="orthogonal",
                                nf="box", form="affine")
    assert np.linalg.norm(box.command_at_image([0.3, 0.2])) > 0
    with pytest.raises(ValueError, match="affine"):
        fovservo.Servo.planar(focal=500.0, width=640.0, baseline=0.3, goal=[-0.2, 0.1], form="affine", k=1.0)
    with pytest.raises(ValueError, match="rig"):
        fovservo.Servo.planar(focal=500.0, width=640.0, baseline=0.3, goal=[-0.2, 0.1], rig="crossed")


def test_servo_stereo_affine_form():
    kw = dict(focal=500.0, width=640.0, height=480.0, baseline=0.2, goal=[-0.1, 0.1, 0.05])
    affine = fovservo.Servo.stereo(form="affine", k=2.5, **kw)
    paper = fovservo.Servo.stereo(**kw)
    y = [-0.3, 0.0, 0.3]
    rig = fovservo.StereoRig(0.2, (-0.64, 0.64), (-0.48, 0.48))
    nf = fovservo.PrismNf((-0.64, 0.64), (-0.48, 0.48), 0.05, 2.5, [-0.1, 0.1, 0.05], form="affine")
    phi = fovservo.Pullback(rig, nf)
    close(affine.command_at_image(y), fovservo.FirstOrder().command(phi, rig.triangulate(y)), "affine u",
          1e-12, 1e-15)
    assert np.abs(affine.command_at_image(y) - paper.command_at_image(y)).max() > 1e-6
    with pytest.raises(ValueError, match="2.5"):
        fovservo.Servo.stereo(form="affine", k=2.0, **kw)


def test_python_loop_of_the_classes_reproduces_the_simulation():
    """A 30 Hz camera without latency, noise or shield: the first-order law
    class in a Python loop with a kinematic point (x ← x + u Δt) follows the
    simulator's run from the same start to 1e-9."""
    sc = fovservo.Scenario.preset("sampled-case1").with_set(
        {"camera.noise": 0.0, "camera.quantize": False, "camera.latency": 0, "controller.shield": False,
         "nav.form": "paper", "nav.k": 16.0, "controller.barrier": False, "controller.rate_floor": False,
         "controller.shaping": 0.0, "start.points": [[0.6, 1.5]], "sim.t_end": 3.0})
    tr = fovservo.simulate(sc)["trace"]
    rig = fovservo.Rig.parallel(0.3, (-0.64, 0.64))
    phi = fovservo.Pullback(rig, fovservo.ChainNf(-0.64, 0.64, [0.0, 0.05, 0.0], 16.0, [-0.2, 0.1]))
    law = fovservo.FirstOrder(gain=1.0, metric="image")
    rate = 30.0
    x = np.array([0.6, 1.5])
    xs, us = [], []
    k = 0
    while k / rate <= tr["t"][-1]:
        u = law.command(phi, x)
        xs.append(x.copy())
        us.append(u)
        x = x + u / rate
        k += 1
    checked = 0
    for i in range(len(tr["t"])):
        t = tr["t"][i]
        j = min(int(np.floor(t * rate + 1e-9)), len(us) - 1)
        want = xs[j] + us[j] * (t - j / rate)
        np.testing.assert_allclose([tr["x1"][i], tr["x2"][i]], want, rtol=0, atol=1e-9, err_msg=f"t = {t}")
        checked += 1
    assert checked > 20


def test_repr_and_copies():
    rig = fovservo.Rig.parallel(1.0, (-0.5, 0.5))
    nf = fovservo.ChainNf(-0.5, 0.5, [0.0, 0.1, 0.0], 4.0, [-0.1, 0.15])
    phi = fovservo.Pullback(rig, nf)
    assert repr(rig) == "Rig.parallel(baseline=1.0, fov=(-0.5, 0.5))"
    assert "ChainNf" in repr(nf) and "Pullback(dim=2" in repr(phi)
    assert isinstance(phi.nf, fovservo.ChainNf) and isinstance(phi.rig, fovservo.Rig)
    assert phi.nf.ends == (-0.5, 0.5) and phi.nf.collars == [0.0, 0.1, 0.0]
    assert rig.kind == "parallel" and rig.baseline == 1.0 and rig.fovs == [(-0.5, 0.5), (-0.5, 0.5)]
    np.testing.assert_allclose(rig.pinholes, [[0.5, 0.0], [-0.5, 0.0]])
    box = fovservo.BoxNf([-0.5, -0.4], [0.5, 0.6], [0.1, -0.2])
    assert box.k is None and box.form == "paper"
    np.testing.assert_array_equal(box.gain, np.eye(2))
    np.testing.assert_allclose(box.rescale([0.5, 0.6]), [0.5, 0.5])


def test_quantile_note_in_sweep_and_compare():
    sc = fovservo.Scenario.preset("paper-case2")
    s = fovservo.sweep(sc, starts="random:20")
    c = fovservo.compare(sc, starts="random:2")
    assert s["note"] == c["note"] and "quantiles" in s["note"]


def test_the_classes_example_runs():
    import pathlib
    import subprocess
    import sys

    script = pathlib.Path(__file__).parents[1] / "examples" / "classes_loop.py"
    out = subprocess.run([sys.executable, str(script), "--seconds", "8"], capture_output=True, text=True, check=True)
    lines = [l for l in out.stdout.splitlines() if "distance to the goal" in l]
    assert len(lines) == 2
    for line in lines:
        assert float(line.split("distance to the goal ")[1].split()[0]) < 1e-2
        assert float(line.split("smallest FOV margin ")[1]) > 0


def test_python_loop_of_the_second_order_class_reproduces_the_simulation():
    """The point mass (m ẍ = τ) under the second-order NF law, each torque
    held for a 30 Hz frame (exact: x ← x + v Δt + ½ a Δt², v ← v + a Δt):
    the class in a Python loop follows the simulator's run to 1e-9."""
    sc = fovservo.Scenario.preset("sampled-point-mass").with_set(
        {"camera.noise": 0.0, "camera.quantize": False, "camera.latency": 0, "controller.shield": False,
         "nav.form": "paper", "nav.k": 4.0, "controller.shaping": 0.0,
         "controller.damping": 15.0, "start.points": [[0.3, 1.8]], "sim.t_end": 2.0})
    tr = fovservo.simulate(sc)["trace"]
    rig = fovservo.Rig.parallel(1.0, (-0.5, 0.5))
    phi = fovservo.Pullback(rig, fovservo.ChainNf(-0.5, 0.5, [0.0, 0.1, 0.0], 4.0, [-0.1, 0.15]))
    law = fovservo.SecondOrder(alpha=100.0, damping=15.0)
    rate = 30.0
    x, v = np.array([0.3, 1.8]), np.zeros(2)
    states, accels = [], []
    k = 0
    while k / rate <= tr["t"][-1]:
        a = law.torque(phi, x, v, mass=1.0) / 1.0
        states.append((x.copy(), v.copy()))
        accels.append(a)
        x, v = x + v / rate + 0.5 * a / rate**2, v + a / rate
        k += 1
    for i in range(len(tr["t"])):
        t = tr["t"][i]
        j = min(int(np.floor(t * rate + 1e-9)), len(accels) - 1)
        (xj, vj), s = states[j], t - j / rate
        np.testing.assert_allclose([tr["x1"][i], tr["x2"][i]], xj + vj * s + 0.5 * accels[j] * s * s,
                                   rtol=0, atol=1e-9, err_msg=f"x at t = {t}")
        np.testing.assert_allclose([tr["v1"][i], tr["v2"][i]], vj + accels[j] * s, rtol=0, atol=1e-9,
                                   err_msg=f"v at t = {t}")
    assert len(tr["t"]) > 30
