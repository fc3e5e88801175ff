"""Can a reference be tracked? Position, velocity and torque limits along q_d(t), and the
sample period against the reference's fastest content, checked before a run.

The torque is the nominal input u_d of eq (57) along q_d (the model's inverse dynamics,
Pinocchio's RNEA for URDF robots, plus D₀q̇_d, through G₀⁻¹:
:func:`~isstrack_pin.control.feedforward.nominal_input`): what the actuators must give to
keep the robot on q_d without disturbance. A controller that corrects errors needs more.

The fastest content is f_c, the frequency below which 99 % of the energy of q̈_d lies (all
joints, on the checked grid): the part of the reference the feed-forward (29) follows. A
sampled loop holds the torque for a period h; the check asks for at least
``samples_per_period`` = 20 samples in the period of f_c, h ≤ 1/(20 f_c).

This lives in ``studies`` (not ``trajectories``) because the torque uses the control layer's
feed-forward (one home per formula).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from .._validation import Vector
from ..control.feedforward import nominal_input
from ..control.torque_limits import controller_torque_limits
from ..exceptions import TrajectoryError
from ..models.base import RobotModel, joint_units
from ..trajectories.base import Trajectory

__all__ = ["ReferenceCheck", "ReferenceProblem", "check_reference", "fastest_content"]

#: samples of the fastest content's period a sampled loop should have
SAMPLES_PER_PERIOD = 20.0


@dataclass(frozen=True)
class ReferenceProblem:
    """One place where the reference cannot be tracked.

    Attributes:
        kind: ``"position"``, ``"velocity"``, ``"torque"`` or ``"sample period"``.
        joint: the joint's name ("" for the sample period).
        t: the first time it happens (s).
        value: the value there (rad, rad/s, N·m; the period in s).
        limit: the limit it breaks.
    """

    kind: str
    joint: str
    t: float
    value: float
    limit: float
    unit: str = ""

    def line(self) -> str:
        """One line for people."""
        if self.kind == "sample period":
            return (
                f"the sample period {self.value:g} s is too long for the reference's fastest "
                f"content: at most {self.limit:.3g} s (≥ {SAMPLES_PER_PERIOD:g} samples per "
                f"period of its {1 / (self.limit * SAMPLES_PER_PERIOD):.3g} Hz)"
            )
        if self.kind == "position":
            return (
                f"joint {self.joint!r} leaves its position limits at t = {self.t:.3f} s "
                f"(q_d = {self.value:.4g} {self.unit}, limit {self.limit:.4g})"
            )
        return (
            f"the {self.kind} of joint {self.joint!r} reaches {self.value:.4g} {self.unit} at "
            f"t = {self.t:.3f} s, beyond its limit ±{self.limit:.4g}"
        )


@dataclass
class ReferenceCheck:
    """What :func:`check_reference` found: ``problems`` (empty if none), the largest
    |q̇_d| and |u_d| per joint, and the fastest content f_c (Hz)."""

    problems: list[ReferenceProblem] = field(default_factory=list)
    max_velocity: Vector | None = None
    max_torque: Vector | None = None
    fastest_frequency: float = 0.0
    max_sample_period: float = np.inf

    @property
    def ok(self) -> bool:
        return not self.problems

    def lines(self) -> list[str]:
        return [p.line() for p in self.problems]


def fastest_content(qdd: np.ndarray, dt: float, energy: float = 0.99) -> float:
    """f_c (Hz): the frequency below which ``energy`` of the energy of the samples ``qdd``
    (shape (N, n), spacing ``dt`` s) lies, their mean and slope removed, under a Hann window
    (so a tone that does not fill whole periods does not leak over the spectrum); 0 for a
    constant, or for content too slow for the window to resolve (f_c ≤ 3/(N dt), the
    window's own leakage)."""
    x = np.asarray(qdd, dtype=np.float64)
    scale = float(np.sum(x * x))
    k = np.arange(x.shape[0], dtype=np.float64)
    trend = np.polynomial.polynomial.polyfit(k, x, 1)  # mean and slope: not content
    x = x - np.polynomial.polynomial.polyval(k, trend).T
    x = x * np.hanning(x.shape[0])[:, None]  # Hann: little leakage
    power = (np.abs(np.fft.rfft(x, axis=0)) ** 2).sum(axis=1)
    total = power.sum()
    if total <= 1e-20 * scale * x.shape[0] or total == 0.0:  # rounding left by the fit
        return 0.0
    freqs = np.fft.rfftfreq(x.shape[0], dt)
    i = int(np.searchsorted(np.cumsum(power) / total, energy))
    f_c = float(freqs[min(i, freqs.size - 1)])
    return f_c if f_c > 3.0 / (x.shape[0] * dt) else 0.0


def _limits(model: RobotModel, attr: str, given: ArrayLike | str | None) -> Vector | None:
    """Per-joint limits: given numbers, or the model's (URDF) ones where positive (inf
    where the URDF has none), or None."""
    if given is None:
        return None
    if isinstance(given, str):
        if given != "urdf":
            raise TrajectoryError(f"limits must be 'urdf', numbers or None, got {given!r}")
        values = getattr(model, attr, None)
        if values is None:
            return None
        lim = np.asarray(values, dtype=np.float64).copy()
        lim[~(np.isfinite(lim) & (lim > 0))] = np.inf
        return lim
    return controller_torque_limits(model, given, error=TrajectoryError)


def check_reference(
    model: RobotModel,
    trajectory: Trajectory,
    t_span: tuple[float, float],
    sample_period: float | None = None,
    velocity_limits: ArrayLike | str | None = "urdf",
    torque_limits: ArrayLike | str | None = "urdf",
    samples: int = 2048,
) -> ReferenceCheck:
    """Check ``trajectory`` against ``model`` on ``samples`` uniform times of ``t_span``.

    Args:
        velocity_limits, torque_limits: ``"urdf"`` (the URDF's ``<limit velocity/effort>``;
            joints without one are not checked), numbers (one or n), or None (not checked).
        sample_period: the sampled loop's period h (s); None: continuous time, not checked.

    Returns:
        A :class:`ReferenceCheck`; its ``problems`` hold the first time of each
        (kind, joint) that fails, in time order.
    """
    t0, t1 = (float(x) for x in t_span)
    if not (np.isfinite(t0) and np.isfinite(t1) and t1 > t0):
        raise TrajectoryError(f"t_span must be finite with t1 > t0, got {t_span}")
    if trajectory.n != model.nv:
        raise TrajectoryError(f"the reference has {trajectory.n} joints, the robot {model.nv}")
    times = np.linspace(t0, t1, int(samples))
    Q = np.array([trajectory.evaluate(float(t)) for t in times])  # (N, 3, n)
    q, qd, qdd = Q[:, 0], Q[:, 1], Q[:, 2]
    names = model.joint_names
    q_units, u_units = joint_units(model.joint_kinds)
    problems: list[ReferenceProblem] = []

    def first(kind: str, values: np.ndarray, lim: np.ndarray, units: tuple[str, ...]) -> None:
        over = np.abs(values) > lim * (1 + 1e-9)
        for i in np.flatnonzero(over.any(axis=0)):
            k = int(np.argmax(over[:, i]))
            problems.append(
                ReferenceProblem(
                    kind, names[i], float(times[k]), float(values[k, i]), float(lim[i]), units[i]
                )
            )

    lo, hi = model.position_limits
    outside = (q < lo - 1e-12) | (q > hi + 1e-12)
    for i in np.flatnonzero(outside.any(axis=0)):
        k = int(np.argmax(outside[:, i]))
        limit = lo[i] if q[k, i] < lo[i] else hi[i]
        problems.append(
            ReferenceProblem(
                "position", names[i], float(times[k]), float(q[k, i]), float(limit), q_units[i]
            )
        )
    v_lim = _limits(model, "velocity_limits", velocity_limits)
    if v_lim is not None:
        first("velocity", qd, v_lim, tuple(f"{u}/s" for u in q_units))
    u_d = nominal_input(model, trajectory, times)
    u_lim = _limits(model, "effort_limits", torque_limits)
    if u_lim is not None:
        first("torque", u_d, u_lim, u_units)
    f_c = fastest_content(qdd, times[1] - times[0])
    h_max = np.inf if f_c == 0 else 1.0 / (SAMPLES_PER_PERIOD * f_c)
    if sample_period is not None and sample_period > h_max:
        problems.append(ReferenceProblem("sample period", "", t0, float(sample_period), h_max))
    problems.sort(key=lambda p: p.t)
    return ReferenceCheck(
        problems,
        np.abs(qd).max(axis=0),
        np.abs(u_d).max(axis=0),
        f_c,
        h_max,
    )
