"""The check of eq (2) every loader runs: M(q) uniformly positive definite, sampled at the zero
configuration and random ones inside the joint limits."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..exceptions import SingularMassMatrixError
from .base import RobotModel

__all__ = ["check_mass_matrix"]

#: An inertia tensor entry (kg·m²) at or below this counts as none (icub's neck: 2.4e-35).
_NO_INERTIA = 1e-12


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
            if _point_masses(model, weak):
                what = (
                    " (what they move are point masses: masses with zero inertia tensors). "
                    "Give those links an <inertial> with a non-zero inertia tensor"
                )
            else:
                what = ". Give their child links an <inertial>"
            raise SingularMassMatrixError(
                f"the mass matrix is singular (smallest eigenvalue {w[0]:.3g}, "
                f"condition number {w[-1] / max(w[0], 1e-300):.3g} > 1e10) "
                f"at q = {np.round(q, 3).tolist()}: joint(s) {', '.join(weak)} move no mass or "
                f"inertia{what} or lock them with locked_joints=(...)."
            )


def _point_masses(model: RobotModel, joints: list[str]) -> bool:
    """Whether everything the named joints move (their subtrees, in a Pinocchio model) has mass
    and no rotational inertia (every entry of its tensor ≤ ``_NO_INERTIA``): rotations about an
    axis through such masses move nothing."""
    pin_model: Any = getattr(model, "model", None)  # a pinocchio.Model, or none (closed forms)
    if not joints or not hasattr(pin_model, "subtrees"):
        return False
    bodies = {k for name in joints for k in pin_model.subtrees[pin_model.getJointId(name)]}
    inertias = [pin_model.inertias[k] for k in bodies]
    return any(body.mass > 0.0 for body in inertias) and all(
        float(np.abs(body.inertia).max()) <= _NO_INERTIA for body in inertias
    )
