"""What every closed-loop simulator checks at its boundary, once, as one object.

:func:`~isstrack_pin.simulation.continuous.simulate`,
:func:`~isstrack_pin.simulation.fixed_step.simulate_fixed_step` and
:func:`~isstrack_pin.simulation.sample_and_hold.simulate_sampled` take the same closed-loop
arguments — the controller, the plant's model, the initial state (q0, p0), the span, the
disturbance δ_{p0}(t) of eq (1) (entering as −δ), the measurement noise, the controller's
reset arguments, the velocity-oracle opt-in and the bound on observer jumps — and validate
them by :meth:`RunSetup.validate` into a :class:`RunSetup`. Their loops and recorders read
that object and trust it: nothing is checked again inside.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._validation import Vector, as_vector
from ..control.interface import PositionFeedbackController
from ..exceptions import ConfigurationError
from ..models.base import RobotModel
from ..trajectories import check_joint_limits

__all__ = ["RunSetup", "Signal", "as_signal", "check_continuous", "default_plant"]

#: A function of t (s) returning a vector of shape (n,), or such a constant.
Signal = Callable[[float], ArrayLike]


def as_signal(
    value: Signal | ArrayLike | None, n: int, name: str, t0: float
) -> Callable[[float], Vector] | None:
    """A function of t for a constant, a callable (its value checked once, at t0) or None;
    None also for a constant that is zero (nothing to add)."""
    if value is None:
        return None
    if callable(value):
        as_vector(value(t0), n, f"{name}(t)")  # the boundary check; the hot loop trusts it
        return lambda t: np.asarray(value(t), dtype=np.float64)
    const = as_vector(value, n, name)
    return (lambda t: const) if np.any(const) else None


def default_plant(controller: PositionFeedbackController, plant: Any) -> Any:
    """``plant``, or the controller's own model when it is None (a
    :class:`ConfigurationError` if the controller has none)."""
    plant = plant if plant is not None else getattr(controller, "model", None)
    if plant is None:
        raise ConfigurationError("pass plant=... : the controller has no model to simulate")
    return plant


def check_continuous(controller: PositionFeedbackController) -> None:
    """Refuse a controller whose torque limits act only in its sampled ``step()`` (the
    continuous-time simulators call the law itself, which has none)."""
    if getattr(controller, "torque_limits", None) is not None:
        raise ConfigurationError(
            "the controller's torque_limits act in its sampled step() only: simulate it with "
            "simulate_sampled (isstrack run --control-rate HZ), or set torque_limits=None"
        )


def _oracle(controller: PositionFeedbackController, oracle_velocity: bool) -> bool:
    """Whether to pass the true velocity: only to an oracle controller, only when asked."""
    wants = bool(getattr(controller, "uses_true_velocity", False))
    if wants and not oracle_velocity:
        raise ConfigurationError(
            f"{type(controller).__name__} uses the plant's true velocity: pass "
            "oracle_velocity=True to simulate it (as a yardstick, not a position-only controller)"
        )
    if oracle_velocity and not wants:
        raise ConfigurationError(
            f"oracle_velocity=True, but {type(controller).__name__} is a position-feedback "
            "controller and takes no velocity"
        )
    return wants


@dataclass(frozen=True)
class RunSetup:
    """The validated closed-loop arguments of one run.

    Attributes:
        controller: the position-feedback controller (it has the plant's n joints).
        plant_model: the model the plant integrates; q0 is one of its configurations.
        n: number of joints.
        q0: initial configuration, shape (n,).
        p0: initial canonical momentum p0(t0) = M(q0)q̇(t0), shape (n,).
        t0, t1: the span (s), finite, t1 > t0.
        disturbance: δ_{p0}(t) of eq (1) (entering as −δ), shape (n,); None for none.
        noise: the measurement noise n(t) added to q (continuous-time simulators), shape
            (n,); None for none.
        controller_init: keyword arguments of ``controller.reset`` (e.g. ``p_hat0``).
        oracle: whether the controller is given the plant's true velocity (the oracle).
        max_jumps: the bound on observer jumps (``TooManyJumpsError`` beyond it).
    """

    controller: PositionFeedbackController
    plant_model: RobotModel
    n: int
    q0: Vector
    p0: Vector
    t0: float
    t1: float
    disturbance: Callable[[float], Vector] | None
    noise: Callable[[float], Vector] | None
    controller_init: Mapping[str, Any] = field(default_factory=dict)
    oracle: bool = False
    max_jumps: int = 10_000

    @classmethod
    def validate(
        cls,
        controller: PositionFeedbackController,
        plant_model: RobotModel,
        *,
        q0: ArrayLike,
        p0: ArrayLike,
        t_span: tuple[float, float],
        disturbance: Signal | ArrayLike | None = None,
        noise: Signal | None = None,
        controller_init: Mapping[str, Any] | None = None,
        oracle_velocity: bool = False,
        max_jumps: int = 10_000,
        continuous: bool = False,
    ) -> RunSetup:
        """Check every argument (the only checks of the run): the controller has the
        plant's n joints, q0 is a configuration of ``plant_model``, p0 a finite (n,) vector,
        t_span = (t0, t_end) finite with t_end > t0 (s), ``max_jumps`` ≥ 0, the oracle opt-in
        matches the controller, a callable disturbance or noise gives an (n,) vector at t0;
        with ``continuous`` (the continuous-time simulators), no torque limits that act in
        the sampled step only.

        Raises:
            ConfigurationError: the first argument that fails.
        """
        n = plant_model.nv
        if controller.nv != n:
            raise ConfigurationError(f"the controller has {controller.nv} joints, the plant {n}")
        q0 = plant_model.check_configuration(q0, "q0")
        p0 = as_vector(p0, n, "p0")
        t0, t1 = float(t_span[0]), float(t_span[1])
        if not (np.isfinite(t0) and np.isfinite(t1) and t1 > t0):
            raise ConfigurationError(f"t_span must be finite with t_end > t0, got {t_span!r}")
        if continuous:
            check_continuous(controller)
        if int(max_jumps) < 0:
            raise ConfigurationError("max_jumps must be non-negative")
        oracle = _oracle(controller, oracle_velocity)
        return cls(
            controller=controller,
            plant_model=plant_model,
            n=n,
            q0=q0,
            p0=p0,
            t0=t0,
            t1=t1,
            disturbance=as_signal(disturbance, n, "disturbance", t0),
            noise=as_signal(noise, n, "noise", t0),
            controller_init=dict(controller_init or {}),
            oracle=oracle,
            max_jumps=int(max_jumps),
        )

    def warn_about_reference(self) -> None:
        """Warn (``TrajectoryLimitWarning``) where the controller's reference leaves the
        plant model's joint limits over [t0, t1], naming the joint and the time."""
        traj = getattr(self.controller, "trajectory", None)
        if traj is not None:
            check_joint_limits(traj, self.plant_model, self.t0, self.t1)
