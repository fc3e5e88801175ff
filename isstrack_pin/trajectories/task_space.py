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

Refuse or slow (``near_singularity``): by default the path keeps its own timing and is refused
as above. With ``"slow"`` the frame follows x_d(s(t)), the path time s slowed (ṡ ≤ 1) wherever
a joint velocity would exceed its limit, which is where the path passes near a singularity
(J⁺ large): x_d, ẋ_d = x_d' ṡ and ẍ_d = x_d'' ṡ² + x_d' s̈ enter the formulas above in place of
the path's own, with ṡ = g(q, s) and s̈ = ġ in closed form (:mod:`.slowing`), so q̇_d stays
within the limits and q̈_d is still the exact, continuous derivative of q̇_d. The ODE state is
then (q, s), solved until s reaches the end of the path: the trajectory ends later than the
path (``t_span`` (t0, t_e), ``path_span`` the path's), and :meth:`path_time` gives s, ṡ, s̈.
The refusals stay (σ_min below the threshold, a joint limit), told with the path time too,
and a path that would have to slow below ``PathSlowing.min_speed`` is refused where it stalls.

Why not pink (``pin-pink``): pink solves one QP per control period for a joint velocity, with
joint limits as inequality constraints. Its output is a discretely integrated q with no q̈,
and the active set switching makes q̇ non-smooth; the controller's feed-forward (29) needs a
C² q_d with exact q̇_d and q̈_d. The closed form above gives them from the same Jacobian.
Why not damped least squares along the path: damping trades task error for smoothness near a
singularity, and the done-when asks for an IK residual below 1e-9 m; the path is refused
there instead (damping is used only to find the starting configuration).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike
from scipy.integrate import solve_ivp

from .._validation import Matrix, Vector
from ..exceptions import TrajectoryError
from ..models.base import RobotModel, joint_units
from .base import Trajectory, TrajectorySample
from .paths import PathSample, TaskPath
from .slowing import PathSlowing, path_slowing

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


class _Point(NamedTuple):
    """The inverse kinematics' pieces at one state (see the module): the configuration q, the
    path time s and speed ṡ, q̇_d, J, J⁺, the path sample at s with its s-derivatives x_d'
    and x_d'' (stacked rows), K_e e, w = x_d' ṡ + K_e e, z = k_n (q_posture − q) and N z;
    with slowing also p = J⁺x_d', r = q̇_d − p ṡ and μ = 1/‖J⁺‖_F (else None, None, inf)."""

    q: Vector
    s: float
    sd: float
    v: Vector
    J: Matrix
    Jp: Matrix
    x: PathSample
    xs: Vector
    xss: Vector
    Ke_e: Vector
    w: Vector
    z: Vector
    Nz: Vector
    p: Vector | None
    r: Vector | None
    mu: float


class _Event(NamedTuple):
    """A root function of the solve and what a root means: ``refusal(t, y)`` gives the
    refusal's one line, or None where the root is no refusal."""

    function: Callable[[float, Vector], float]
    direction: float
    terminal: bool
    refusal: Callable[[float, Vector], str | None]


class TaskSpaceTrajectory(Trajectory):
    """q_d(t) making ``frame`` follow ``path`` (inverse kinematics; see the module).

    Args:
        model: the robot (from :func:`~isstrack_pin.load_robot`), n = model.nv.
        frame: the frame's name (``model.model.frames``), e.g. ``"panda_hand"``.
        path: a :class:`~isstrack_pin.trajectories.paths.TaskPath` (position or pose).
        t_span: (t0, t1) in s, the span of the path followed: the IK is solved there, and
            only there (a time outside is a :class:`TrajectoryError`; give the run's span, a
            sampled loop reaches h/2 past it). A slowed path ends later: the trajectory's
            span ``self.t_span`` is then (t0, t_e), t_e > t1 the time the path time s reaches
            t1; ``self.path_span`` keeps (t0, t1).
        q_start: where the starting IK search begins and, unless ``posture``, the null-space
            posture (default: the middle of the joint limits), shape (n,).
        posture: the configuration the null-space term moves towards, shape (n,).
        posture_gain: k_n in 1/s (0: none).
        error_gain: K_e in 1/s, the drift correction.
        min_singular_value: refuse the path where σ_min(J) falls below this (m/rad).
        near_singularity: ``"refuse"`` (default): the path keeps its own timing and is refused
            where σ_min(J) < ``min_singular_value``; ``"slow"``: it is slowed wherever a joint
            velocity would exceed the URDF's limit (near a singularity, where J⁺ is large;
            :mod:`.slowing`), refused below ``min_singular_value`` still and where it would
            nearly stop; or a :class:`~isstrack_pin.trajectories.slowing.PathSlowing` (other
            limits, slowing by the singular value too, the least speed).
        rtol, atol: the ODE solver's tolerances.

    Raises:
        TrajectoryError: the start is out of reach, or the path meets a singularity or a joint
            limit, or stalls when slowed (one line with the time and the cause).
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
        near_singularity: str | PathSlowing = "refuse",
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
        self.path_span = self.t_span = (t0, t1)
        self.orientation = bool(path.has_orientation)
        self._kin = _Kinematics(model, frame, self.orientation)
        seed = model.neutral() if q_start is None else model.check_configuration(q_start)
        self.posture = seed.copy() if posture is None else model.check_configuration(posture)
        self.k_n, self.K_e = float(posture_gain), float(error_gain)
        self.min_singular_value = float(min_singular_value)
        #: the slowing asked for (None: ``near_singularity="refuse"``)
        self.slowing = path_slowing(near_singularity)
        self._law = None if self.slowing is None else self.slowing.law(model, min_singular_value)
        #: slowed: (the least ṡ over the solver's steps, its time t in s); else None
        self.slowest: tuple[float, float] | None = None
        try:
            self.q_initial = solve_ik(model, frame, path.evaluate(t0), seed)
        except TrajectoryError as exc:
            raise TrajectoryError(f"{exc} (at the path's start, t = {t0:g} s)") from None
        self._nq = len(self.q_initial)
        self._solve(rtol, atol)

    # -- the closed-loop IK ODE ----------------------------------------------------------
    def _point(self, t: float, y: Vector) -> _Point:
        """The pieces at time t and ODE state y: q, or (q, s) with slowing."""
        law, kin = self._law, self._kin
        q, s = (y, t) if law is None else (y[: self._nq], float(y[self._nq]))
        oMf, J = kin.jacobian(q)
        x = self.path.evaluate(s)
        xs, xss = _task_rates(x, self.orientation)
        Ke_e = self.K_e * kin.error(oMf, x)
        try:
            Jp = np.linalg.solve(J @ J.T, J).T  # J⁺ = Jᵀ(JJᵀ)⁻¹ (full row rank on the path)
        except np.linalg.LinAlgError:  # exactly singular (an event's root search lands there)
            Jp = np.linalg.pinv(J)
        z = self.k_n * (self.posture - q)
        Nz = z - Jp @ (J @ z)  # N z = z − J⁺Jz
        if law is None:
            w = xs + Ke_e
            v = Jp @ w + Nz
            return _Point(q, s, 1.0, v, J, Jp, x, xs, xss, Ke_e, w, z, Nz, None, None, np.inf)
        p, r = Jp @ xs, Jp @ Ke_e + Nz
        mu = np.inf if law.singular_value is None else float(np.sum(Jp * Jp)) ** -0.5
        sd = law.speed(p, r, mu)
        w = xs * sd + Ke_e
        return _Point(q, s, sd, p * sd + r, J, Jp, x, xs, xss, Ke_e, w, z, Nz, p, r, mu)

    def _sigma_min(self, q: Vector) -> float:
        return float(np.linalg.svd(self._kin.jacobian(q)[1], compute_uv=False)[-1])

    def _path_time(self, t: float, y: Vector) -> float:
        return t if self._law is None else float(y[self._nq])

    def _where(self, t: float, y: Vector) -> str:
        """'t = … s', and with slowing the path time there."""
        where = f"t = {t:.3f} s"
        return where if self._law is None else f"{where} (path time {y[self._nq]:.3f} s)"

    def _singular(self, t: float, y: Vector, only_below: bool) -> str | None:
        """The refusal for σ_min at the threshold (None if ``only_below`` and it is above)."""
        q, sigma = y[: self._nq], self.min_singular_value
        sv = self._sigma_min(q)
        if only_below and sv >= sigma:
            return None
        cause = self._singularity_cause(self._path_time(t, y), q)
        return (
            f"the path of frame {self.frame!r} reaches {cause} at {self._where(t, y)} "
            f"(smallest singular value of its Jacobian {sv:.2g}, the threshold {sigma:g})"
        )

    def _stalled(self, t: float, y: Vector) -> str:
        """The refusal where a slowed path would need ṡ below the least speed."""
        law, pt = self._law, self._point(t, y)
        assert law is not None and pt.p is not None and pt.r is not None
        k = law.binding(pt.p, pt.r, pt.mu)
        if k >= 0:
            unit = joint_units(self.model.joint_kinds)[0][k]
            need = (
                f"keep joint {self.model.joint_names[k]!r} within its velocity limit "
                f"{law.v_max[k]:g} {unit}/s"
            )
        else:
            need = f"stay in proportion to its singular value below {law.singular_value:g}"
        near = ""
        if self._singularity_cause(pt.s, pt.q).startswith("the edge"):
            near = " near the edge of the reachable workspace (out of reach)"
        return (
            f"the path of frame {self.frame!r} stalls{near} at {self._where(t, y)}: it would "
            f"have to slow below {law.min_speed:g} of its speed to {need} (smallest singular "
            f"value of its Jacobian {self._sigma_min(pt.q):.2g})"
        )

    def _events(self) -> list[_Event]:
        t1, kin, nq, law = self.path_span[1], self._kin, self._nq, self._law

        def sigma_rate(t: float, y: Vector) -> float:
            """dσ_min/dt = uᵀ J̇ w (u, w its singular vectors): zero where σ_min is least,
            which a step can jump over when σ_min only dips below the threshold."""
            pt = self._point(t, y)
            U, _, Vt = np.linalg.svd(pt.J)
            return float(U[:, -1] @ kin.jacobian_rate(pt.q, pt.v) @ Vt[pt.J.shape[0] - 1])

        events = [
            _Event(
                lambda t, y: self._sigma_min(y[:nq]) - self.min_singular_value,
                -1.0,
                True,
                lambda t, y: self._singular(t, y, only_below=False),  # the threshold crossed
            )
        ]
        lo, hi = self.model.position_limits
        for i, name in enumerate(self.model.joint_names):
            for side, limit in (("lower", lo[i]), ("upper", hi[i])):
                if not np.isfinite(limit):
                    continue
                sign = 1.0 if side == "lower" else -1.0

                def margin(t: float, y: Vector, i: int = i, c: float = limit, s: float = sign):
                    return s * (y[i] - c)

                def reached(t: float, y: Vector, name: str = name, side: str = side) -> str:
                    return (
                        f"the path of frame {self.frame!r} takes joint {name!r} to its {side} "
                        f"limit at {self._where(t, y)}"
                    )

                events.append(_Event(margin, -1.0, True, reached))
        # a minimum of σ_min: a refusal if it dipped under the threshold between two steps
        events.append(
            _Event(sigma_rate, 1.0, False, lambda t, y: self._singular(t, y, only_below=True))
        )
        if law is not None:
            events.append(
                _Event(lambda t, y: self._point(t, y).sd - law.min_speed, -1.0, True, self._stalled)
            )
            events.append(_Event(lambda t, y: y[nq] - t1, 1.0, True, lambda t, y: None))
        return events

    def _solve(self, rtol: float, atol: float) -> None:
        t0, t1 = self.path_span
        law = self._law
        y0 = self.q_initial if law is None else np.append(self.q_initial, t0)

        def rhs(t: float, y: Vector) -> Vector:
            pt = self._point(t, y)
            return pt.v if law is None else np.append(pt.v, pt.sd)

        sv0 = self._sigma_min(self.q_initial)
        if sv0 < self.min_singular_value:
            raise TrajectoryError(
                f"the path of frame {self.frame!r} starts at a singularity (t = {t0:g} s, "
                f"smallest singular value of its Jacobian {sv0:.2g} < "
                f"{self.min_singular_value:g})"
            )
        if law is not None and self._point(t0, y0).sd < law.min_speed:
            raise TrajectoryError(self._stalled(t0, y0))
        events = self._events()
        functions = []
        for ev in events:
            fn = ev.function
            fn.direction, fn.terminal = ev.direction, ev.terminal  # type: ignore[attr-defined]
            functions.append(fn)
        # slowed: ṡ ≥ the least speed until a stall, so s reaches t1 by this time
        t_bound = t1 if law is None else t0 + 1.01 * (t1 - t0) / law.min_speed
        sol = solve_ivp(
            rhs,
            (t0, t_bound),
            y0,
            method="DOP853",
            rtol=rtol,
            atol=atol,
            dense_output=True,
            events=functions,
        )
        found: list[tuple[float, str]] = []  # (time, message) of every refusal
        for ev, te, ye in zip(events, sol.t_events, sol.y_events, strict=True):
            for t_k, y_k in zip(te, ye, strict=True):
                message = ev.refusal(float(t_k), y_k)
                if message is not None:
                    found.append((float(t_k), message))
                    break
        if found:
            raise TrajectoryError(min(found)[1])
        finished = sol.t[-1] >= t1 if law is None else len(sol.t_events[-1]) > 0
        if not sol.success or not finished:  # never a q_d extrapolated past a stop
            raise TrajectoryError(
                f"the inverse kinematics of frame {self.frame!r} stopped at t = "
                f"{sol.t[-1]:.3f} s: {sol.message}"
            )
        self._sol = sol.sol
        if law is not None:
            self.t_span = (t0, float(sol.t[-1]))
            speeds = [self._point(float(t), y).sd for t, y in zip(sol.t, sol.y.T, strict=True)]
            k = int(np.argmin(speeds))
            self.slowest = (float(speeds[k]), float(sol.t[k]))

    def _singularity_cause(self, s: float, q: Vector) -> str:
        """'the edge of the reachable workspace' if the path a little later (path time s plus
        2 % of its span) cannot be reached (damped least squares from q), else 'a singular
        configuration'."""
        ahead = self.path.evaluate(s + 0.02 * (self.path_span[1] - self.path_span[0]))
        try:
            solve_ik(self.model, self.frame, ahead, q, tol=1e-6, max_iterations=200)
        except TrajectoryError:
            return "the edge of the reachable workspace (out of reach)"
        return "a singular configuration"

    # -- evaluation ----------------------------------------------------------------------
    def _state(self, t: float) -> Vector:
        """The ODE state at t from the solver's dense output, only inside the solved span."""
        t0, t1 = self.t_span
        if not (t0 <= t <= t1):
            slowed = "" if self._law is None else " (the slowed path ends there)"
            raise TrajectoryError(
                f"t = {t:g} s is outside the span [{t0:g}, {t1:g}] s the inverse kinematics "
                f"was solved on{slowed} (give t_span)"
            )
        return np.asarray(self._sol(t), dtype=np.float64)

    def _evaluate(self, t: float) -> tuple[_Point, Vector, float]:
        """The pieces at t, q̈_d and s̈ (0 without slowing)."""
        pt = self._point(t, self._state(t))
        q, v, J, Jp, sd = pt.q, pt.v, pt.J, pt.Jp, pt.sd
        Jdot = self._kin.jacobian_rate(q, v)
        e_dot = pt.xs * sd - J @ v  # ė = ẋ_d − J q̇_d (exact for the position rows)
        A_inv = np.linalg.inv(J @ J.T)
        Jp_dot = Jdot.T @ A_inv - Jp @ (J @ (Jdot.T @ A_inv)) - Jp @ Jdot @ Jp
        N_dot = -(Jp_dot @ J + Jp @ Jdot)
        z_dot = -self.k_n * v
        Nz_dot = N_dot @ pt.z + z_dot - Jp @ (J @ z_dot)
        sdd = 0.0
        if self._law is not None:
            assert pt.p is not None and pt.r is not None
            p_dot = Jp_dot @ pt.xs + (Jp @ pt.xss) * sd  # d/dt J⁺x_d'(s)
            r_dot = Jp_dot @ pt.Ke_e + Jp @ (self.K_e * e_dot) + Nz_dot
            mu_dot = 0.0
            if self._law.singular_value is not None:
                A_dot = Jdot @ J.T + J @ Jdot.T
                mu_dot = 0.5 * pt.mu**3 * float(np.trace(A_inv @ A_dot @ A_inv))
            sdd = self._law.rate(sd, pt.p, pt.r, p_dot, r_dot, pt.mu, mu_dot)
        # ẍ_d = x_d'' ṡ² + x_d' s̈ (the path's own ẍ_d when ṡ = 1, s̈ = 0)
        w_dot = pt.xss * (sd * sd) + pt.xs * sdd + self.K_e * e_dot
        a = Jp_dot @ pt.w + Jp @ w_dot + Nz_dot
        return pt, a, sdd

    def evaluate(self, t: float) -> TrajectorySample:
        pt, a, _ = self._evaluate(t)
        return pt.q, pt.v, a

    def path_time(self, t: float) -> tuple[float, float, float]:
        """(s, ṡ, s̈) at t: the path time followed (s), its speed (1) and rate (1/s); (t, 1,
        0) without slowing."""
        pt, _, sdd = self._evaluate(t)
        return pt.s, pt.sd, sdd

    def task_error(self, q: ArrayLike, t: float) -> Vector:
        """x_d(s(t)) − x(q): the frame's position error (m), and orientation error
        log₃(R_dRᵀ) (rad) for a pose path; shape (3,) or (6,)."""
        s = self._path_time(t, self._state(t))
        oMf, _ = self._kin.jacobian(self.model.check_configuration(q))
        return self._kin.error(oMf, self.path.evaluate(s))
