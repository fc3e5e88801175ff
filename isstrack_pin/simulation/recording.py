"""The recording of a simulated run: the controller's outputs and the storage functions W, H_o,
H̃_e (21), (33), (40) at every output sample, computed in batches.

The samples are states the solver interpolated, so each needs the model terms once (the
Pinocchio calls, one sample at a time, reusing the controller's cached geometry when a
sample sits at a configuration it has already evaluated); everything after them (one batched
eigendecomposition, ∂T⁻¹/∂q, the control law) is done for blocks of samples at once with the
formulas of :mod:`isstrack_pin.geometry.reference`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from .._validation import Vector
from ..control.feedforward import nominal_input
from ..control.interface import PositionFeedbackController
from ..models.base import ModelTerms, RobotModel
from .result import SimulationResult

__all__ = [
    "BatchGeometry",
    "batch_geometry",
    "batch_tracking_outputs",
    "record",
    "storage_functions",
]

#: Samples per block: keeps the (block, n, n, n) arrays of ∂M/∂q and ∂T⁻¹/∂q near 16 MB.
_BLOCK_FLOATS = 2_000_000


class BatchGeometry:
    """T, T⁻¹, ∂T⁻¹/∂q, ∇V, G0⁻¹, D0 at N configurations (leading axis N)."""

    def __init__(self, terms: Sequence[ModelTerms], with_derivatives: bool = True) -> None:
        M = np.stack([t.M for t in terms])
        lam, U = np.linalg.eigh(M)
        s = np.sqrt(lam)
        Ut = np.ascontiguousarray(U.swapaxes(-1, -2))
        U = np.ascontiguousarray(U)
        self.eigenvalues = lam
        self.T = (U / s[:, None, :]) @ Ut
        self.T_inv = (U * s[:, None, :]) @ Ut
        self.grad_V = np.stack([t.grad_V for t in terms])
        self.G0_inv = np.stack([t.G0_inv for t in terms])
        self.D0 = np.stack([t.D0 for t in terms])
        self.dT_inv = None
        if with_derivatives:
            dM = np.stack([t.dM for t in terms])  # (N, n, n, n)
            X = (Ut[:, None] @ dM @ U[:, None]) / (s[:, :, None] + s[:, None, :])[:, None]
            self.dT_inv = U[:, None] @ X @ Ut[:, None]  # (14) in each sample's eigenbasis


def batch_geometry(
    model: RobotModel,
    Q: np.ndarray,
    known: Sequence[ModelTerms | None] | None = None,
    with_derivatives: bool = True,
) -> BatchGeometry:
    """:class:`BatchGeometry` of ``model`` at the rows of ``Q`` (shape (N, n), validated).

    ``known[k]``, if not ``None``, holds terms already computed at ``Q[k]`` (no model call
    is made for that sample)."""
    known = known if known is not None else [None] * len(Q)
    terms = [t if t is not None else model._terms(q) for q, t in zip(Q, known, strict=True)]
    return BatchGeometry(terms, with_derivatives)


def _mv(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    return np.einsum("kab,kb->ka", A, x)


def batch_tracking_outputs(
    g: BatchGeometry,
    q: np.ndarray,
    x_p: np.ndarray,
    phi: np.ndarray,
    traj: tuple[np.ndarray, np.ndarray, np.ndarray],
    alpha: float,
    K_p: np.ndarray,
    K_d: np.ndarray,
) -> dict[str, np.ndarray]:
    """u, u_o, p̂, H̃_e of the ISS tracking law at N samples (the formulas (29), (32), (33),
    (39) as :func:`isstrack_pin.geometry.reference.reference_control` writes them), shapes (N,
    n)/(N,)."""
    qd, qd_dot, qd_ddot = traj
    T, T_inv, dT = g.T, g.T_inv, g.dT_inv
    D = T @ g.D0 @ T  # (12)
    G_inv = g.G0_inv @ T_inv
    p_hat = x_p + phi[:, None] * q  # (19)
    p_d = _mv(T_inv, qd_dot)
    q_e = q - qd
    p_e = p_hat - p_d
    dpd_dq = np.einsum("kiab,kb->kai", dT, qd_dot)  # A(q, q̇_d) (15)
    A_hat = np.einsum("kiab,kb->kai", dT, p_hat)
    S_hat = T @ (A_hat.swapaxes(-1, -2) - A_hat) @ T  # (16)
    SD = S_hat - D
    s = q_e + alpha * p_e
    z = s @ K_p.T
    v = alpha * (_mv(SD, z) - z @ K_d.T) - _mv(T, z) - p_e @ K_d.T  # (32)
    force = -_mv(SD, p_d) + _mv(T, g.grad_V) + _mv(dpd_dq, _mv(T, p_hat)) + _mv(T_inv, qd_ddot) + v
    grad_p = p_e + alpha * z
    y_e = -_mv(T, z + phi[:, None] * grad_p - np.einsum("kai,ka->ki", dpd_dq, grad_p))  # (33)
    u_o = -_mv(G_inv, y_e)  # (39)
    u = _mv(G_inv, force) - u_o  # (29)
    H_e = 0.5 * (np.einsum("ka,ka->k", p_e, p_e) + np.einsum("ka,ka->k", s, z))
    return {"u": u, "u_o": u_o, "p_hat": p_hat, "H_e": H_e, "q_d": qd, "T_inv": T_inv}


def _blocks(N: int, n: int) -> list[slice]:
    size = max(1, _BLOCK_FLOATS // max(1, 2 * n**3))
    return [slice(i, min(N, i + size)) for i in range(0, N, size)]


def record(
    controller: PositionFeedbackController,
    plant: RobotModel,
    t: np.ndarray,
    Y: np.ndarray,
    states: list[dict],
    jump_times: np.ndarray,
    meas: Callable[[float], Vector] | None,
    oracle: bool = False,
    known_terms: Sequence[ModelTerms | None] | None = None,
) -> SimulationResult:
    """The :class:`SimulationResult` of samples ``Y`` (shape (N, 2n + m), rows [q, q̇, x_c])
    at times ``t`` with the controller's discrete state ``states[k]`` at sample k.

    ``known_terms[k]`` are the controller model's terms at sample k's measured q when the
    simulator already computed them (samples at solver states), else ``None``."""
    n = plant.nv
    cmodel = getattr(controller, "model", plant)
    traj = getattr(controller, "trajectory", None)
    N = t.size
    q, v, x_c = Y[:, :n], Y[:, n : 2 * n], Y[:, 2 * n :]
    q_m = q if meas is None else q + np.array([meas(float(s)) for s in t]).reshape(N, n)
    phi = np.array([s.get("phi", np.nan) for s in states], dtype=np.float64).reshape(N)
    rows = {k: np.full((N, n), np.nan) for k in ("p", "u", "p_hat", "q_d")}
    rows["u_o"] = np.zeros((N, n))
    H_e = np.full(N, np.nan)
    if _is_tracking(controller) and N:
        gains = controller.gains
        known = list(known_terms) if known_terms is not None else [None] * N
        for blk in _blocks(N, n):
            g = batch_geometry(cmodel, q_m[blk], known[blk])
            samples = [traj.evaluate(float(s)) for s in t[blk]]
            qd = tuple(np.array([smp[i] for smp in samples]) for i in range(3))
            out = batch_tracking_outputs(
                g, q_m[blk], x_c[blk], phi[blk], qd, gains.alpha, gains.K_p, gains.K_d
            )
            for key in ("u", "u_o", "p_hat", "q_d"):
                rows[key][blk] = out[key]
            H_e[blk] = out["H_e"]
            if meas is None:  # T⁻¹ at the measured q is T⁻¹ at the plant's q
                rows["p"][blk] = _mv(out["T_inv"], v[blk])  # p = T⁻¹(q)q̇ (10)
    elif N:
        saved = controller.discrete_state()
        for k in range(N):
            controller.set_discrete_state(states[k])
            if oracle:
                controller.observe_true_velocity(v[k])
            diag = controller.diagnostics(float(t[k]), q_m[k], x_c[k])
            rows["u"][k] = (
                diag["u"] if "u" in diag else controller.evaluate(t[k], q_m[k], x_c[k])[0]
            )
            rows["p_hat"][k] = diag.get("p_hat", np.nan)
            rows["u_o"][k] = diag.get("u_o", 0.0)
            H_e[k] = diag.get("H_e", np.nan)
            if "q_d" in diag:
                rows["q_d"][k] = diag["q_d"]
            elif traj is not None:
                rows["q_d"][k] = traj.evaluate(float(t[k]))[0]
        controller.set_discrete_state(saved)
    known_p = rows["p"] if _is_tracking(controller) and meas is None else None
    st = storage_functions(cmodel, traj, t, q, v, rows["p_hat"], H_e, p=known_p)
    return SimulationResult(
        t=t,
        q=q.copy(),
        q_d=rows["q_d"],
        p=st["p"],
        p_hat=rows["p_hat"],
        phi=phi,
        u=rows["u"],
        H_o=st["H_o"],
        H_e=H_e,
        W=st["W"],
        qdot=v.copy(),
        u_o=rows["u_o"],
        u_d=st["u_d"],
        jump_times=np.asarray(jump_times, dtype=np.float64),
        joint_names=tuple(plant.joint_names),
        meta={},
    )


def storage_functions(
    model: RobotModel,
    traj: object | None,
    t: np.ndarray,
    q: np.ndarray,
    qdot: np.ndarray,
    p_hat: np.ndarray,
    H_e: np.ndarray,
    p: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """The analysis rows of a run from the plant's true state, in ``model``'s coordinates.

    Args:
        model: the controller's model (its T⁻¹ = M^{1/2}, eq 8, and u_d).
        traj: the reference (a :class:`~isstrack_pin.trajectories.base.Trajectory`) or None.
        t: sample times, shape (N,) (s).
        q, qdot: the plant's configuration and true velocity, shape (N, n).
        p_hat: the controller's momentum estimate p̂, shape (N, n) (NaN where it has none).
        H_e: the controller's H̃_e (33), shape (N,) (NaN where it has none).
        p: the momentum when already computed (skips the mass matrices), shape (N, n).

    Returns:
        ``p`` = T⁻¹(q)q̇ (10), ``H_o`` = ½‖p̂ − p‖² (21), ``W`` = H_o + H̃_e (40) and ``u_d``,
        the nominal input (57) along the reference (NaN without one), shapes (N, n)/(N,).
    """
    N, n = q.shape
    if p is None:
        p = np.empty((N, n))
        for blk in _blocks(N, n):
            p[blk] = _mv(_T_inv(model, q[blk]), qdot[blk])
    p_tilde = p_hat - p
    H_o = 0.5 * np.einsum("ij,ij->i", p_tilde, p_tilde)  # (21)
    u_d = nominal_input(model, traj, t) if traj is not None and N else np.full((N, n), np.nan)
    return {"p": p, "H_o": H_o, "W": H_o + H_e, "u_d": u_d}  # W: (40)


def _is_tracking(controller: PositionFeedbackController) -> bool:
    from ..control.iss_controller import ISSTrackingController

    return type(controller) is ISSTrackingController


def _T_inv(model: RobotModel, Q: np.ndarray) -> np.ndarray:
    """M(q)^{1/2} at the rows of Q (mass matrices only, batched eigendecomposition)."""
    M = np.stack([model.mass_matrix(q) for q in Q])
    lam, U = np.linalg.eigh(M)
    return (U * np.sqrt(lam)[:, None, :]) @ U.swapaxes(-1, -2)
