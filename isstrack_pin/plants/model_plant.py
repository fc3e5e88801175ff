"""A :class:`Plant` integrating a library :class:`RobotModel` (Pinocchio's ABA for URDF robots)
between control samples, with a choice of integrator.

``"rk4"`` (the default) is the accurate reference: classical Runge–Kutta with ``substeps``
steps per period. ``"dop853"`` calls scipy's adaptive DOP853 per period (slowest, tolerances
``rtol``/``atol``). ``"semi-implicit-euler"`` (v ← v + h q̈, then q ← q + h v) is the
first-order scheme MuJoCo's Euler and PyBullet use, and ``"euler"`` the explicit one: use them
to check that a sampled controller survives a first-order plant.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from scipy.integrate import solve_ivp

from .._validation import Vector, as_positive
from ..exceptions import ConfigurationError, SimulationError
from ..models.base import RobotModel
from .base import Plant

__all__ = ["INTEGRATORS", "ModelPlant"]

INTEGRATORS = ("rk4", "dop853", "semi-implicit-euler", "euler")


class ModelPlant(Plant):
    """The model's own dynamics (1) as a plant.

    Args:
        model: the simulated robot (e.g. from :func:`~isstrack_pin.load_robot`; it may differ
            from the controller's model, for model error).
        integrator: one of :data:`INTEGRATORS`.
        substeps: integrator steps per control period (fixed-step integrators).
        rtol, atol: tolerances of ``"dop853"``.
    """

    integrators = INTEGRATORS

    def __init__(
        self,
        model: RobotModel,
        integrator: str = "rk4",
        substeps: int = 4,
        rtol: float = 1e-10,
        atol: float = 1e-12,
    ) -> None:
        if integrator not in INTEGRATORS:
            raise ConfigurationError(
                f"unknown integrator {integrator!r}; choose one of {', '.join(INTEGRATORS)}"
            )
        self._bind(model, substeps)
        self.integrator = integrator
        # real-axis limits on the damping mode: Euler and semi-implicit Euler (damping
        # explicit in v) 2, classical RK4 2.785; dop853 is adaptive
        self.damping_limit = {"rk4": 2.785, "euler": 2.0, "semi-implicit-euler": 2.0}.get(
            integrator
        )
        self.rtol = as_positive(rtol, "rtol")
        self.atol = as_positive(atol, "atol")
        self._q: Vector = np.zeros(self.nv)
        self._v: Vector = np.zeros(self.nv)
        self._aba = self._direct_aba(model)

    @staticmethod
    def _direct_aba(model: RobotModel):
        """For a Pinocchio robot: ABA on the plant's own ``pin.Data`` with its constant D0,
        skipping the public API's argument checks (the plant calls it 4 × substeps a period)."""
        from ..models.pinocchio_model import PinocchioModel

        if not isinstance(model, PinocchioModel):
            return None
        import pinocchio as pin

        pmodel, data = model.model, model.model.createData()
        D0 = model.damping_matrix(np.zeros(model.nv))
        return lambda q, v, f: pin.aba(pmodel, data, q, v, f - D0 @ v)

    def reset(self, q: ArrayLike, v: ArrayLike) -> None:
        q, v = self._checked_state(q, v)
        self._q, self._v = q.copy(), v.copy()

    @property
    def q(self) -> Vector:
        return self._q.copy()

    @property
    def v(self) -> Vector:
        return self._v.copy()

    def acceleration(self, q: Vector, v: Vector, force: Vector) -> Vector:
        """q̈ for the held generalised force G0u − δ plus the damping −D0(q)q̇."""
        if self._aba is not None:
            return self._aba(q, v, force)
        return self.model.forward_dynamics(q, v, force - self.model.damping_matrix(q) @ v)

    def step(self, u: ArrayLike, dt: float, disturbance: ArrayLike | None = None) -> None:
        dt, force = self._held_force(self._q, u, dt, disturbance)
        cause: ConfigurationError | None = None
        try:
            if self.integrator == "dop853":
                self._q, self._v = self._dop853(force, dt)
            else:
                q, v, h = self._q, self._v, dt / self.substeps
                self._check_damping_step(q, h)
                advance = {"rk4": self._rk4, "semi-implicit-euler": self._symplectic}.get(
                    self.integrator, self._euler
                )
                for _ in range(self.substeps):
                    q, v = advance(q, v, force, h)
                self._q, self._v = q, v
        except ConfigurationError as exc:  # a non-finite intermediate stage
            self._q = np.full(self.nv, np.nan)
            cause = exc
        if not (np.all(np.isfinite(self._q)) and np.all(np.isfinite(self._v))):
            raise SimulationError(
                f"the plant state became non-finite ({self.integrator}, dt = {dt:g} s): "
                "the closed loop diverged"
            ) from cause

    def _rk4(self, q: Vector, v: Vector, f: Vector, h: float) -> tuple[Vector, Vector]:
        a1 = self.acceleration(q, v, f)
        q2, v2 = q + 0.5 * h * v, v + 0.5 * h * a1
        a2 = self.acceleration(q2, v2, f)
        q3, v3 = q + 0.5 * h * v2, v + 0.5 * h * a2
        a3 = self.acceleration(q3, v3, f)
        q4, v4 = q + h * v3, v + h * a3
        a4 = self.acceleration(q4, v4, f)
        return (
            q + h / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4),
            v + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4),
        )

    def _symplectic(self, q: Vector, v: Vector, f: Vector, h: float) -> tuple[Vector, Vector]:
        v = v + h * self.acceleration(q, v, f)
        return q + h * v, v

    def _euler(self, q: Vector, v: Vector, f: Vector, h: float) -> tuple[Vector, Vector]:
        return q + h * v, v + h * self.acceleration(q, v, f)

    def _dop853(self, f: Vector, dt: float) -> tuple[Vector, Vector]:
        n = self.nv

        def rhs(_t: float, y: Vector) -> Vector:
            return np.concatenate([y[n:], self.acceleration(y[:n], y[n:], f)])

        sol = solve_ivp(
            rhs,
            (0.0, dt),
            np.concatenate([self._q, self._v]),
            "DOP853",
            rtol=self.rtol,
            atol=self.atol,
        )
        if sol.status != 0:
            raise SimulationError(f"the plant integrator failed: {sol.message}")
        return sol.y[:n, -1].copy(), sol.y[n:, -1].copy()
