"""The Panda's joint-space servo (`fovservo.PandaServo`): a loop closed in
Python on its commands and the model's holds is fovservo's own sampled loop;
the diagnostics and the refusals of bad input; the three laws; the same
starts and runs as the command line's."""

import json
import subprocess

import numpy as np
import pytest

import fovservo


def test_a_python_loop_on_the_servo_is_fovservos_sampled_loop():
    s = fovservo.PandaServo("panda-stereo-sampled", "nf")
    assert s.hold == pytest.approx(1.0 / 30.0)
    q0 = s.starts(1, seed=1, space="image")[0]
    ref = s.simulate(q0, noise_px=0.0, t_end=2.0)
    q, qd = np.array(q0), np.zeros(7)
    frames = []
    n = len(ref["t"]) - 1
    assert n >= 55
    for k in range(n):
        assert np.allclose(q, ref["q"][k], atol=1e-6, rtol=0), k
        assert np.allclose(qd, ref["q_dot"][k], atol=1e-5, rtol=0), k
        frames.append((s.pixels(q), q.copy()))
        # One frame of latency: the command of frame k reads frame k − 1.
        pixels, q_frame = frames[k - 1] if k >= 1 else (None, q)
        c = s.command(pixels, q, qd, q_frame=q_frame)
        assert c["shielded"]
        assert np.allclose(c["torque"], ref["torque"][k], atol=1e-4, rtol=1e-6), k
        q, qd = s.hold_torque(q, qd, c["torque"], s.hold)
    # The loop moved the marker towards the goal.
    goal = np.array(s.goal_pixels)
    start_error = np.abs(np.array(s.pixels(q0)) - goal).max()
    assert np.abs(np.array(s.pixels(q)) - goal).max() < 0.5 * start_error


def test_the_command_reports_what_the_servo_saw_and_refuses_bad_input():
    s = fovservo.PandaServo("panda-stereo", "nf")
    assert s.hold is None and s.law == "nf-second-order"
    rest = s.rest
    at_goal = s.command(s.goal_pixels, rest, np.zeros(7))
    assert at_goal["used_frame"] and at_goal["phi"] == pytest.approx(0.0, abs=1e-12)
    assert at_goal["sigma_min"] > s.rank_floor and not at_goal["below_rank_floor"]
    assert at_goal["fov_margin_px"] > 100
    # At rest at the goal the law holds the arm against gravity: a torque
    # of tens of N m that leaves it at rest.
    q1, qd1 = s.hold_torque(rest, np.zeros(7), at_goal["torque"], 0.1)
    assert np.abs(at_goal["torque"]).max() > 1.0
    assert np.abs(qd1).max() < 1e-6 and np.abs(q1 - rest).max() < 1e-7
    blind = s.command(None, rest, np.zeros(7))
    assert not blind["used_frame"] and blind["phi"] is None
    with pytest.raises(ValueError, match="q must have 7 numbers"):
        s.command(s.goal_pixels, rest[:6], np.zeros(7))
    with pytest.raises(ValueError, match=r"q_dot\[2\] = NaN"):
        s.command(s.goal_pixels, rest, [0, 0, float("nan"), 0, 0, 0, 0])
    with pytest.raises(ValueError, match="pixels must be"):
        s.command([[1.0, 2.0]], rest, np.zeros(7))
    beyond = np.array(rest)
    beyond[3] = 0.5  # joint 4's upper limit is 0
    with pytest.raises(ValueError, match="joint 4"):
        s.command(s.goal_pixels, beyond, np.zeros(7))
    with pytest.raises(ValueError, match="joint 4"):
        s.check_start(beyond)
    with pytest.raises(ValueError, match="certificate"):
        s.check_start(rest, np.full(7, 20.0))
    assert s.check_start(rest)["holds"]
    with pytest.raises(ValueError, match="panda-stereo and panda-stereo-sampled"):
        fovservo.PandaServo("stereo-basic")
    with pytest.raises(ValueError, match="cbf-qp"):
        fovservo.PandaServo("panda-stereo", "mpc")
    with pytest.raises(ValueError, match="positive"):
        s.hold_torque(rest, np.zeros(7), np.zeros(7), 0.0)


def test_the_three_laws_reach_the_goal_from_the_same_start():
    q0 = fovservo.PandaServo("panda-stereo").starts(1, seed=2, space="image")[0]
    for law, name in [("nf", "nf-second-order"), ("classical", "classical-pd"), ("cbf-qp", "cbf-qp")]:
        s = fovservo.PandaServo("panda-stereo", law)
        assert s.law == name and s.tuning
        r = s.simulate(q0)
        assert r["outcome"] == "converged", (law, r["outcome"])
        assert r["min_fov_margin_px"] > 0 and r["final_pixel_error"] < 1.0
        assert r["min_sigma"] >= s.rank_floor


def test_the_starts_and_runs_are_the_command_lines(cli, tmp_path):
    out = subprocess.run(
        [cli, "simulate", "panda-stereo", "--no-plots", "--out", str(tmp_path / "sim")],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 0, out.stderr
    summary = json.loads((tmp_path / "sim" / "summary.json").read_text())
    s = fovservo.PandaServo("panda-stereo")
    starts = s.starts(4, seed=1, space="image")
    assert len(starts) == len(summary["runs"]) == 4
    for q0, run in zip(starts[:2], summary["runs"][:2]):
        r = s.simulate(q0)
        assert r["outcome"] == run["panda"]["outcome"]
        assert r["time_to_goal"] == pytest.approx(run["panda"]["time_to_goal_s"], abs=1e-12)
        assert r["min_sigma"] == pytest.approx(run["panda"]["min_sigma_min_of_feature_jacobian"], rel=1e-12)
