"""A joint-space reference from a task-space path of one frame, through inverse kinematics on
Pinocchio's frame Jacobian.

With J(q) the frame's Jacobian (``LOCAL_WORLD_ALIGNED``: the origin's linear velocity and the
angular velocity, in world axes; the position rows only for a position path), J⁺ = Jᵀ(JJᵀ)⁻¹
and N = I − J⁺J the projector on its null space, q_d(t) solves the first-order
closed-loop inverse kinematics

    q̇_d = J⁺ (ẋ_d + K_e e) + N k_n (q_posture − q_d),        e = x_d − x(q_d),

from q_d(t0) = the IK solution at the path's start (Levenberg–Marquardt from ``q_start``,
then Newton). The first term is the issue's q̇_d = J⁺ẋ_d (e stays at the integration
tolerance; K_e removes the drift); the second moves a redundant arm towards its posture
inside the null space, so it does not disturb the task. q̈_d is the exact time derivative of
that right-hand side,

    q̈_d = d/dt[J⁺] w + J⁺ ẇ + Ṅ z + N ż,

with w = ẋ_d + K_e e, z = k_n (q_posture − q_d), d/dt J⁺ = N J̇ᵀ(JJᵀ)⁻¹ − J⁺J̇J⁺ and
Ṅ = −(d/dt[J⁺] J + J⁺J̇), J̇ from Pinocchio's ``getFrameJacobianTimeVariation``. Its task part
is J q̈_d = ẍ_d + K_e ė − J̇ q̇_d (the issue's J⁺(ẍ_d − J̇q̇_d) when e = 0), so q_d, q̇_d and
q̈_d are consistent with each other and with the path.

The ODE is solved once, on ``t_span``, by scipy's DOP853 at tight tolerances; ``evaluate``
reads q_d from its dense output (IK residual 2e-14 m on the Panda circle of the tests) and
computes q̇_d and q̈_d from the formulas above at that q_d. Terminal events stop the solve
where the smallest singular value σ_min of J falls below ``min_singular_value`` or q_d
reaches a joint limit, and an event on dσ_min/dt = 0 finds a dip under the threshold that
lies between two solver steps: a :class:`TrajectoryError` names the time and the cause (a
singular configuration, the edge of the reachable workspace, or the joint), and a solve that
stops short of ``t_span`` is never extrapolated. The solution is continuous by construction:
it never jumps between IK branches. (The orientation rows of ė use ω_d − ω, the first-order
derivative of log₃(R_dRᵀ); with e at the tolerance the difference is below rounding.)

Why not pink (``pin-pink``): pink solves one QP per control period for a joint velocity, with
joint limits as inequality constraints. Its output is a discretely integrated q with no q̈,
and the active set switching makes q̇ non-smooth; the controller's feed-forward (29) needs a
C² q_d with exact q̇_d and q̈_d. The closed form above gives them from the same Jacobian.
Why not damped least squares along the path: damping trades task error for smoothness near a
singularity, and the done-when asks for an IK residual below 1e-9 m; the path is refused
there instead (damping is used only to find the starting configuration).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike
from scipy.integrate import solve_ivp

from .._validation import Matrix, Vector
from ..exceptions import TrajectoryError
from ..models.base import RobotModel
from .base import Trajectory, TrajectorySample
from .paths import PathSample, TaskPath

__all__ = ["TaskSpaceTrajectory", "solve_ik"]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def _pinocchio(model: RobotModel) -> tuple[Any, Any]:
    pm = getattr(model, "model", None)
    if not isinstance(pm, pin.Model):
        raise TrajectoryError(
            "a task-space trajectory needs a robot loaded by load_robot (a Pinocchio model); "
            f"got {type(model).__name__}"
        )
    return pm, pm.createData()


class _Kinematics:
    """The frame's pose, Jacobian and Jacobian time variation from Pinocchio."""

    def __init__(self, model: RobotModel, frame: str, orientation: bool) -> None:
        self.model, self.data = _pinocchio(model)
        if not self.model.existFrame(frame):
            names = ", ".join(f.name for f in self.model.frames)
            raise TrajectoryError(f"no frame named {frame!r}; frames are: {names}")
        self.fid = self.model.getFrameId(frame)
        self.rows = slice(0, 6 if orientation else 3)
        self.orientation = orientation

    def jacobian(self, q: Vector) -> tuple[pin.SE3, Matrix]:
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        J = pin.getFrameJacobian(self.model, self.data, self.fid, _LWA)[self.rows]
        return self.data.oMf[self.fid], np.array(J)

    def jacobian_rate(self, q: Vector, v: Vector) -> Matrix:
        pin.computeJointJacobiansTimeVariation(self.model, self.data, q, v)
        return np.array(
            pin.getFrameJacobianTimeVariation(self.model, self.data, self.fid, _LWA)[self.rows]
        )

    def error(self, oMf: pin.SE3, x: PathSample) -> Vector:
        """e = x_d − x(q): position, and log₃(R_d Rᵀ) (world) for a pose."""
        e = x.position - oMf.translation
        if not self.orientation:
            return np.asarray(e)
        assert x.rotation is not None
        return np.concatenate([e, pin.log3(x.rotation @ oMf.rotation.T)])


def _task_rates(x: PathSample, orientation: bool) -> tuple[Vector, Vector]:
    if not orientation:
        return x.velocity, x.acceleration
    assert x.angular_velocity is not None and x.angular_acceleration is not None
    return (
        np.concatenate([x.velocity, x.angular_velocity]),
        np.concatenate([x.acceleration, x.angular_acceleration]),
    )


def solve_ik(
    model: RobotModel,
    frame: str,
    target: PathSample,
    q_start: ArrayLike,
    tol: float = 1e-12,
    max_iterations: int = 300,
) -> Vector:
    """q with the frame at ``target`` (position, or pose if it has a rotation), found from
    ``q_start`` by Levenberg–Marquardt steps Jᵀ(JJᵀ + λI)⁻¹e (λ = ‖e‖², bounded) and finished
    by Newton steps; joint limits are respected by clipping.

    Raises:
        TrajectoryError: no configuration within ``tol`` (m, rad) was found: the target is
            out of reach (the message gives the remaining distance).
    """
    kin = _Kinematics(model, frame, target.rotation is not None)
    lo, hi = model.position_limits
    q = np.clip(np.array(q_start, dtype=np.float64), lo, hi)
    err = np.inf
    for _ in range(max_iterations):
        oMf, J = kin.jacobian(q)
        e = kin.error(oMf, target)
        err = float(np.linalg.norm(e))
        if err < tol:
            return q
        lam = min(err * err, 1e-2) if err > 1e-6 else 0.0
        A = J @ J.T + lam * np.eye(J.shape[0])
        q = np.clip(q + J.T @ np.linalg.solve(A, e), lo, hi)
    raise TrajectoryError(
        f"the path start is out of reach of frame {frame!r}: the closest configuration found "
        f"is {err:.3g} away (m, rad)"
    )


class TaskSpaceTrajectory(Trajectory):
    """q_d(t) making ``frame`` follow ``path`` (inverse kinematics; see the module).

    Args:
        model: the robot (from :func:`~isstrack_pin.load_robot`), n = model.nv.
        frame: the frame's name (``model.model.frames``), e.g. ``"panda_hand"``.
        path: a :class:`~isstrack_pin.trajectories.paths.TaskPath` (position or pose).
        t_span: (t0, t1) in s: the IK is solved there, and only there (a time outside is a
            :class:`TrajectoryError`; give the run's span, a sampled loop reaches h/2 past it).
        q_start: where the starting IK search begins and, unless ``posture``, the null-space
            posture (default: the middle of the joint limits), shape (n,).
        posture: the configuration the null-space term moves towards, shape (n,).
        posture_gain: k_n in 1/s (0: none).
        error_gain: K_e in 1/s, the drift correction.
        min_singular_value: refuse the path where σ_min(J) falls below this (m/rad).
        rtol, atol: the ODE solver's tolerances.

    Raises:
        TrajectoryError: the start is out of reach, or the path meets a singularity or a joint
            limit (one line with the time and the cause).
    """

    def __init__(
        self,
        model: RobotModel,
        frame: str,
        path: TaskPath,
        t_span: tuple[float, float],
        q_start: ArrayLike | None = None,
        posture: ArrayLike | None = None,
        posture_gain: float = 1.0,
        error_gain: float = 20.0,
        min_singular_value: float = 1e-3,
        rtol: float = 1e-12,
        atol: float = 1e-12,
    ) -> None:
        if not isinstance(path, TaskPath):
            raise TrajectoryError(f"path must be a TaskPath, got {type(path).__name__}")
        t0, t1 = (float(x) for x in t_span)
        if not (np.isfinite(t0) and np.isfinite(t1) and t1 > t0):
            raise TrajectoryError(f"t_span must be finite with t1 > t0, got {t_span}")
        for name, gain in (("posture_gain", posture_gain), ("error_gain", error_gain)):
            if not (np.isfinite(gain) and gain >= 0):
                raise TrajectoryError(f"{name} must be a non-negative number, got {gain}")
        self.model, self.frame, self.path = model, frame, path
        self.n = int(model.nv)
        self.t_span = (t0, t1)
        self.orientation = bool(path.has_orientation)
        self._kin = _Kinematics(model, frame, self.orientation)
        seed = model.neutral() if q_start is None else model.check_configuration(q_start)
        self.posture = seed.copy() if posture is None else model.check_configuration(posture)
        self.k_n, self.K_e = float(posture_gain), float(error_gain)
        self.min_singular_value = float(min_singular_value)
        try:
            self.q_initial = solve_ik(model, frame, path.evaluate(t0), seed)
        except TrajectoryError as exc:
            raise TrajectoryError(f"{exc} (at the path's start, t = {t0:g} s)") from None
        self._solve(rtol, atol)

    # -- the closed-loop IK ODE ----------------------------------------------------------
    def _velocity(
        self, t: float, q: Vector
    ) -> tuple[Vector, Matrix, Matrix, Vector, Vector, PathSample]:
        """q̇_d = J⁺w + Nz and the pieces q̈_d needs (J, J⁺, w, z, the path sample)."""
        oMf, J = self._kin.jacobian(q)
        x = self.path.evaluate(t)
        xd, _ = _task_rates(x, self.orientation)
        w = xd + self.K_e * self._kin.error(oMf, x)
        try:
            Jp = np.linalg.solve(J @ J.T, J).T  # J⁺ = Jᵀ(JJᵀ)⁻¹ (full row rank on the path)
        except np.linalg.LinAlgError:  # exactly singular (an event's root search lands there)
            Jp = np.linalg.pinv(J)
        z = self.k_n * (self.posture - q)
        v = Jp @ w + z - Jp @ (J @ z)  # N z = z − J⁺Jz
        return v, J, Jp, w, z, x

    def _solve(self, rtol: float, atol: float) -> None:
        t0, t1 = self.t_span
        lo, hi = self.model.position_limits
        kin, sigma = self._kin, self.min_singular_value

        def rhs(t: float, q: Vector) -> Vector:
            return self._velocity(t, q)[0]

        def singular(t: float, q: Vector) -> float:
            return float(np.linalg.svd(kin.jacobian(q)[1], compute_uv=False)[-1]) - sigma

        def sigma_rate(t: float, q: Vector) -> float:
            """dσ_min/dt = uᵀ J̇ w (u, w its singular vectors): zero where σ_min is least,
            which a step can jump over when σ_min only dips below the threshold."""
            v, J = self._velocity(t, q)[:2]
            U, _, Vt = np.linalg.svd(J)
            return float(U[:, -1] @ kin.jacobian_rate(q, v) @ Vt[J.shape[0] - 1])

        sigma_rate.direction = 1.0  # type: ignore[attr-defined]
        events: list[Any] = [singular]
        bounds: list[tuple[str, int, str]] = []  # (joint, index, "lower"/"upper")
        for i, name in enumerate(self.model.joint_names):
            for side, limit in (("lower", lo[i]), ("upper", hi[i])):
                if np.isfinite(limit):
                    sign = 1.0 if side == "lower" else -1.0
                    events.append(lambda t, q, i=i, c=limit, s=sign: s * (q[i] - c))
                    bounds.append((name, i, side))
        for ev in events:
            ev.terminal = True
            ev.direction = -1.0
        sv0 = singular(t0, self.q_initial) + sigma
        if sv0 < sigma:
            raise TrajectoryError(
                f"the path of frame {self.frame!r} starts at a singularity (t = {t0:g} s, "
                f"smallest singular value of its Jacobian {sv0:.2g} < {sigma:g})"
            )
        sol = solve_ivp(
            rhs,
            (t0, t1),
            self.q_initial,
            method="DOP853",
            rtol=rtol,
            atol=atol,
            dense_output=True,
            events=[*events, sigma_rate],
        )
        found: list[tuple[float, str]] = []  # (time, message) of every refusal
        for k, (te, ye) in enumerate(zip(sol.t_events, sol.y_events, strict=True)):
            if not len(te):
                continue
            if k == 0 or k == len(events):  # below the threshold, or a minimum of σ_min
                for t_k, q_k in zip(te, ye, strict=True):
                    sv = singular(t_k, q_k) + sigma
                    if k == 0 or sv < sigma:  # the threshold crossed, or dipped under
                        cause = self._singularity_cause(float(t_k), q_k)
                        found.append(
                            (
                                float(t_k),
                                f"the path of frame {self.frame!r} reaches {cause} at "
                                f"t = {t_k:.3f} s (smallest singular value of its Jacobian "
                                f"{sv:.2g}, the threshold {sigma:g})",
                            )
                        )
                        break
            else:
                name, _, side = bounds[k - 1]
                found.append(
                    (
                        float(te[0]),
                        f"the path of frame {self.frame!r} takes joint {name!r} to its {side} "
                        f"limit at t = {te[0]:.3f} s",
                    )
                )
        if found:
            raise TrajectoryError(min(found)[1])
        if not sol.success or sol.t[-1] < t1:  # never a q_d extrapolated past a stop
            raise TrajectoryError(
                f"the inverse kinematics of frame {self.frame!r} stopped at t = "
                f"{sol.t[-1]:.3f} s: {sol.message}"
            )
        self._sol = sol.sol

    def _singularity_cause(self, t: float, q: Vector) -> str:
        """'the edge of the reachable workspace' if the path a little later cannot be reached
        (damped least squares from q), else 'a singular configuration'."""
        ahead = self.path.evaluate(t + 0.02 * (self.t_span[1] - self.t_span[0]))
        try:
            solve_ik(self.model, self.frame, ahead, q, tol=1e-6, max_iterations=200)
        except TrajectoryError:
            return "the edge of the reachable workspace (out of reach)"
        return "a singular configuration"

    # -- evaluation ----------------------------------------------------------------------
    def evaluate(self, t: float) -> TrajectorySample:
        t0, t1 = self.t_span
        if not (t0 <= t <= t1):
            raise TrajectoryError(
                f"t = {t:g} s is outside the span [{t0:g}, {t1:g}] s the inverse kinematics "
                "was solved on (give t_span)"
            )
        q = np.asarray(self._sol(t), dtype=np.float64)
        v, J, Jp, w, z, x = self._velocity(t, q)
        Jdot = self._kin.jacobian_rate(q, v)
        xd, xdd = _task_rates(x, self.orientation)
        e_dot = xd - J @ v  # ė = ẋ_d − J q̇_d (exact for the position rows)
        w_dot = xdd + self.K_e * e_dot
        A_inv = np.linalg.inv(J @ J.T)
        Jp_dot = Jdot.T @ A_inv - Jp @ (J @ (Jdot.T @ A_inv)) - Jp @ Jdot @ Jp
        N_dot = -(Jp_dot @ J + Jp @ Jdot)
        z_dot = -self.k_n * v
        a = Jp_dot @ w + Jp @ w_dot + N_dot @ z + z_dot - Jp @ (J @ z_dot)
        return q, v, a

    def task_error(self, q: ArrayLike, t: float) -> Vector:
        """x_d(t) − x(q): the frame's position error (m), and orientation error log₃(R_dRᵀ)
        (rad) for a pose path; shape (3,) or (6,)."""
        oMf, _ = self._kin.jacobian(self.model.check_configuration(q))
        return self._kin.error(oMf, self.path.evaluate(t))
