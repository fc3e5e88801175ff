"""Slowing a task-space path near a singularity: the speed law of
``TaskSpaceTrajectory(..., near_singularity="slow")``.

With slowing the frame follows its path x_d(s) along a path time s(t) instead of t, so
ẋ_d = x_d'(s) ṡ and ẍ_d = x_d''(s) ṡ² + x_d'(s) s̈ (the same for ω_d and ω̇_d), with
s(t0) = t0 and the speed

    ṡ = g(q, s) = (1 + Σ_i c_iᴾ + c_σᴾ)^(−1/P)  ∈ (0, 1],     P = 8,

a smooth maximum (a P-norm) of 1 and the ratios

    c_i = p_i / b_i,   p = J⁺ x_d'(s),   b_i = v_max,i − √(r_i² + ε_i²),
    c_σ = σ_slow / μ,  μ = 1/‖J⁺‖_F = (Σ_k σ_k⁻²)^(−1/2)  (≤ σ_min, only with ``singular_value``),

where q̇_d = p ṡ + r splits the joint velocity into the path's part p ṡ and the rest r (the
drift correction J⁺K_e e and the null-space posture term). Since g c_i < 1 by construction,
|p_i| g + |r_i| < v_max,i: every joint velocity stays strictly within its limit, exactly (no
lag), wherever the trajectory exists; the path runs at its own speed (g ≈ 1) while every c is
well below 1, and slows as much as the most loaded joint needs. ε_i = 1e-6 v_max,i makes |r_i|
smooth (and b_i conservative by that much). With ``singular_value`` σ_slow the path also slows
in proportion to μ where μ < σ_slow: the joint velocity then stays about what it is at
σ_slow. μ, a smooth lower bound of σ_min (σ_min/√m ≤ μ ≤ σ_min for m task rows), is used
instead of σ_min because σ_min is not differentiable where two singular values cross, and a
kink in g would be a jump in q̈_d.

q̈_d needs s̈ = ġ. It comes in closed form, from the same pieces as q̈_d (see
:mod:`.task_space`): ġ = −g² Σ (g c)ᴾ⁻¹ ċ with ċ_i = ṗ_i/b_i − p_i ḃ_i/b_i²,
ṗ = d/dt[J⁺] x_d' + J⁺ x_d'' ṡ, ḃ_i = −r_i ṙ_i/√(r_i² + ε_i²), ċ_σ = −σ_slow μ̇/μ² and
μ̇ = ½ μ³ tr(A⁻¹ Ȧ A⁻¹), A = JJᵀ, Ȧ = J̇Jᵀ + JJ̇ᵀ. g is C¹ in (q, s) (the path is C²), so s̈
and q̈_d are continuous and exact: nothing is differenced.

Why not the first-order filter s̈ = k (g − ṡ) (ṡ a state of its own): it also gives a
continuous s̈ without ġ, but ṡ lags g by about ġ/k, and near a singularity g falls fast: on
the UR5 wrist pass of the tests from 0.95 to 0.38 in 0.34 s (|ġ| up to 4.1/s), where such a
filter would leave ṡ above g, and the joint velocity above the limit the slowing is for, by up
to 25 % at k = 20/s (5 % at k = 100/s; estimated by filtering that g(t)), and a large k makes s̈
(hence q̈_d) large too. With ġ in closed form the bound holds exactly, with no gain to tune.

Where the path would need ṡ < ``min_speed`` (it stalls: the edge of the workspace, or a
singularity it passes too closely), it is refused, naming the time, the path time and the
joint (or the singular value) that needs the slowing. Joint position limits are not slowed
for: a slower path goes through the same configurations (up to the posture term), so a
limit on the path is reached anyway and refused as without slowing. Acceleration limits are
not part of the law (they would need s̈ as a control input, a time-optimal path
parametrization problem); ``check_reference`` reports them after the fact via the torque.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._validation import Vector
from ..exceptions import TrajectoryError
from ..models.base import RobotModel

__all__ = ["PathSlowing", "SpeedLaw", "path_slowing"]

#: the exponent of the smooth maximum: with one ratio c at 0.6, 0.9, 1 (the others 0), g is
#: 0.998, 0.956, 0.917 where the exact min(1, 1/max c) is 1
P = 8


@dataclass(frozen=True)
class PathSlowing:
    """How ``near_singularity="slow"`` slows a task-space path (see the module).

    Attributes:
        velocity_limits: the joint velocities |q̇_d,i| are kept below: ``"urdf"`` (the URDF's
            ``<limit velocity>``; joints without one are not limited), one number or n
            (rad/s, m/s; ``inf`` for no limit), or None (none: then ``singular_value`` must
            be given).
        singular_value: σ_slow (m, or m and rad for a pose): also slow in proportion to the
            smooth singular value μ where μ < σ_slow; None: no such slowing.
        min_speed: the path is refused where it would need ṡ below this (0 < ṡ_min < 1).
    """

    velocity_limits: ArrayLike | str | None = "urdf"
    singular_value: float | None = None
    min_speed: float = 0.05

    def __post_init__(self) -> None:
        if not (np.isfinite(self.min_speed) and 0 < self.min_speed < 1):
            raise TrajectoryError(f"min_speed must be in (0, 1), got {self.min_speed}")
        if self.singular_value is not None and not (
            np.isfinite(self.singular_value) and self.singular_value > 0
        ):
            raise TrajectoryError(
                f"singular_value must be positive and finite, got {self.singular_value}"
            )
        if isinstance(self.velocity_limits, str) and self.velocity_limits != "urdf":
            raise TrajectoryError(
                f"velocity_limits must be 'urdf', numbers or None, got {self.velocity_limits!r}"
            )

    def law(self, model: RobotModel, min_singular_value: float) -> SpeedLaw:
        """This slowing for ``model``: its limits resolved (shape (n,), inf where none)."""
        n = int(model.nv)
        given = self.velocity_limits
        if given is None:
            v = np.full(n, np.inf)
        elif isinstance(given, str):
            raw = getattr(model, "velocity_limits", None)
            v = np.full(n, np.inf) if raw is None else np.array(raw, dtype=np.float64)
            v[~(np.isfinite(v) & (v > 0))] = np.inf
        else:
            v = np.asarray(given, dtype=np.float64)
            if v.ndim == 0:
                v = np.full(n, float(v))
            if v.shape != (n,) or np.any(np.isnan(v)) or np.any(v <= 0):
                raise TrajectoryError(
                    f"velocity_limits needs 1 or {n} positive values, got {np.ravel(v).tolist()}"
                )
        if self.singular_value is None and not np.isfinite(v).any():
            origin = "the URDF gives none" if isinstance(given, str) else "none were given"
            raise TrajectoryError(
                f"near_singularity='slow' needs joint velocity limits ({origin}): give "
                "PathSlowing(velocity_limits=...) or PathSlowing(singular_value=...)"
            )
        if self.singular_value is not None and self.singular_value <= min_singular_value:
            raise TrajectoryError(
                f"singular_value ({self.singular_value:g}) must be above min_singular_value "
                f"({min_singular_value:g}), where the path is refused"
            )
        return SpeedLaw(v, self.singular_value, float(self.min_speed))


def path_slowing(choice: Any) -> PathSlowing | None:
    """``near_singularity``: ``"refuse"`` → None, ``"slow"`` → ``PathSlowing()``, or a
    :class:`PathSlowing` as given."""
    if isinstance(choice, PathSlowing):
        return choice
    if choice == "refuse":
        return None
    if choice == "slow":
        return PathSlowing()
    raise TrajectoryError(
        f"near_singularity must be 'refuse', 'slow' or a PathSlowing, got {choice!r}"
    )


class SpeedLaw:
    """g(q, s) and ġ of the module from the pieces the inverse kinematics computes.

    Args:
        velocity_limits: v_max, shape (n,), inf where a joint is not limited.
        singular_value: σ_slow or None.
        min_speed: ṡ_min.
    """

    def __init__(
        self, velocity_limits: Vector, singular_value: float | None, min_speed: float
    ) -> None:
        self.limited = np.flatnonzero(np.isfinite(velocity_limits))
        self.v_max = np.asarray(velocity_limits, dtype=np.float64)
        self._v = self.v_max[self.limited]
        self._eps = 1e-6 * self._v
        self.singular_value = singular_value
        self.min_speed = min_speed

    def _ratios(self, p: Vector, r: Vector, mu: float) -> tuple[Vector, Vector, Vector] | None:
        """(c, b, √(r²+ε²)) over the limited joints and then σ (if used); None if some
        b_i ≤ 0 (the rest r alone reaches the limit: g = 0)."""
        ri = r[self.limited]
        root = np.sqrt(ri * ri + self._eps * self._eps)
        b = self._v - root
        if np.any(b <= 0):
            return None
        c = p[self.limited] / b
        if self.singular_value is not None:
            c = np.append(c, self.singular_value / mu)
        return c, b, root

    def speed(self, p: Vector, r: Vector, mu: float = np.inf) -> float:
        """g = (1 + Σ cᴾ)^(−1/P) (scaled against overflow), in [0, 1].

        Args:
            p: J⁺x_d'(s), shape (n,). r: q̇_d − p ṡ, shape (n,). mu: 1/‖J⁺‖_F.
        """
        ratios = self._ratios(p, r, mu)
        if ratios is None:
            return 0.0
        c = np.abs(ratios[0])
        top = max(1.0, float(c.max(initial=0.0)))
        return float(1.0 / (top * (np.sum((c / top) ** P) + top**-P) ** (1.0 / P)))

    def rate(
        self,
        g: float,
        p: Vector,
        r: Vector,
        p_dot: Vector,
        r_dot: Vector,
        mu: float = np.inf,
        mu_dot: float = 0.0,
    ) -> float:
        """ġ = −g² Σ (g c)ᴾ⁻¹ ċ: s̈, 1/s (the pieces and their time derivatives, as for
        :meth:`speed`)."""
        ratios = self._ratios(p, r, mu)
        if ratios is None:
            return 0.0
        c, b, root = ratios
        li = self.limited
        b_dot = -r[li] * r_dot[li] / root
        c_dot = p_dot[li] / b - p[li] * b_dot / (b * b)
        if self.singular_value is not None:
            c_dot = np.append(c_dot, -self.singular_value * mu_dot / (mu * mu))
        return float(-g * g * np.sum((g * c) ** (P - 1) * c_dot))

    def binding(self, p: Vector, r: Vector, mu: float = np.inf) -> int:
        """Which ratio is largest: a joint index, or −1 for the singular value."""
        ratios = self._ratios(p, r, mu)
        if ratios is None:
            ri = np.abs(r[self.limited]) - self._v
            return int(self.limited[int(np.argmax(ri))])
        k = int(np.argmax(np.abs(ratios[0])))
        return int(self.limited[k]) if k < len(self.limited) else -1
