"""fovservo: binocular visual servoing with a limited field of view.

N. J. Cowan's navigation-function controller: the set of positions both
cameras see is mapped into image coordinates, a navigation function φ̃ is
built there (one minimum at the goal image, value 1 on the field-of-view
boundary), and its gradient is pulled back through the camera map,
``∇φ = Dcᵀ ∇φ̃``. The Rust core does the work; this package exposes:

* :class:`Scenario` — ``Scenario.preset(name)``, ``Scenario.from_file(path)``,
  ``Scenario.from_toml(text)``; ``scenario.eval(x=..., y=..., hessian=...)``
  (the keys of ``fovservo eval``, numpy arrays, batched over rows);
* :func:`presets` — the built-in preset names;
* :func:`simulate` — every start of a scenario: ``summary.json`` as a dict
  plus ``trace`` (the columns of ``trace.csv`` as numpy arrays);
* :func:`sweep` — a basin-of-attraction sweep: its ``summary.json`` plus
  ``rows`` (the columns of ``starts.csv``);
* :func:`compare` — NF against classical IBVS on the same starts
  (``compare.json`` plus ``rows`` per controller);
* :class:`Servo` — the measurement-first servo: pixels in, command out
  (``Servo.from_scenario``, ``Servo.planar``, ``Servo.stereo`` from pixel
  intrinsics, ``Servo(pullback, law, intrinsics)`` from the classes below);
* :class:`PandaServo` — the 7-DOF Panda's joint-space servo of the presets
  ``panda-stereo`` and ``panda-stereo-sampled`` (NF, classical or CBF-QP):
  both cameras' pixels and the joint state in, torques and diagnostics out;
  the model's motion under a held torque (``hold_torque``) and fovservo's
  own closed loop (``simulate``) for a loop of your own;
* the core's classes, thin wrappers with the paper's equations in their
  docstrings: rigs :class:`Rig` (Case 1, Case 2, general) and
  :class:`StereoRig`; navigation functions :class:`ChainNf`, :class:`BoxNf`,
  :class:`PrismNf`, :class:`IntervalNf` (base :class:`NavigationFunction`;
  the paper's form and the affine-factor form); :class:`Pullback`
  (``φ = φ̃ ∘ c``, eq. 2.14); the laws :class:`FirstOrder`,
  :class:`SecondOrder`, :class:`Classical` (eq. 1.1), :class:`CbfVelocity`,
  :class:`CbfForce` and :class:`Mpc` — for a simulator loop of your own.

Bad scenarios raise ``ValueError`` with the command line's message.
"""

from ._fovservo import PandaServo, Scenario, Servo, __version__, compare, simulate, sweep
from ._fovservo import (
    BoxNf,
    CbfForce,
    CbfVelocity,
    ChainNf,
    Classical,
    FirstOrder,
    IntervalNf,
    Mpc,
    NavigationFunction,
    PrismNf,
    Pullback,
    Rig,
    SecondOrder,
    StereoRig,
)
from ._fovservo import preset_description, preset_toml
from ._fovservo import presets_list as _presets_list

__all__ = [
    "BoxNf",
    "CbfForce",
    "CbfVelocity",
    "ChainNf",
    "Classical",
    "FirstOrder",
    "IntervalNf",
    "Mpc",
    "NavigationFunction",
    "PandaServo",
    "PrismNf",
    "Pullback",
    "Rig",
    "SecondOrder",
    "StereoRig",
    "Scenario",
    "Servo",
    "compare",
    "presets",
    "preset_description",
    "preset_toml",
    "simulate",
    "sweep",
    "__version__",
]


def presets() -> list[str]:
    """The names of the built-in presets (what ``fovservo scenarios`` lists)."""
    return list(_presets_list())
