"""Type stubs of the compiled module (re-exported by ``fovservo``)."""

from __future__ import annotations

from os import PathLike
from typing import Any, Mapping, Optional, Sequence, Union

import numpy as np
import numpy.typing as npt

__version__: str

ArrayLike = npt.ArrayLike
FloatArray = npt.NDArray[np.float64]
Sets = Union[None, str, Sequence[str], Mapping[str, Any]]

class Scenario:
    """A validated scenario (planar or stereo)."""

    @staticmethod
    def preset(name: str) -> Scenario:
        """A built-in preset by name; ``ValueError`` for an unknown one."""
    @staticmethod
    def from_file(path: Union[str, PathLike[str]]) -> Scenario:
        """A scenario file (TOML); ``ValueError`` with the CLI's message."""
    @staticmethod
    def from_toml(text: str) -> Scenario:
        """A scenario from TOML text; ``ValueError`` with the CLI's message."""
    @property
    def name(self) -> str: ...
    @property
    def is_stereo(self) -> bool: ...
    @property
    def dim(self) -> int:
        """2 (planar), 3 (stereo), or n for a chain NF without a rig."""
    def to_toml(self) -> str:
        """The scenario as TOML, every key resolved."""
    def with_set(self, set: Sets) -> Scenario:
        """The scenario with ``--set`` style overrides applied."""
    def eval(
        self,
        x: Optional[ArrayLike] = None,
        y: Optional[ArrayLike] = None,
        hessian: bool = False,
    ) -> dict[str, Any]:
        """The camera map, NF and gradients, with the keys of ``fovservo eval``.

        A 1-D ``x`` (world point) or ``y`` (image point) gives numpy arrays and
        numbers (``None`` where a field does not apply); an (n, N) array gives
        arrays of n rows (NaN where a row's field does not apply).
        """

class Servo:
    """The measurement-first servo: pixels from both cameras in, command out."""

    @staticmethod
    def from_scenario(scenario: Scenario) -> Servo:
        """The servo the simulator's closed loop runs for ``scenario``."""
    @staticmethod
    def stereo(
        focal: float,
        width: float,
        height: float,
        baseline: float,
        goal: Sequence[float],
        gain: float = 1.0,
        metric: str = "image",
        speed_limit: Optional[float] = None,
        collar: float = 0.05,
        k: float = 6.0,
        row_tolerance_px: Optional[float] = 2.0,
        principal: Optional[tuple[float, float]] = None,
    ) -> Servo:
        """A rectified stereo pair from its intrinsics, the prism NF's goal
        image and the first-order NF law."""
    @property
    def dim(self) -> int: ...
    @property
    def law(self) -> str: ...
    @property
    def order(self) -> int: ...
    @property
    def goal_image(self) -> FloatArray: ...
    def command(
        self,
        pixels: Any,
        t_frame: float,
        t_now: float,
        q: Optional[Sequence[float]] = None,
        q_dot: Optional[Sequence[float]] = None,
    ) -> dict[str, Any]:
        """One frame: ``{"command", "dropped", "diagnostics"}``."""
    def command_normalised(
        self,
        y: Sequence[float],
        t_frame: float,
        t_now: float,
        q: Optional[Sequence[float]] = None,
        q_dot: Optional[Sequence[float]] = None,
    ) -> dict[str, Any]: ...
    def unusable(
        self,
        t_now: float,
        q: Optional[Sequence[float]] = None,
        q_dot: Optional[Sequence[float]] = None,
    ) -> dict[str, Any]: ...
    def command_at_image(
        self,
        y: Sequence[float],
        q: Optional[Sequence[float]] = None,
        q_dot: Optional[Sequence[float]] = None,
    ) -> FloatArray: ...
    def fallback(
        self,
        q: Optional[Sequence[float]] = None,
        q_dot: Optional[Sequence[float]] = None,
    ) -> FloatArray: ...
    def reset(self) -> None: ...

def simulate(scenario: Scenario, set: Sets = None) -> dict[str, Any]:
    """Every start: ``summary.json`` as a dict plus ``trace`` (columns of ``trace.csv``)."""

def sweep(
    scenario: Scenario,
    starts: str = "random:2000",
    seed: int = 7,
    shard: Union[None, str, tuple[int, int]] = None,
    set: Sets = None,
    space: str = "task",
    max_speed: float = 0.0,
) -> dict[str, Any]:
    """A sweep: ``summary.json`` as a dict plus ``rows`` (columns of ``starts.csv``)."""

def compare(
    scenario: Scenario,
    starts: str = "random:2000",
    seed: int = 7,
    set: Sets = None,
    space: str = "task",
    max_speed: float = 0.0,
    classical_jacobian: str = "current",
    shield_classical: bool = False,
) -> dict[str, Any]:
    """NF against classical IBVS: ``compare.json`` as a dict plus ``rows`` per controller."""

def presets_list() -> list[str]: ...
def preset_toml(name: str) -> str: ...
def preset_description(name: str) -> Optional[str]: ...
