"""A picklable description of one closed-loop scenario, simulated for given gains.

A :class:`SweepScenario` is what a sweep or a tuning run sends to its workers: the robot, the
reference, the disturbance and the solver settings, but not the gains. ``"paper"`` is the
2-link arm of section 5 (:func:`isstrack_pin.studies.paper.run_paper`); any other robot name or URDF
path gets the reference ``isstrack run`` tracks by default: per-joint sinusoids of 0.3 rad at
0.25 Hz about the neutral configuration (phases spread over [0, π]), starting 0.1 rad off
q_d(0) at rest (p0(0) = 0), p̂(0) = 0.

The closed loop is the proposed ISS controller (``controller="iss"``, the default) or one of
the comparison study's controllers (:func:`sweep_controllers`: ``"iss"`` and the names of
:mod:`isstrack_pin.control.registry`), built by
:func:`isstrack_pin.studies.comparison.build_controller` with the tuning that study gives them: on
``"paper"`` the paper's baseline gains (section 5.4), on robots the baselines'
inertia-scaled defaults. Only ``"iss"`` uses the gains κ, α, K_p, K_d it is given; every
other controller runs with its tuning from the study (``"iss-tuning-1"``/``"iss-tuning-2"``
the two tunings of section 5.4, the baselines theirs) and ignores them.

Models are loaded once per process and thread (:func:`scenario_model`), so a worker pays
the URDF parsing once, not once per run.
"""

from __future__ import annotations

import os
import threading
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ...control.registry import controller_names
from ...exceptions import ConfigurationError
from ...models.base import RobotModel
from ...simulation.result import SimulationResult
from ...trajectories import SinusoidTrajectory
from ..comparison import ComparisonScenario, build_controller, simulate_continuous

__all__ = [
    "DEFAULT_CONTROLLER",
    "GAIN_NAMES",
    "SweepScenario",
    "check_controller",
    "gains_used",
    "scenario_model",
    "sine_reference",
    "sweep_controllers",
]

#: The gains a scenario is simulated for: κ (19), α, K_p = kp·I, K_d = kd·I (32).
GAIN_NAMES: tuple[str, ...] = ("kappa", "alpha", "kp", "kd")

#: The proposed controller with the given κ, α, K_p, K_d (what a scenario simulates unless
#: told otherwise).
DEFAULT_CONTROLLER = "iss"


def sweep_controllers() -> tuple[str, ...]:
    """The controllers a scenario can close the loop with: ``"iss"`` and the comparison
    study's (the registry's, in its order)."""
    return (DEFAULT_CONTROLLER, *controller_names())


#: Gains used where a sweep does not vary them: the paper's tuning 1 (sections 5.2-5.3) and
#: ``isstrack run``'s defaults (κ = 5) for other robots.
_PAPER_DEFAULTS = {"kappa": 1.0, "alpha": 0.1, "kp": 6.0, "kd": 10.0}
_ROBOT_DEFAULTS = {"kappa": 5.0, "alpha": 0.1, "kp": 6.0, "kd": 10.0}

_CACHE = threading.local()


def check_controller(name: object) -> str:
    """``name`` if it is one of :func:`sweep_controllers`, else a ConfigurationError listing
    them."""
    choices = sweep_controllers()
    if not isinstance(name, str) or name not in choices:
        raise ConfigurationError(f"unknown controller {name!r}; choose from {', '.join(choices)}")
    return name


def gains_used(controller: str) -> tuple[str, ...]:
    """The names of :data:`GAIN_NAMES` that ``controller`` uses: all for ``"iss"``, none for
    the comparison's controllers (they run with the study's tuning)."""
    return GAIN_NAMES if check_controller(controller) == DEFAULT_CONTROLLER else ()


@dataclass(frozen=True)
class SweepScenario:
    """Robot, reference, disturbance and solver settings of a run (everything but the gains).

    Args:
        robot: ``"paper"``, an example-robot-data name (``"panda"``, ``"ur5"``, ...) or a URDF
            path (made absolute, so that workers started elsewhere find it).
        disturbance: constant δ_{p0} of eq (1) (entering as −δ), one value for all joints or
            one per joint; ``None`` for none.
        t_end: final time in s.
        locked_joints, gravity: as for :func:`~isstrack_pin.models.load_robot` (robots only).
        amplitude, frequency, q0_offset: the sinusoidal reference in rad and Hz and the
            initial offset from q_d(0) in rad (robots only; the paper fixes its own).
        rtol, atol, method, sample_rate: passed to the simulator.
    """

    robot: str = "paper"
    disturbance: tuple[float, ...] | None = None
    t_end: float = 20.0
    locked_joints: tuple[str, ...] | None = None
    gravity: float | None = None
    amplitude: float = 0.3
    frequency: float = 0.25
    q0_offset: float = 0.1
    rtol: float = 1e-6
    atol: float = 1e-9
    method: str = "RK45"
    sample_rate: float = 100.0

    def __post_init__(self) -> None:
        robot = str(self.robot)
        if robot.endswith(".urdf") and Path(robot).is_file():
            robot = os.path.abspath(robot)
        object.__setattr__(self, "robot", robot)
        if self.disturbance is not None:
            d = tuple(float(x) for x in np.atleast_1d(np.asarray(self.disturbance, float)))
            if not d or not np.all(np.isfinite(d)):
                raise ConfigurationError(f"disturbance must be finite numbers, got {d!r}")
            object.__setattr__(self, "disturbance", d)
        if self.locked_joints is not None:
            object.__setattr__(self, "locked_joints", tuple(self.locked_joints))
        t_end = float(self.t_end)
        if not np.isfinite(t_end) or t_end <= 0:
            raise ConfigurationError(f"t_end must be a positive number, got {self.t_end!r}")
        object.__setattr__(self, "t_end", t_end)

    @property
    def is_paper(self) -> bool:
        return self.robot == "paper"

    def default_gains(self) -> dict[str, float]:
        """The gains used for those a sweep leaves fixed (keys :data:`GAIN_NAMES`)."""
        return dict(_PAPER_DEFAULTS if self.is_paper else _ROBOT_DEFAULTS)

    def describe(self) -> dict[str, Any]:
        """A JSON-able record of the scenario (written next to a sweep's CSV)."""
        d = asdict(self)
        d["disturbance"] = list(self.disturbance) if self.disturbance is not None else None
        d["locked_joints"] = list(self.locked_joints) if self.locked_joints is not None else None
        return d

    def disturbance_vector(self, n: int) -> np.ndarray:
        """δ as an (n,) vector: zeros, one value for all joints, or one per joint."""
        if self.disturbance is None:
            return np.zeros(n)
        if len(self.disturbance) == 1:
            return np.full(n, self.disturbance[0])
        if len(self.disturbance) != n:
            raise ConfigurationError(
                f"disturbance needs 1 or {n} values for {self.robot}, got {len(self.disturbance)}"
            )
        return np.array(self.disturbance)

    def simulate(
        self,
        kappa: float,
        alpha: float,
        kp: float,
        kd: float,
        *,
        progress: bool = False,
        controller: str = DEFAULT_CONTROLLER,
    ) -> SimulationResult:
        """Simulate the scenario with κ, α, K_p = kp·I, K_d = kd·I (eqs 19, 32).

        ``controller``: one of :func:`sweep_controllers`. A comparison controller ignores
        the gains (it runs with the study's tuning, :func:`gains_used`) and runs on the same
        plant, reference, initial state, disturbance, solver and output grid as ``"iss"``,
        except one whose registry entry asks for a fixed step (the sliding mode [19]),
        integrated by fixed-step RK4 at that step as in the study.
        """
        model = scenario_model(self)
        solver: dict[str, Any] = {
            "rtol": self.rtol,
            "atol": self.atol,
            "method": self.method,
            "sample_rate": self.sample_rate,
            "progress": progress,
        }
        if check_controller(controller) != DEFAULT_CONTROLLER:
            return self._simulate_comparison(controller, solver)
        if self.is_paper:
            from ..paper import run_paper

            return run_paper(
                kappa,
                self.disturbance_vector(2),
                t_end=self.t_end,
                model=model,
                gains={"alpha": alpha, "K_p": kp, "K_d": kd},
                **solver,
            )
        from ...control.iss_controller import ISSTrackingController
        from ...simulation.continuous import simulate

        n = model.nv
        traj = sine_reference(model, self.amplitude, self.frequency)
        ctrl = ISSTrackingController(model, traj, alpha=alpha, K_p=kp, K_d=kd, kappa=kappa)
        return simulate(
            ctrl,
            q0=traj.evaluate(0.0)[0] + self.q0_offset,
            p0=np.zeros(n),
            t_span=(0.0, self.t_end),
            disturbance=self.disturbance_vector(n),
            **solver,
        )

    def comparison_scenario(self) -> ComparisonScenario:
        """This scenario as a :class:`~isstrack_pin.studies.comparison.ComparisonScenario`
        (same model, reference, initial state and span; the paper's baseline gains on
        ``"paper"``)."""
        model = scenario_model(self)
        if self.is_paper:
            from ...trajectories import PaperTrajectory
            from ..paper import PAPER_P0, PAPER_Q0

            traj: Any = PaperTrajectory()
            q0, p0 = np.array(PAPER_Q0, dtype=float), np.array(PAPER_P0, dtype=float)
        else:
            traj = sine_reference(model, self.amplitude, self.frequency)
            q0, p0 = traj.evaluate(0.0)[0] + self.q0_offset, np.zeros(model.nv)
        return ComparisonScenario(
            name=self.robot,
            model=model,
            trajectory=traj,
            q0=q0,
            p0=p0,
            t0=0.0,
            t_end=self.t_end,
            paper_gains=self.is_paper,
        )

    def _simulate_comparison(self, name: str, solver: dict[str, Any]) -> SimulationResult:
        """One comparison controller, tuned by
        :func:`~isstrack_pin.studies.comparison.build_controller`."""
        cs = self.comparison_scenario()
        ctrl = build_controller(name, cs)
        common: dict[str, Any] = dict(
            q0=cs.q0,
            p0=cs.p0,
            t_span=(cs.t0, cs.t_end),
            disturbance=self.disturbance_vector(cs.model.nv),
            oracle_velocity=bool(ctrl.uses_true_velocity),
        )
        rest = {k: v for k, v in solver.items() if k != "sample_rate"}
        return simulate_continuous(
            name, ctrl, solver=rest, sample_rate=solver["sample_rate"], **common
        )


def sine_reference(
    model: RobotModel,
    amplitude: float = 0.3,
    frequency: float = 0.25,
    center: ArrayLike | None = None,
) -> SinusoidTrajectory:
    """``isstrack run``'s default reference: q_d,i(t) = c_i + A sin(2πft + φ_i) with the
    phases φ spread evenly over [0, π] and c the neutral configuration (A in rad, f in Hz)."""
    c = model.neutral() if center is None else center
    return SinusoidTrajectory(
        c, amplitude=amplitude, frequency=frequency, phase=np.linspace(0, np.pi, model.nv)
    )


def scenario_model(scenario: SweepScenario) -> RobotModel:
    """The scenario's robot model, loaded once per process and thread (models hold
    Pinocchio data buffers, so threads of one worker must not share them)."""
    cache = getattr(_CACHE, "models", None)
    if cache is None:
        cache = _CACHE.models = {}
    key = (scenario.robot, scenario.locked_joints, scenario.gravity)
    if key not in cache:
        if scenario.is_paper:
            from ..paper import paper_model

            cache[key] = paper_model("urdf")
        else:
            from ...models import load_robot

            cache[key] = load_robot(
                scenario.robot, locked_joints=scenario.locked_joints, gravity=scenario.gravity
            )
    return cache[key]
