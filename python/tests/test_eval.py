"""`Scenario.eval`: the public reference vectors through Python, batched == scalar."""

import json

import numpy as np
import pytest

import fovservo
from conftest import ROOT, reference

REL_TOL = 1e-9
ABS_TOL = 1e-12


def scenario_toml(case, p):
    j = json.dumps
    goal = f"[goal]\nimage = {j(p['goal_y'])}\n"
    if case == "case1":
        return (
            f"[rig]\nkind = \"parallel\"\nbaseline = {j(p['delta'])}\nfov = [{j(p['ymin'])}, {j(p['ymax'])}]\n"
            f"[nav]\nkind = \"chain\"\nk = {j(p['k'])}\ncollar = {j(p['rho'])}\n{goal}"
        )
    if case == "case2":
        return (
            f"[rig]\nkind = \"orthogonal\"\nbaseline = {j(p['delta'])}\nfov = [{j(p['ymin'])}, {j(p['ymax'])}]\n"
            f"[nav]\nkind = \"box\"\ngain = {j(p['K'])}\n{goal}"
        )
    if case == "general":
        s = "[rig]\nkind = \"general\"\n"
        for i in range(2):
            c = p["cameras"][i]
            s += (
                f"[[rig.camera]]\ncam_from_world = {{ theta = {j(c['theta'])}, tx = {j(c['tx'])}, ty = {j(c['ty'])} }}\n"
                f"fov = [{j(p['ymin'][i])}, {j(p['ymax'][i])}]\n"
            )
        return s + f"[nav]\nkind = \"box\"\ngain = {j(p['K'])}\n{goal}"
    assert case == "chain"
    return (
        f"[nav]\nkind = \"chain\"\nlower = {j(p['ymin'])}\nupper = {j(p['ymax'])}\n"
        f"collars = {j(p['rho'])}\nk = {j(p['k'])}\n{goal}"
    )


def close(got, want, what):
    got = np.asarray(got, dtype=float)
    want = np.asarray(want, dtype=float)
    assert got.shape == want.shape, what
    bad = np.abs(got - want) > REL_TOL * np.abs(want) + ABS_TOL
    assert not bad.any(), f"{what}: got {got}, want {want}"


DATA = reference()
# The eval keys compared with the reference outputs, by case (shared with
# the CLI's test).
KEYS = json.loads((ROOT / "crates" / "fovservo" / "tests" / "data" / "eval_keys.json").read_text())


@pytest.mark.parametrize("pset", DATA["param_sets"], ids=lambda s: s["id"])
def test_reference_vectors(pset):
    case = pset["case"]
    sc = fovservo.Scenario.from_toml(scenario_toml(case, pset["params"]))
    key = "y" if case == "chain" else "x"
    pairs = KEYS["chain" if case == "chain" else "rig"]
    vectors = [v for v in DATA["vectors"] if v["param_set"] == pset["id"]]
    assert vectors
    for v in vectors:
        got = sc.eval(hessian=True, **{key: v["inputs"][key]})
        assert got["error"] is None, (v["id"], got["error"])
        for mine, theirs in pairs:
            close(got[mine], v["outputs"][theirs], f"{v['id']} {mine}")
        assert got["visible"] is (None if case == "chain" else True)
    # The Hessians at the goal, evaluated at the goal image.
    at_goal = sc.eval(y=pset["params"]["goal_y"], hessian=True)
    close(at_goal["hess_phi_image"], pset["goal"]["hess_y_phitilde_goal"], f"{pset['id']} hess_y")
    if case != "chain":
        close(at_goal["hess_phi_task"], pset["goal"]["hess_x_phi_goal"], f"{pset['id']} hess_x")
    assert abs(at_goal["phi"]) < ABS_TOL


def test_eval_keys_and_types():
    sc = fovservo.Scenario.preset("paper-case1")
    out = sc.eval(x=[0.3, 3.0])
    assert list(out) == [
        "x", "y", "visible", "dc", "det_dc", "triangulated", "depths", "phi", "grad_phi_image",
        "grad_phi_task", "boundary_distance", "hess_phi_image", "hess_phi_task", "error",
    ]
    assert isinstance(out["dc"], np.ndarray) and out["dc"].shape == (2, 2)
    assert out["hess_phi_image"] is None and out["error"] is None
    # ∇φ = Dcᵀ ∇φ̃
    np.testing.assert_allclose(out["grad_phi_task"], out["dc"].T @ out["grad_phi_image"], rtol=1e-14)
    behind = sc.eval(x=[0.0, -3.0])
    assert behind["visible"] is False and behind["phi"] is None and "behind" in behind["error"]


def test_eval_matches_the_cli(cli):
    import subprocess

    lines = ['{"x": [0.3, 3.0]}', '{"y": [0.1, 0.2]}', '{"x": [0.0, -3.0]}', '{"y": [0.2, 0.1]}']
    out = subprocess.run([cli, "eval", "paper-case1", "--hessian"], input="\n".join(lines),
                         capture_output=True, text=True, check=True)
    sc = fovservo.Scenario.preset("paper-case1")
    for line, text in zip(lines, out.stdout.splitlines()):
        want = json.loads(text)
        got = sc.eval(hessian=True, **json.loads(line))
        for k, w in want.items():
            g = got[k]
            if w is None or isinstance(w, (bool, str)):
                assert g == w, k
            else:
                np.testing.assert_array_equal(g, np.asarray(w), err_msg=k)


@pytest.mark.parametrize("name,key,points", [
    ("paper-case1", "x", [[0.3, 3.0], [0.0, -3.0], [-0.2, 2.0], [5.0, 1.0]]),
    ("paper-case2", "y", [[0.1, 0.2], [-0.3, 0.0], [2.0, 2.0]]),
    ("stereo-basic", "x", [[0.0, 0.0, 1.0], [0.05, -0.02, 1.5], [0.0, 0.0, -1.0]]),
])
def test_batched_eval_equals_scalar(name, key, points):
    sc = fovservo.Scenario.preset(name)
    batch = sc.eval(hessian=True, **{key: np.array(points)})
    for i, p in enumerate(points):
        one = sc.eval(hessian=True, **{key: p})
        for k, v in one.items():
            b = batch[k]
            if k == "error":
                assert b[i] == v
            elif k == "visible":
                assert bool(b[i]) == bool(v)
            elif v is None:
                assert b is None or np.isnan(b[i]).all(), k
            else:
                np.testing.assert_array_equal(b[i], v, err_msg=f"{k}[{i}]")
    assert batch["x" if key == "x" else "y"].shape == (len(points), len(points[0]))


def test_eval_errors():
    sc = fovservo.Scenario.preset("paper-case1")
    with pytest.raises(ValueError, match="must have 2 numbers"):
        sc.eval(x=[1.0])
    with pytest.raises(ValueError, match="not both"):
        sc.eval(x=[0.3, 3.0], y=[0.1, 0.2])
    with pytest.raises(ValueError, match="give x"):
        sc.eval()
    with pytest.raises(ValueError, match="finite"):
        sc.eval(x=[np.nan, 1.0])
    with pytest.raises(ValueError, match="dimensions"):
        sc.eval(x=np.zeros((1, 2, 2)))
