"""Shared helpers: the reference data and the `fovservo` binary, if built."""

import json
import os
import pathlib
import shutil

import pytest

DATA = pathlib.Path(__file__).parent / "data"
ROOT = pathlib.Path(__file__).resolve().parents[2]


def reference():
    return json.loads((DATA / "public.json").read_text())


def cli_binary():
    """The `fovservo` binary: $FOVSERVO_BIN, the repository's target folder, or PATH."""
    env = os.environ.get("FOVSERVO_BIN")
    if env:
        return env
    for profile in ("release", "debug"):
        p = ROOT / "target" / profile / "fovservo"
        if p.exists():
            return str(p)
    return shutil.which("fovservo")


@pytest.fixture
def cli():
    b = cli_binary()
    if b is None:
        pytest.skip("the fovservo binary is not built (cargo build -p fovservo-cli)")
    return b
