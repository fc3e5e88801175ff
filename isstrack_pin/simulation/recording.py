"""The recording of a simulated run: the controller's outputs and the storage functions W, H_o,
H̃_e (21), (33), (40) at every output sample, computed in batches.

The samples are states the solver interpolated, so each needs the model terms once: for a
model with the one-call geometry (a kinematic tree of at most 16 joints) one kernel call per
block (:meth:`~isstrack_pin.geometry.tree_geometry.TreeGeometry.stacked_terms`), else the
Pinocchio calls one sample at a time, reusing the controller's cached geometry when a sample
sits at a configuration it has already evaluated; everything after them (one batched
eigendecomposition, ∂T⁻¹/∂q, the control law) is done for blocks of samples at once by the
plain forms, vectorised: :func:`~isstrack_pin.geometry.momentum.stacked_geometry` and
:func:`~isstrack_pin.control.law.tracking_law`, the formulas the controller runs.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TypeGuard

import numpy as np

from .._validation import Vector
from ..control.feedforward import nominal_input
from ..control.interface import PositionFeedbackController
from ..control.iss_controller import ISSTrackingController
from ..geometry.linalg import matvec
from ..geometry.momentum import geometry_from_terms, momentum_factors, stacked_geometry
from ..geometry.tree_geometry import tree_geometry
from ..models.base import ModelTerms, RobotModel
from ..trajectories import Trajectory
from .result import SimulationResult

__all__ = ["record", "storage_functions"]

#: Samples per block: keeps the (block, n, n, n) arrays of ∂M/∂q and ∂T⁻¹/∂q near 16 MB.
_BLOCK_FLOATS = 2_000_000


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
        law, reference = controller.law, controller.trajectory
        one = tree_geometry(cmodel)  # the terms at all samples of a block in one call
        known = list(known_terms) if known_terms is not None else [None] * N
        for blk in _blocks(N, n):
            if one is not None:  # (the solver's known terms are this kernel's own numbers)
                g = geometry_from_terms(one.stacked_terms(q_m[blk]))
            else:
                g = stacked_geometry(
                    [k if k is not None else cmodel._terms(q)
                     for q, k in zip(q_m[blk], known[blk], strict=True)]
                )  # fmt: skip
            samples = [reference.evaluate(float(s)) for s in t[blk]]
            qd = tuple(np.array([smp[i] for smp in samples]) for i in range(3))
            out = law.plain(g, q_m[blk], x_c[blk], phi[blk], qd)
            for key in ("u", "u_o", "p_hat", "q_d"):
                rows[key][blk] = getattr(out, key)
            H_e[blk] = out.H_e
            if meas is None:  # T⁻¹ at the measured q is T⁻¹ at the plant's q
                rows["p"][blk] = matvec(g.T_inv, v[blk])  # p = T⁻¹(q)q̇ (10)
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
    traj: Trajectory | None,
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
            M = np.stack([model.mass_matrix(x) for x in q[blk]])
            p[blk] = matvec(momentum_factors(M)[4], qdot[blk])  # T⁻¹ = M^{1/2} (8)
    p_tilde = p_hat - p
    H_o = 0.5 * np.einsum("ij,ij->i", p_tilde, p_tilde)  # (21)
    u_d = nominal_input(model, traj, t) if traj is not None and N else np.full((N, n), np.nan)
    return {"p": p, "H_o": H_o, "W": H_o + H_e, "u_d": u_d}  # W: (40)


def _is_tracking(controller: PositionFeedbackController) -> TypeGuard[ISSTrackingController]:
    """The ISS controller itself (a subclass may change the law: it is recorded sample by
    sample through its own :meth:`evaluate`)."""
    return type(controller) is ISSTrackingController
