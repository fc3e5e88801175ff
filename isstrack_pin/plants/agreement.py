"""Model agreement between the library's model and a physics engine's model of the same robot.

At the neutral configuration q = 0, the middle of the joint limits and ``n_random`` random
configurations, the engine's mass matrix M(q),
gravity torque ∇V(q) (the generalised gravity of eq (1)) and damping matrix D₀ are compared
with the library's; for a plant that reports it (MuJoCo's), so is the force it applies
besides gravity and Coriolis at a random velocity v and input u, against eq (1)'s
G0u − D0v: a file's active servos, gear ratio, gravity compensation, fluid or contact
forces show there, not in M, ∇V or D₀. The relative error of a quantity X at one configuration is
‖X_engine − X_library‖ / max(‖X_library‖, ‖X_engine‖, atol) (Frobenius/2-norm); the report
keeps the worst over configurations. An engine that recomputes inertias from collision shapes,
fuses zero-mass links away or forgets the damping shows at once (errors of 1e-2 and more);
an agreeing engine is at rounding level (about 1e-15).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._validation import Vector
from ..exceptions import ConfigurationError
from ..models.pinocchio_model import PinocchioModel

__all__ = ["QUANTITIES", "ModelCheckReport", "check_plant", "configurations"]

#: the compared quantities, in report order (``applied_force`` only for plants with
#: ``engine_applied_force``, e.g. MuJoCo's).
QUANTITIES = ("mass_matrix", "gravity", "damping", "applied_force")

_ATOL = 1e-9  # SI units: below this, a quantity counts as zero (no relative error)


@dataclass(frozen=True)
class ModelCheckReport:
    """Worst relative errors between the library's and an engine's model.

    Attributes:
        robot: the model's source (robot name or file).
        engine: the engine's name.
        errors: quantity → worst relative error (see the module docstring).
        worst_q: quantity → the configuration (rad or m, list) where it was worst.
        n_configurations: how many configurations were compared (neutral + random).
    """

    robot: str
    engine: str
    errors: dict[str, float]
    worst_q: dict[str, list[float]] = field(repr=False)
    n_configurations: int

    @property
    def worst(self) -> float:
        """The largest of the errors."""
        return max(self.errors.values())

    def passed(self, threshold: float = 1e-8) -> bool:
        """True if every relative error is at most ``threshold``."""
        return self.worst <= threshold

    def summary(self) -> str:
        """One line: the relative error per quantity."""
        return ", ".join(f"{k} {v:.2e}" for k, v in self.errors.items())

    def to_dict(self) -> dict:
        return {
            "robot": self.robot,
            "engine": self.engine,
            "n_configurations": self.n_configurations,
            "errors": dict(self.errors),
            "worst_q": {k: list(v) for k, v in self.worst_q.items()},
        }


def _relative(engine: np.ndarray, library: np.ndarray) -> float:
    scale = max(float(np.linalg.norm(library)), float(np.linalg.norm(engine)), _ATOL)
    return float(np.linalg.norm(engine - library)) / scale


def configurations(model: PinocchioModel, n_random: int, seed: int) -> list[np.ndarray]:
    """The neutral configuration q = 0 (the URDF's zero pose, Pinocchio's neutral), the
    middle of the joint limits if that differs, and ``n_random`` uniform ones within the joint
    limits (±π where a joint is unbounded)."""
    if int(n_random) != n_random or n_random < 0:
        raise ConfigurationError(f"n_random must be a non-negative integer, got {n_random!r}")
    rng = np.random.default_rng(seed)
    lo, hi = model.position_limits
    lo = np.where(np.isfinite(lo), lo, -np.pi)
    hi = np.where(np.isfinite(hi), hi, np.pi)
    qs: list[Vector] = [np.zeros(model.nv)]
    if np.any(model.neutral() != 0.0):
        qs.append(model.neutral())
    return qs + [rng.uniform(lo, hi) for _ in range(int(n_random))]


def check_plant(
    model: PinocchioModel, plant, n_random: int = 5, seed: int = 0, engine: str = ""
) -> ModelCheckReport:
    """Compare ``model`` with an engine plant exposing ``engine_mass_matrix(q)``,
    ``engine_gravity(q)``, ``engine_damping(q)`` and optionally
    ``engine_applied_force(q, v, u)`` (library joint order)."""
    forces = hasattr(plant, "engine_applied_force")
    keys = QUANTITIES if forces else QUANTITIES[:3]
    errors = dict.fromkeys(keys, 0.0)
    worst_q: dict[str, list[float]] = {k: [] for k in keys}
    qs = configurations(model, n_random, seed)
    rng = np.random.default_rng(seed + 1)
    for q in qs:
        pairs = {
            "mass_matrix": (plant.engine_mass_matrix(q), model.mass_matrix(q)),
            "gravity": (plant.engine_gravity(q), model.potential_gradient(q)),
            "damping": (plant.engine_damping(q), model.damping_matrix(q)),
        }
        if forces:
            v, u = rng.standard_normal(model.nv), rng.standard_normal(model.nv)
            applied = model.input_matrix(q) @ u - model.damping_matrix(q) @ v
            pairs["applied_force"] = (plant.engine_applied_force(q, v, u), applied)
        for key, (eng, lib) in pairs.items():
            err = _relative(np.asarray(eng), np.asarray(lib))
            if not np.isfinite(err):
                err = float("inf")
            if err >= errors[key]:
                errors[key], worst_q[key] = err, q.tolist()
    name = engine or type(plant).__name__
    return ModelCheckReport(model.info.source, name, errors, worst_q, len(qs))
