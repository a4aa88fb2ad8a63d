"""Scenarios: presets, files, TOML text, errors as ValueError with the CLI's message."""

import subprocess

import pytest

import fovservo


def test_presets_lists_the_builtins():
    names = fovservo.presets()
    assert "paper-case1" in names and "stereo-basic" in names
    assert len(names) == len(set(names)) >= 10
    for n in names:
        assert fovservo.preset_description(n)


@pytest.mark.parametrize("name", fovservo.presets())
def test_presets_round_trip(name, tmp_path):
    a = fovservo.Scenario.preset(name)
    b = fovservo.Scenario.from_toml(fovservo.preset_toml(name))
    path = tmp_path / f"{name}.toml"
    path.write_text(fovservo.preset_toml(name))
    c = fovservo.Scenario.from_file(path)
    d = fovservo.Scenario.from_toml(a.to_toml())
    assert a.to_toml() == b.to_toml() == c.to_toml() == d.to_toml()
    assert a.name == name
    assert a.is_stereo == name.startswith("stereo")
    assert a.dim == (3 if a.is_stereo else 2)


def test_unknown_preset_is_a_value_error():
    with pytest.raises(ValueError, match='no preset named "nope"; the presets are: paper-case1'):
        fovservo.Scenario.preset("nope")


def test_missing_file_is_a_value_error(tmp_path):
    with pytest.raises(ValueError, match="cannot read"):
        fovservo.Scenario.from_file(tmp_path / "missing.toml")


BAD_KEY = fovservo.preset_toml("paper-case2").replace("baseline = ", "baseline = -", 1)


def test_bad_key_names_the_key():
    with pytest.raises(ValueError, match=r"rig\.baseline"):
        fovservo.Scenario.from_toml(BAD_KEY)


def test_syntax_error_is_a_value_error():
    with pytest.raises(ValueError, match="invalid scenario file"):
        fovservo.Scenario.from_toml("[rig\n")


def test_errors_carry_the_cli_message(cli, tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(BAD_KEY)
    with pytest.raises(ValueError) as e:
        fovservo.Scenario.from_file(path)
    out = subprocess.run([cli, "eval", str(path)], input="", capture_output=True, text=True)
    assert out.returncode == 2
    assert out.stderr.strip() == f"error: {e.value}"


def test_bad_simulation_table_fails_in_simulate_as_in_the_cli(cli, tmp_path):
    text = fovservo.preset_toml("paper-case2").replace("[plant]", "[plant]\nmass = -1.0", 1)
    path = tmp_path / "bad.toml"
    path.write_text(text)
    sc = fovservo.Scenario.from_file(path)
    with pytest.raises(ValueError) as e:
        fovservo.simulate(sc)
    out = subprocess.run(
        [cli, "simulate", str(path), "--out", str(tmp_path / "o"), "--no-plots"],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 2
    assert out.stderr.strip() == f"error: {e.value}"


def test_set_overrides():
    sc = fovservo.Scenario.preset("paper-case1")
    s2 = sc.with_set({"sim.t_end": 3.5, "name": "short"})
    assert s2.name == "short"
    assert "t_end = 3.5" in s2.to_toml()
    s3 = fovservo.Scenario.from_toml(sc.to_toml()).with_set(["sim.t_end=3.5", "name=short"])
    assert s3.to_toml() == s2.to_toml()
    with pytest.raises(ValueError, match="after --set"):
        sc.with_set({"rig.baseline": -1})


def test_set_takes_numpy_values():
    import numpy as np

    sc = fovservo.Scenario.preset("paper-case1")
    a = sc.with_set({"start.points": np.array([[0.3, 2.0]]), "sim.t_end": np.float64(2.5)})
    b = sc.with_set(["start.points=[[0.3, 2.0]]", "sim.t_end=2.5"])
    assert a.to_toml() == b.to_toml()
