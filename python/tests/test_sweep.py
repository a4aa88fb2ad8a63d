"""`sweep`: the CLI's summary, shards, errors, Ctrl-C."""

import json
import os
import signal
import subprocess
import threading
import time

import numpy as np
import pytest

import fovservo

VOLATILE = {"elapsed_s", "starts_per_second"}


def test_sweep_smoke():
    out = fovservo.sweep(fovservo.Scenario.preset("paper-case2"), starts="random:100", seed=3)
    assert out["total"] == 100
    assert sum(out["outcomes"].values()) == 100
    rows = out["rows"]
    assert len(rows["index"]) == 100 and isinstance(rows["x1"], np.ndarray)
    assert set(rows["outcome"]) <= {"converged", "left_fov", "behind_camera", "time_limit"}
    assert out["sweep"]["seed"] == 3 and out["interrupted"] is False


@pytest.mark.parametrize("name", ["paper-case2", "stereo-basic"])
def test_sweep_matches_the_cli(cli, tmp_path, name):
    subprocess.run([cli, "sweep", name, "--starts", "random:60", "--seed", "7", "--out", str(tmp_path),
                    "--no-plots", "--quiet"], check=True)
    want = json.loads((tmp_path / "summary.json").read_text())
    got = fovservo.sweep(fovservo.Scenario.preset(name), starts="random:60", seed=7)
    rows = got.pop("rows")
    for k in VOLATILE:
        want.pop(k)
        got.pop(k)
    assert got == want
    lines = (tmp_path / "starts.csv").read_text().splitlines()
    assert len(lines) - 1 == len(rows["index"])


def test_shards_add_up():
    sc = fovservo.Scenario.preset("paper-case2")
    whole = fovservo.sweep(sc, starts="random:90")
    parts = [fovservo.sweep(sc, starts="random:90", shard=f"{i}/3") for i in (1, 2, 3)]
    assert sum(p["total"] for p in parts) == whole["total"]
    idx = np.concatenate([p["rows"]["index"] for p in parts])
    np.testing.assert_array_equal(idx, whole["rows"]["index"])
    np.testing.assert_array_equal(np.concatenate([p["rows"]["t_end"] for p in parts]), whole["rows"]["t_end"])
    assert fovservo.sweep(sc, starts="random:90", shard=(2, 3))["total"] == parts[1]["total"]


def test_sweep_errors():
    sc = fovservo.Scenario.preset("paper-case2")
    with pytest.raises(ValueError, match="random:N"):
        fovservo.sweep(sc, starts="many")
    with pytest.raises(ValueError, match="shard"):
        fovservo.sweep(sc, shard="4/3")
    with pytest.raises(ValueError, match="space"):
        fovservo.sweep(sc, space="joint")
    with pytest.raises(ValueError, match="max-speed"):
        fovservo.sweep(sc, max_speed=1.0)


def test_ctrl_c_interrupts_a_sweep():
    """SIGINT while the sweep runs (its GIL released, so a Python thread can
    send it) stops it between chunks with KeyboardInterrupt."""
    sc = fovservo.Scenario.preset("paper-case1")
    timer = threading.Timer(0.5, lambda: os.kill(os.getpid(), signal.SIGINT))
    started = time.monotonic()
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            fovservo.sweep(sc, starts="random:1000000")
    finally:
        timer.cancel()
    assert time.monotonic() - started < 60
