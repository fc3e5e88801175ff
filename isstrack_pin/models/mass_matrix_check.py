"""The check of eq (2) every loader runs: M(q) uniformly positive definite, sampled at the zero
configuration and random ones inside the joint limits."""

from __future__ import annotations

import numpy as np

from ..exceptions import SingularMassMatrixError
from .base import RobotModel

__all__ = ["check_mass_matrix"]


def check_mass_matrix(model: RobotModel) -> None:
    """Reject models whose M(q) is singular (eq 2), e.g. a joint moving only massless links."""
    rng = np.random.default_rng(0)
    lo, hi = model.position_limits
    lo = np.where(np.isfinite(lo), lo, -np.pi)
    hi = np.where(np.isfinite(hi), hi, np.pi)
    samples = [np.zeros(model.nv)] + [rng.uniform(lo, hi) for _ in range(4)]
    for q in samples:
        M = model.mass_matrix(q)
        w, U = np.linalg.eigh(M)
        if not np.all(np.isfinite(w)) or w[0] <= 1e-10 * w[-1]:
            weak = [model.joint_names[i] for i in np.flatnonzero(np.abs(U[:, 0]) > 0.3)]
            raise SingularMassMatrixError(
                f"the mass matrix is singular (smallest eigenvalue {w[0]:.3g}, "
                f"condition number {w[-1] / max(w[0], 1e-300):.3g} > 1e10) "
                f"at q = {np.round(q, 3).tolist()}: joint(s) {', '.join(weak)} move no mass or "
                "inertia. Give their child links an <inertial> or lock them with "
                "locked_joints=(...)."
            )
