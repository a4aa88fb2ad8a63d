"""Type stubs of the compiled module (re-exported by ``fovservo``)."""

from __future__ import annotations

from os import PathLike
from typing import Any, Generic, Mapping, Optional, Protocol, Sequence, TypeVar, Union, type_check_only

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

Pair = tuple[float, float]
Facets = list[tuple[FloatArray, float]]

# The stub-only classes below (``type_check_only``: the module has no such
# names) state once what several classes share; each class that lists one
# as a base has those members at run time.

@type_check_only
class _CameraMap(Protocol):
    """What both rigs answer: the camera map, its derivatives, its inverse,
    the visible set."""

    def image(self, x: ArrayLike) -> FloatArray: ...
    def jacobian(self, x: ArrayLike) -> FloatArray: ...
    def image_and_jacobian(self, x: ArrayLike) -> tuple[FloatArray, FloatArray]: ...
    def det_jacobian(self, x: ArrayLike) -> float: ...
    def image_hessians(self, x: ArrayLike) -> FloatArray: ...
    def triangulate(self, y: ArrayLike) -> FloatArray: ...
    def visible(self, x: ArrayLike) -> bool: ...
    def visibility(self, x: ArrayLike) -> Optional[str]: ...
    def check_image(self, y: ArrayLike) -> Optional[str]: ...

class Rig(_CameraMap):
    """Two planar cameras: the camera map ``c(x)`` (eq. 2.6), ``Dc``,
    triangulation ``c⁻¹``, the visible set."""

    @staticmethod
    def parallel(baseline: float, fov: Pair) -> Rig:
        """Case 1 (eq. 2.11–2.12)."""
    @staticmethod
    def orthogonal(baseline: float, fov: Pair) -> Rig:
        """Case 2 (eq. 2.18–2.20)."""
    @staticmethod
    def general(pose1: tuple[float, float, float], fov1: Pair, pose2: tuple[float, float, float], fov2: Pair) -> Rig:
        """Any two cameras (§2.3); ``pose = (theta, tx, ty)``, cam_from_world."""
    @property
    def kind(self) -> str: ...
    @property
    def baseline(self) -> Optional[float]: ...
    @property
    def fovs(self) -> list[Pair]: ...
    @property
    def pinholes(self) -> FloatArray: ...
    def depths(self, x: ArrayLike) -> FloatArray: ...
    def singular_image(self) -> Optional[FloatArray]: ...

class StereoRig(_CameraMap):
    """A rectified stereo pair (§3): ``c(X) = ((X − δ/2)/Z, (X + δ/2)/Z, Y/Z)``."""

    def __init__(self, baseline: float, columns: Pair, rows: Pair) -> None: ...
    def with_pose(self, orientation: ArrayLike, position: ArrayLike) -> StereoRig: ...
    @property
    def baseline(self) -> float: ...
    @property
    def columns(self) -> Pair: ...
    @property
    def rows(self) -> Pair: ...
    def margins(self, y: ArrayLike) -> list[float]: ...
    def to_rig(self, x: ArrayLike) -> FloatArray: ...
    def to_world(self, x: ArrayLike) -> FloatArray: ...

class NavigationFunction:
    """The image-space NFs' base class: value, gradient, Hessian, domain."""

    @property
    def dim(self) -> int: ...
    @property
    def goal(self) -> FloatArray: ...
    @property
    def form(self) -> str: ...
    @property
    def k(self) -> Optional[float]: ...
    def value(self, y: ArrayLike) -> float: ...
    def gradient(self, y: ArrayLike) -> FloatArray: ...
    def value_and_gradient(self, y: ArrayLike) -> tuple[float, FloatArray]: ...
    def hessian(self, y: ArrayLike) -> FloatArray: ...
    def check(self, y: ArrayLike) -> None: ...
    def contains(self, y: ArrayLike) -> bool: ...
    def boundary_distance(self, y: ArrayLike) -> float: ...
    def facets(self) -> Facets: ...

class ChainNf(NavigationFunction):
    """The chain NF of Prop. 2.1 (eq. 2.16–2.17), paper or affine form."""

    def __init__(
        self, lower: float, upper: float, collars: Sequence[float], k: float, goal: Sequence[float], form: str = "paper"
    ) -> None: ...
    @property
    def ends(self) -> Pair: ...
    @property
    def collars(self) -> list[float]: ...

class BoxNf(NavigationFunction):
    """The box NF of eq. 2.21 (paper) or its affine-factor form."""

    def __init__(
        self,
        lower: Sequence[float],
        upper: Sequence[float],
        goal: Sequence[float],
        gain: Optional[ArrayLike] = None,
        form: str = "paper",
        k: Optional[float] = None,
    ) -> None: ...
    @property
    def gain(self) -> FloatArray: ...
    @property
    def lower(self) -> FloatArray: ...
    @property
    def upper(self) -> FloatArray: ...
    def rescale(self, y: ArrayLike) -> FloatArray: ...

class PrismNf(NavigationFunction):
    """The stereo prism NF (paper k ≥ 5, affine k ≥ 2.5)."""

    def __init__(
        self, columns: Pair, rows: Pair, collar: float, k: float, goal: Sequence[float], form: str = "paper"
    ) -> None: ...
    @property
    def collar(self) -> float: ...

class IntervalNf(NavigationFunction):
    """The 1-D NF of §4.3."""

    def __init__(self, collar: float) -> None: ...
    def spring_alpha(self, stiffness: float) -> float: ...

class Pullback:
    """``φ = φ̃ ∘ c``, ``∇φ = Dcᵀ∇φ̃`` (eq. 2.14)."""

    def __init__(self, rig: Union[Rig, StereoRig], nf: NavigationFunction) -> None: ...
    @property
    def dim(self) -> int: ...
    @property
    def goal_point(self) -> FloatArray: ...
    @property
    def goal_image(self) -> FloatArray: ...
    @property
    def rig(self) -> Union[Rig, StereoRig]: ...
    @property
    def nf(self) -> NavigationFunction: ...
    def evaluate(self, x: ArrayLike) -> dict[str, Any]:
        """``{"y", "dc", "phi", "grad_image", "grad_task"}`` at a world point."""
    def value(self, x: ArrayLike) -> float: ...
    def gradient(self, x: ArrayLike) -> FloatArray: ...
    def hessian(self, x: ArrayLike) -> FloatArray: ...

_Torque = TypeVar("_Torque", covariant=True)

@type_check_only
class _Law(Protocol):
    @property
    def dim(self) -> Optional[int]:
        """2 or 3 when the law's goal or matrices fix it, None when it takes the pullback's."""

@type_check_only
class _PointMassLaw(_Law, Protocol, Generic[_Torque]):
    def torque(
        self,
        pullback: Pullback,
        q: ArrayLike,
        q_dot: Optional[ArrayLike] = None,
        mass: float = 1.0,
        gravity: Optional[ArrayLike] = None,
    ) -> _Torque:
        """The torque for a point mass ``mass`` [kg] under ``gravity`` at ``q`` with rate ``q_dot``."""

class FirstOrder(_Law):
    """``u = −g M(x) ∇φ(x)`` (§4), optional speed limit and barrier."""

    def __init__(
        self,
        gain: float = 1.0,
        metric: Union[None, str, ArrayLike] = None,
        speed_limit: Optional[float] = None,
        barrier: bool = False,
        goal_image: Optional[ArrayLike] = None,
    ) -> None: ...
    @property
    def gain(self) -> float: ...
    @property
    def metric(self) -> Union[str, FloatArray]: ...
    @property
    def goal_image(self) -> Optional[FloatArray]: ...
    @property
    def speed_limit(self) -> Optional[float]: ...
    @property
    def barrier(self) -> bool: ...
    def command(self, pullback: Pullback, x: ArrayLike) -> FloatArray: ...
    def command_from(self, at: Mapping[str, Any]) -> FloatArray: ...

class SecondOrder(_PointMassLaw[FloatArray]):
    """``τ = −α ∇_q φ − B q̇ + g(q)`` and its energy certificate (§4)."""

    def __init__(
        self,
        alpha: float,
        damping: Union[float, ArrayLike],
        torque_limit: Union[None, float, ArrayLike] = None,
        barrier: bool = False,
        shaping: float = 0.0,
        shaped_damping: bool = False,
    ) -> None: ...
    @property
    def alpha(self) -> float: ...
    @property
    def barrier(self) -> bool: ...
    @property
    def shaping(self) -> float: ...
    @property
    def shaped_damping(self) -> bool: ...
    def torque_from(self, grad_q: ArrayLike, q_dot: ArrayLike, gravity: ArrayLike) -> FloatArray: ...
    def certificate(
        self, pullback: Pullback, q: ArrayLike, q_dot: Optional[ArrayLike] = None, mass: float = 1.0
    ) -> dict[str, Any]: ...
    def max_safe_speed(self, pullback: Pullback, q: ArrayLike, direction: ArrayLike, mass: float = 1.0) -> float: ...
    def potential(self, phi: float) -> float: ...
    def gradient_scale(self, phi: float) -> float: ...
    def damping_scale(self, phi: float) -> float: ...
    def certifying_alpha(self, phi: float, kinetic: float, margin: float = 0.0) -> Optional[float]: ...

class Classical(_Law):
    """Classical IBVS, ``u = −λ J⁺ (y − y*)`` (eq. 1.1)."""

    def __init__(
        self,
        goal_image: ArrayLike,
        goal_jacobian: ArrayLike,
        gain: float = 1.0,
        jacobian: str = "current",
        speed_limit: Optional[float] = None,
    ) -> None: ...
    @staticmethod
    def for_point(
        rig: Union[Rig, StereoRig],
        goal_image: ArrayLike,
        gain: float = 1.0,
        jacobian: str = "current",
        speed_limit: Optional[float] = None,
    ) -> Classical: ...
    @property
    def gain(self) -> float: ...
    @property
    def jacobian(self) -> str: ...
    @property
    def goal_image(self) -> FloatArray: ...
    @property
    def speed_limit(self) -> Optional[float]: ...
    def velocity(self, y: ArrayLike, jacobian: ArrayLike) -> FloatArray: ...
    def force(
        self,
        y: ArrayLike,
        jacobian: ArrayLike,
        q_dot: ArrayLike,
        damping: Union[float, ArrayLike],
        gravity: Optional[ArrayLike] = None,
        torque_limit: Union[None, float, ArrayLike] = None,
    ) -> FloatArray: ...

class CbfVelocity(_Law):
    """The classical velocity law filtered by a CBF-QP on every facet."""

    def __init__(self, nominal: Classical, rate: float) -> None: ...
    @property
    def rate(self) -> float: ...
    def velocity(self, y: ArrayLike, dc: ArrayLike, nf: NavigationFunction) -> dict[str, Any]: ...
    def velocity_at(self, pullback: Pullback, x: ArrayLike) -> dict[str, Any]: ...

class CbfForce(_PointMassLaw[dict[str, Any]]):
    """The classical PD force filtered by an exponential CBF-QP."""

    def __init__(
        self, nominal: Classical, damping: Union[float, ArrayLike], rate: float,
        torque_limit: Union[None, float, ArrayLike] = None,
    ) -> None: ...
    @property
    def rate(self) -> float: ...

class Mpc(_Law):
    """The image-based MPC baseline (a conic QP each frame, clarabel)."""

    @staticmethod
    def velocity(
        goal_image: ArrayLike, rate: float, horizon: int = 10, step: float = ..., speed_limit: Optional[float] = None
    ) -> Mpc: ...
    @staticmethod
    def force(
        goal_image: ArrayLike,
        frequency: float,
        damping: Union[float, ArrayLike],
        horizon: int = 10,
        step: float = ...,
        torque_limit: Union[None, float, ArrayLike] = None,
    ) -> Mpc: ...
    @property
    def order(self) -> int: ...
    @property
    def horizon(self) -> int: ...
    @property
    def step(self) -> float: ...
    def plan(
        self,
        pullback: Pullback,
        x: ArrayLike,
        q_dot: Optional[ArrayLike] = None,
        mass: float = 1.0,
        gravity: Optional[ArrayLike] = None,
    ) -> dict[str, Any]: ...

Law = Union[FirstOrder, SecondOrder, Classical, CbfVelocity, CbfForce, Mpc]

class PandaServo:
    """The 7-DOF Panda's joint-space servo of a Panda preset: pixels and joint state in, torques out."""

    def __init__(self, preset: str = "panda-stereo-sampled", law: str = "nf") -> None: ...
    @property
    def preset(self) -> str: ...
    @property
    def law(self) -> str: ...
    @property
    def tuning(self) -> str: ...
    @property
    def hold(self) -> float | None: ...
    @property
    def rest(self) -> FloatArray: ...
    @property
    def rank_floor(self) -> float: ...
    @property
    def goal_pixels(self) -> list[list[float]]: ...
    def marker(self, q: Sequence[float]) -> FloatArray: ...
    def pixels(self, q: Sequence[float]) -> list[list[float]] | None: ...
    def starts(self, n: int, seed: int = 1, space: str = "task") -> list[FloatArray]: ...
    def command(
        self,
        pixels: Sequence[Sequence[float]] | None,
        q: Sequence[float],
        q_dot: Sequence[float],
        q_frame: Sequence[float] | None = None,
    ) -> dict[str, Any]: ...
    def check_start(self, q: Sequence[float], q_dot: Sequence[float] | None = None) -> dict[str, Any]: ...
    def hold_torque(
        self, q: Sequence[float], q_dot: Sequence[float], torque: Sequence[float], h: float
    ) -> tuple[FloatArray, FloatArray]: ...
    def simulate(
        self,
        q0: Sequence[float],
        noise_px: float | None = None,
        seed: int = 1,
        trace_dt: float = 0.02,
        t_end: float | None = None,
    ) -> dict[str, Any]: ...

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
        form: str = "paper",
        barrier: bool = False,
    ) -> Servo:
        """A rectified stereo pair from its intrinsics, the prism NF's goal
        image and the first-order NF law."""
    @staticmethod
    def planar(
        focal: float,
        width: float,
        baseline: float,
        goal: Sequence[float],
        rig: str = "parallel",
        nf: str = "chain",
        form: str = "paper",
        collar: float = 0.1,
        k: Optional[float] = None,
        gain: float = 1.0,
        metric: str = "image",
        speed_limit: Optional[float] = None,
        barrier: bool = False,
        principal: Optional[float] = None,
    ) -> Servo:
        """A planar rig of two identical cameras from their pixel intrinsics,
        the chain or box NF's goal image and the first-order NF law."""
    def __init__(
        self,
        pullback: Pullback,
        law: Law,
        intrinsics: Any,
        mass: float = 1.0,
        gravity: Optional[Sequence[float]] = None,
        row_tolerance_px: Optional[float] = 2.0,
        latency_compensation: bool = True,
    ) -> None:
        """A servo from the core classes: pullback, law, pixel intrinsics
        (planar ``(f, c, w)`` or a pair; stereo ``(f, w, h)`` or
        ``(f, w, h, cx, cy)``) and a point mass as the robot's model.

        ``ValueError`` for a ``FirstOrder`` law with ``metric="straight"``
        whose ``goal_image`` is not ``pullback.goal_image`` (equal within
        1e-12 × max(1, |y*_i|) per coordinate, rounding only): it would stop
        the point away from the goal."""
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
