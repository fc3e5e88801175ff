"""``check_model``: build a physics engine's model of a robot exactly as its plant does and
compare it with the library's (:mod:`isstrack_pin.plants.agreement`)."""

from __future__ import annotations

from ..exceptions import ConfigurationError
from ..models.pinocchio_model import PinocchioModel
from .agreement import ModelCheckReport, check_plant

__all__ = ["ENGINES", "check_model"]

#: engines :func:`check_model` knows.
ENGINES = ("mujoco", "pybullet")


def check_model(
    model: PinocchioModel, engine: str = "mujoco", n_random: int = 5, seed: int = 0
) -> ModelCheckReport:
    """Build ``engine``'s model of the robot exactly as its plant does and compare
    M(q), ∇V(q), D₀ and (MuJoCo) the applied force with the library's (see
    :mod:`isstrack_pin.plants.agreement`).

    Args:
        model: from :func:`~isstrack_pin.load_robot`.
        engine: ``"mujoco"`` or ``"pybullet"`` (extras ``[mujoco]``, ``[pybullet]``).
        n_random: random configurations besides the neutral one.
        seed: of the random configurations.

    Raises:
        ConfigurationError: unknown engine. MissingExtraError: the engine is not installed.
    """
    if engine == "mujoco":
        from .mujoco_plant import MujocoPlant

        plant = MujocoPlant(model, check=False)
    elif engine == "pybullet":
        from .pybullet_plant import PyBulletPlant

        plant = PyBulletPlant(model, check=False)
    else:
        raise ConfigurationError(f"unknown engine {engine!r}; choose one of {', '.join(ENGINES)}")
    with plant:
        return check_plant(model, plant, n_random, seed, engine)
