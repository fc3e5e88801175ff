"""``check_model``: build a physics engine's model of a robot exactly as its plant does and
compare it with the library's (:mod:`isstrack_pin.plants.agreement`)."""

from __future__ import annotations

from ..exceptions import ConfigurationError
from ..models.pinocchio_model import PinocchioModel
from .agreement import ModelCheckReport, check_plant
from .registry import engine_entry, engine_names

__all__ = ["check_model"]


def check_model(
    model: PinocchioModel, engine: str = "mujoco", n_random: int = 5, seed: int = 0
) -> ModelCheckReport:
    """Build ``engine``'s model of the robot exactly as its plant does and compare
    M(q), ∇V(q), D₀ and (MuJoCo) the applied force with the library's (see
    :mod:`isstrack_pin.plants.agreement`).

    Args:
        model: from :func:`~isstrack_pin.load_robot`.
        engine: an engine of :mod:`isstrack_pin.plants.registry` with a model of its own
            (``"mujoco"``, ``"pybullet"``: extras ``[mujoco]``, ``[pybullet]``).
        n_random: random configurations besides the neutral one.
        seed: of the random configurations.

    Raises:
        ConfigurationError: unknown engine, or one without a model of its own (the
        library's). MissingExtraError: the engine is not installed.
    """
    entry = engine_entry(engine)
    if not entry.checks_model:
        raise ConfigurationError(
            f"engine {engine!r} has no model of its own to check; choose one of "
            f"{', '.join(engine_names(checks_model=True))}"
        )
    with entry.build(model, check=False) as plant:
        return check_plant(model, plant, n_random, seed, engine)
