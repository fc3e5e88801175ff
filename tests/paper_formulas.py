"""The paper's formulas written out term by term, with no attention to speed: the independent
reference the library's plain forms are tested against (tests/test_law.py,
tests/test_recording.py).

Nothing here is shared with the library: M, ∂M/∂q, ∇V, G0, D0 come from the model's public
methods one by one, the Lyapunov equation (14) is solved in the eigenbasis of M with
``einsum``, S̄ is built column by column from its definition S̄(q, a)b = S(q, b)a (18), and
the law is (29), (32), (33), (39), (20) as printed, without the library's rearrangement.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PaperGeometry:
    """M, T = M^{-1/2}, T⁻¹, ∂T⁻¹/∂q (shape (n, n, n), ``[i]`` = ∂T⁻¹/∂qᵢ), ∇V, G0, D0 at q."""

    q: np.ndarray
    M: np.ndarray
    T: np.ndarray
    T_inv: np.ndarray
    dT_inv: np.ndarray
    grad_V: np.ndarray
    G0: np.ndarray
    D0: np.ndarray

    def A(self, p):
        """A(q, p) of (15): column i is (∂T⁻¹/∂qᵢ) p."""
        return np.einsum("iab,b->ai", self.dT_inv, p)

    def S(self, p):
        """S(q, p) = T [Aᵀ − A] T of (16)."""
        A = self.A(p)
        return self.T @ (A.T - A) @ self.T

    def S_bar(self, p):
        """S̄(q, p) of (18): S̄(q, a) b = S(q, b) a, column j is S(q, e_j) p."""
        n = len(p)
        return np.column_stack([self.S(e) @ p for e in np.eye(n)])


def paper_geometry(model, q) -> PaperGeometry:
    """The geometry of ``model`` at ``q`` from its public methods (one call per term)."""
    q = np.asarray(q, dtype=np.float64)
    M = model.mass_matrix(q)
    dM = model.mass_matrix_derivatives(q)
    lam, U = np.linalg.eigh(M)
    s = np.sqrt(lam)
    T = U @ np.diag(1.0 / s) @ U.T
    T_inv = U @ np.diag(s) @ U.T
    # (14): ∂M/∂qᵢ = X T⁻¹ + T⁻¹ X; in the eigenbasis X̃_ab = (Uᵀ ∂M U)_ab / (s_a + s_b)
    dM_eig = np.einsum("ak,iab,bl->ikl", U, dM, U, optimize=True)
    X_eig = dM_eig / (s[:, None] + s[None, :])
    dT_inv = np.einsum("ak,ikl,bl->iab", U, X_eig, U, optimize=True)
    return PaperGeometry(
        q=q,
        M=M,
        T=T,
        T_inv=T_inv,
        dT_inv=dT_inv,
        grad_V=model.potential_gradient(q),
        G0=model.input_matrix(q),
        D0=model.damping_matrix(q),
    )


def paper_flow_margin(g: PaperGeometry, p_hat, phi: float, kappa: float) -> float:
    """λ_min(φT − symm S̄(q, p̂)) − κ (20)."""
    Sb = g.S_bar(p_hat)
    return float(np.linalg.eigvalsh(phi * g.T - 0.5 * (Sb + Sb.T))[0]) - kappa


def paper_law(g: PaperGeometry, t_sample, x_p, phi, alpha, K_p, K_d) -> dict:
    """Feed-forward (29), KPES (32), ỹ_e, H̃_e (33), u_o (39) and the observer flow (20).

    ``t_sample`` is (q_d, q̇_d, q̈_d) at the instant. Returns a dict with the fields of
    :class:`~isstrack_pin.control.law.ControlOutput` (without the geometry).
    """
    qd, qd_dot, qd_ddot = t_sample
    q = g.q
    T, T_inv = g.T, g.T_inv
    D = T @ g.D0 @ T  # (12)
    G = T @ g.G0
    G_inv = np.linalg.inv(G)
    p_hat = x_p + phi * q  # (19)
    p_d = T_inv @ qd_dot  # (27)
    q_e = q - qd
    p_e = p_hat - p_d
    dpd_dq = g.A(qd_dot)
    S_hat = g.S(p_hat)
    z = K_p @ (q_e + alpha * p_e)
    v = alpha * (S_hat - D - K_d) @ z - T @ z - K_d @ p_e  # (32)
    force = (
        -(S_hat - D) @ p_d + T @ g.grad_V + dpd_dq @ (T @ p_hat) + T_inv @ qd_ddot + v
    )  # G(u + u_o), (29)
    grad_p = p_e + alpha * z
    y_e = -T @ (z + phi * grad_p - dpd_dq.T @ grad_p)  # (33)
    u_o = -G_inv @ y_e  # (39)
    u = G_inv @ force - u_o
    xp_dot = (S_hat - D - phi * T) @ p_hat - T @ g.grad_V + force  # (20)
    H_e = 0.5 * float(p_e @ p_e + (q_e + alpha * p_e) @ z)
    return {
        "u": u,
        "u_o": u_o,
        "xp_dot": xp_dot,
        "p_hat": p_hat,
        "p_d": p_d,
        "q_d": qd,
        "q_e": q_e,
        "p_e": p_e,
        "y_e": y_e,
        "H_e": H_e,
        "grad_p": grad_p,
        "qdot_hat": T @ p_hat,  # (11)
    }
