"""`simulate`, and the servo object against the simulator's closed loop."""

import numpy as np
import pytest

import fovservo

TRACE_COLUMNS = "run,controller,start,t,x1,x2,v1,v2,y1,y2,phi,margin,u1,u2,energy,q1,q2".split(",")
STEREO_COLUMNS = ("run,controller,start,t,x1,x2,x3,v1,v2,v3,y1,y2,y3,phi,margin,u1,u2,u3,energy,"
                  "q1,q2,q3").split(",")


def test_simulate_smoke():
    sc = fovservo.Scenario.preset("paper-case2")
    out = fovservo.simulate(sc)
    assert set(out) >= {"fovservo", "name", "scenario", "scenario_toml", "rig", "goal_image", "goal_point", "runs",
                        "trace"}
    assert list(out["trace"]) == TRACE_COLUMNS
    n = len(out["trace"]["t"])
    assert n > 10 and all(len(v) == n for v in out["trace"].values())
    assert isinstance(out["trace"]["x1"], np.ndarray)
    assert out["runs"][0]["outcome"] == "converged"
    assert len(out["runs"]) == len(set(out["trace"]["run"].tolist()))


def test_simulate_set_overrides():
    sc = fovservo.Scenario.preset("paper-case1")
    out = fovservo.simulate(sc, set={"sim.t_end": 0.5})
    assert out["trace"]["t"].max() <= 0.5 + 1e-12
    assert all(r["outcome"] == "time_limit" for r in out["runs"])
    with pytest.raises(ValueError, match="sim.t_end"):
        fovservo.simulate(sc, set={"sim.t_end": -1})


def test_simulate_stereo_smoke():
    out = fovservo.simulate(fovservo.Scenario.preset("stereo-basic"))
    assert list(out["trace"]) == STEREO_COLUMNS
    assert out["runs"][0]["outcome"] == "converged"
    assert out["rig"]["kind"] == "stereo"
    planar = fovservo.simulate(fovservo.Scenario.preset("paper-case2"))
    assert set(out) == set(planar) and set(out["runs"][0]) == set(planar["runs"][0])
    assert set(out["runs"][0]["metrics"]) == set(planar["runs"][0]["metrics"])


def test_simulate_matches_the_cli(cli, tmp_path):
    import json
    import subprocess

    subprocess.run([cli, "simulate", "paper-case2", "--out", str(tmp_path), "--no-plots", "--quiet"], check=True)
    want = json.loads((tmp_path / "summary.json").read_text())
    got = fovservo.simulate(fovservo.Scenario.preset("paper-case2"))
    trace = got.pop("trace")
    assert got == want
    lines = (tmp_path / "trace.csv").read_text().splitlines()
    assert len(lines) - 1 == len(trace["t"])
    last = lines[-1].split(",")
    assert float(last[3]) == trace["t"][-1] and float(last[4]) == trace["x1"][-1]


@pytest.mark.parametrize("name", ["paper-case1", "paper-case2", "case1-kinematic", "general-quad", "stereo-basic",
                                  "stereo-point-mass"])
def test_servo_gives_the_simulators_continuous_commands(name):
    """Every trace row's command is the servo's command at that row's image and state."""
    sc = fovservo.Scenario.preset(name)
    if name == "case1-kinematic":
        # Its runs converge in about 0.2 s: the preset's 0.05 s samples leave too few rows.
        sc = sc.with_set({"sim.sample_dt": 0.01})
    servo = fovservo.Servo.from_scenario(sc)
    tr = fovservo.simulate(sc)["trace"]
    n = servo.dim
    pos, vel, img, cmd = ([f"{c}{k}" for k in range(1, n + 1)] for c in "xvyu")
    run = tr["run"]
    # The closing row of each run (converged: the simulator stops there)
    # records no command; every other row does.
    last = np.append(run[1:] != run[:-1], True)
    rows = [i for i in range(0, len(tr["t"]), max(1, len(tr["t"]) // 200)) if not last[i]]
    assert len(rows) > 20
    for i in rows:
        y = [tr[k][i] for k in img]
        q = [tr[k][i] for k in pos]
        qd = [tr[k][i] for k in vel]
        u = servo.command_at_image(y, q=q, q_dot=qd)
        want = np.array([tr[k][i] for k in cmd])
        np.testing.assert_allclose(u, want, rtol=1e-9, atol=1e-12, err_msg=f"{name} row {i}")


def test_python_loop_reproduces_the_sampled_simulation():
    """A 30 Hz camera, one frame late, the shield on: the servo in a Python
    loop with a kinematic point (x ← x + u Δt) follows the simulator's run
    from the same start to 1e-9."""
    # The paper's form (k = 16) without the barrier or the rate floor: the
    # preset's barrier law stalls at the depth limit under an exact camera,
    # where commands growing like 1/(1 − φ) amplify rounding past 1e-9
    # (docs/sampled.md, an open problem).
    sc = fovservo.Scenario.preset("sampled-case1").with_set(
        {"camera.noise": 0.0, "camera.quantize": False, "start.points": [[0.6, 1.5]], "sim.t_end": 4.0,
         "nav.form": "paper", "nav.k": 16.0, "controller.barrier": False, "controller.rate_floor": False,
         "controller.shaping": 0.0})
    sim = fovservo.simulate(sc)
    tr = sim["trace"]
    k_px = sc.to_toml()
    assert "focal = 500.0" in k_px
    focal, principal, rate = 500.0, 320.0, 30.0
    servo = fovservo.Servo.from_scenario(sc)
    assert servo.law == "nf-first-order" and servo.dim == 2

    x = np.array([0.6, 1.5])
    waiting = []  # frames waiting out the one-frame latency
    xs, ts, commands = [x.copy()], [0.0], []
    t_end = tr["t"][-1]
    k = 0
    while k / rate < t_end:
        t = k / rate
        y = sc.eval(x=x)["y"]
        waiting.append((t, principal + focal * y))
        if len(waiting) > 1:
            taken, px = waiting.pop(0)
            out = servo.command(px, taken, t)
            assert out["dropped"] is None, out["dropped"]
        else:
            out = servo.unusable(t)
        u = out["command"]
        commands.append(u)
        x = x + u * ((k + 1) / rate - t)
        k += 1
        xs.append(x.copy())
        ts.append(k / rate)
    xs, ts = np.array(xs), np.array(ts)
    # The trace rows lie inside the holds: x(t) = x_k + u_k (t − t_k).
    for i in range(len(tr["t"])):
        t = tr["t"][i]
        j = min(int(np.floor(t * rate + 1e-9)), len(commands) - 1)
        want = xs[j] + commands[j] * (t - ts[j])
        got = np.array([tr["x1"][i], tr["x2"][i]])
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9, err_msg=f"t = {t}")


def test_servo_stereo_from_intrinsics():
    servo = fovservo.Servo.stereo(focal=500.0, width=640.0, height=480.0, baseline=0.2,
                                  goal=[-0.1, 0.1, 0.05], speed_limit=0.5)
    out = servo.command([[370.0, 205.0], [290.0, 205.5]], 0.0, 0.02)
    assert out["dropped"] is None
    assert np.linalg.norm(out["command"]) > 0
    d = out["diagnostics"]
    assert d["fov_margin"] > 0 and d["row_disagreement_px"] == 0.5
    swapped = servo.command({"left": (290.0, 205.0), "right": (370.0, 205.0)}, 0.03, 0.04)
    assert "swapped" in swapped["dropped"]
    np.testing.assert_array_equal(swapped["command"], np.zeros(3))
    with pytest.raises(ValueError):
        fovservo.Servo.stereo(focal=-1.0, width=640.0, height=480.0, baseline=0.2, goal=[0, 0, 0])


def test_servo_needs_a_rig():
    sc = fovservo.Scenario.from_toml(fovservo.preset_toml("paper-case1").split("[rig]")[0]
                                     + "[nav]\nkind = \"chain\"\nlower = -1.0\nupper = 1.0\n"
                                     "collars = [0.1, 0.1]\nk = 4.0\n[goal]\nimage = [0.0]\n")
    with pytest.raises(ValueError, match="rig"):
        fovservo.Servo.from_scenario(sc)


def test_the_example_runs():
    import pathlib
    import subprocess
    import sys

    script = pathlib.Path(__file__).parents[1] / "examples" / "servo_loop.py"
    out = subprocess.run([sys.executable, str(script), "--seconds", "4"], capture_output=True, text=True, check=True)
    assert "distance to the goal" in out.stdout
    dist = float(out.stdout.split("distance to the goal ")[1].split()[0])
    assert dist < 1e-2


def test_compare_smoke():
    out = fovservo.compare(fovservo.Scenario.preset("paper-case2"), starts="random:40")
    names = [c["name"] for c in out["controllers"]]
    assert names[0].startswith("nf") and any(n.startswith("classical") for n in names)
    for c in out["controllers"]:
        assert c["total"] == 40 and len(out["rows"][c["name"]]["index"]) == 40
    st = fovservo.compare(fovservo.Scenario.preset("stereo-basic"), starts="random:20")
    assert len(st["controllers"]) == 4 and set(st["rows"]) == {c["name"] for c in st["controllers"]}
    assert set(st) == set(out) and set(st["controllers"][0]) == set(out["controllers"][0])


def test_compare_matches_the_cli(cli, tmp_path):
    import json
    import subprocess

    subprocess.run([cli, "compare", "paper-case2", "--starts", "random:40", "--seed", "7", "--out", str(tmp_path),
                    "--no-plots", "--quiet"], check=True)
    want = json.loads((tmp_path / "compare.json").read_text())
    got = fovservo.compare(fovservo.Scenario.preset("paper-case2"), starts="random:40", seed=7)
    got.pop("rows")
    assert got == want


def test_ctrl_c_interrupts_simulate_between_starts():
    import os
    import signal
    import threading

    sc = fovservo.Scenario.preset("paper-case1")
    grid = [[float(a), float(b)] for a in np.linspace(-0.3, 0.3, 25) for b in np.linspace(1.5, 3.5, 25)]
    points = [p for p in grid if (sc.eval(x=p)["phi"] or 1.0) < 0.9]
    assert len(points) > 100
    many = sc.with_set({"start.points": points, "start.velocities": None})
    timer = threading.Timer(0.3, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            fovservo.simulate(many)
    finally:
        timer.cancel()
