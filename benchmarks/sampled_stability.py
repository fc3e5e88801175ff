"""The spectral radius of one period of the sampled loop on a linear 1-DOF model, Heun's
scheme against the exponential one (isstrack_pin.control.exponential), across the observer
stiffness z = hφλ_max(T) and the damping h·λ_max(D):

    python benchmarks/sampled_stability.py

The model is a slider of mass m (T = m^{-1/2}), no gravity, q_d = 0, the plant integrated
exactly over the hold (zero-order hold, its damping D0 included); the controller is the
library's law (29), (32), (33), (39) written out for n = 1, with the two schemes' observer
update and held torque. A radius below 1 is a stable loop. It is the model behind the
thresholds quoted in isstrack_pin/control/stiffness.py and control/exponential.py.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm

M_SLIDER, H = 0.01, 0.01
TAU = 1 / np.sqrt(M_SLIDER)


def r_fast(z: float) -> float:
    w = np.sqrt(3) / 2
    return float(np.exp(-z / 2) * (np.cos(w * z) - np.sin(w * z) / np.sqrt(3)))


def radius(phi, K, Kd, a, D0, scheme):
    c, dT = phi * TAU, D0 / M_SLIDER  # φT and D = T D0 T

    def law(q, x):  # u, ẋ_p, ∇_{p_e}H̃_e, ỹ_e, p̂
        p = x + phi * q
        z = K * (q + a * p)
        g = p + a * z
        common = -dT * g - TAU * z - Kd * g
        y_e = TAU * (-z - phi * g)
        return (common + dT * p + y_e) / TAU, common - phi * TAU * p, g, y_e, p

    Ap = np.array([[0.0, 1.0], [0.0, -D0 / M_SLIDER]])
    E = expm(np.block([[Ap, np.array([[0.0], [1 / M_SLIDER]])], [np.zeros((1, 3))]]) * H)
    Ad, Bd = E[:2, :2], E[:2, 2]
    L, Phi = c + dT, (1 - r_fast(H * c)) / H

    def flow(q, x, u_held, F_held):
        u, xd, g, y_e, p = law(q, x)
        if scheme == "heun":  # the held u, u_o live
            return xd + TAU * (u_held - u)
        return -(c + dT) * p + TAU * u_held - (y_e + c * g) + F_held

    def period(s):
        q, v, x, u_held, F_held = s
        q1, v1 = Ad @ [q, v] + Bd * u_held
        f1 = flow(q, x, u_held, F_held)
        if scheme == "heun":
            x1 = x + 0.5 * H * (f1 + flow(q1, x + H * f1, u_held, F_held))
        else:  # ETD2RK with L = φT + D
            z = H * L
            e, p1, p2 = np.exp(-z), (1 - np.exp(-z)) / z, (z - 1 + np.exp(-z)) / z**2
            n1 = f1 + L * x
            xa = e * x + H * p1 * n1
            x1 = xa + H * p2 * (flow(q1, xa, u_held, F_held) + L * xa - n1)
        _, xd0, g0, _, p = law(q1, x1)
        tm = 0.5 * H
        xm = x1 + tm * xd0
        if scheme != "heun":  # the damping part of dp̂/dt by implicit Euler over τ
            xm += tm * dT * g0 - tm * dT * g0 / (1 + tm * dT)
        u, _, gm, _, _ = law(q1 + tm * TAU * p, xm)
        if scheme != "heun":
            u += (c - Phi) * gm / TAU
        return np.array([q1, v1, x1, u, Phi * gm])

    A = np.column_stack([period(e) for e in np.eye(5)])
    return max(abs(np.linalg.eigvals(A)))


if __name__ == "__main__":
    zs = [0.005, 0.1, 1, 2, 3, 10, 100, 1e3, 1e5]
    print("z = h φ λ_max(T):", "  ".join(f"{z:>7g}" for z in zs))
    for gains in [(6.0, 1.0, 0.1, 0.0), (6.0, 10.0, 0.1, 0.0), (6.0, 1.0, 0.1, 0.5),
                  (6.0, 1.0, 0.1, 5.0), (6.0, 1.0, 0.1, 50.0), (40.0, 1.0, 0.3, 0.0)]:  # fmt: skip
        K, Kd, a, D0 = gains
        print(f"K_p={K:g} K_d={Kd:g} α={a:g} h·λ(D)={H * D0 / M_SLIDER:g}")
        for scheme in ("heun", "exponential"):
            rs = [radius(z / (H * TAU), K, Kd, a, D0, scheme) for z in zs]
            print(f"  {scheme:12s}", "  ".join(f"{r:7.3g}" for r in rs))
