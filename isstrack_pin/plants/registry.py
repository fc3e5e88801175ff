"""The plant engines the sampled loop can close through, one entry each: the library's own
model (``pinocchio``: :class:`~isstrack_pin.plants.model_plant.ModelPlant`), MuJoCo and
PyBullet.

An entry holds the engine's name (``isstrack run --plant NAME``, ``isstrack check-model
--engine NAME``), its label, the pip extra that brings it, a few words for the help, and
its :class:`~isstrack_pin.plants.base.Plant` class. The rest is read from the class: its
integrators (the class attribute ``integrators``, the default first; none for an engine with
one of its own) and whether the engine has a model of its own to check against the library's
(the methods ``engine_mass_matrix``, ``engine_gravity``, ``engine_damping`` that
:func:`~isstrack_pin.plants.agreement.check_plant` calls). The plant modules import their
engine only when a plant is built (:func:`isstrack_pin._extras.require`), so the registry
costs no engine import.

A new engine is one module (a :class:`Plant` subclass) and one :func:`register_engine` call;
``--plant``, ``--plant-integrator``, ``check-model --engine`` and
:func:`~isstrack_pin.plants.model_check.check_model` follow.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ..exceptions import ConfigurationError
from ..models.base import RobotModel
from .base import Plant
from .model_plant import ModelPlant
from .mujoco_plant import MujocoPlant
from .pybullet_plant import PyBulletPlant

__all__ = [
    "ENGINE_METHODS",
    "EngineEntry",
    "engine_entries",
    "engine_entry",
    "engine_names",
    "register_engine",
    "unregister_engine",
]

#: What a plant exposes for the model-agreement check (library joint order).
ENGINE_METHODS = ("engine_mass_matrix", "engine_gravity", "engine_damping")


@dataclass(frozen=True)
class EngineEntry:
    """One plant engine.

    Attributes:
        name: ``--plant`` / ``--engine`` name (``"mujoco"``).
        cls: the :class:`Plant` class, built as ``cls(model, integrator=..., substeps=...,
            check=...)`` (each keyword only when given; ``integrator`` only for an engine
            with a choice of integrators).
        label: the engine's name in messages (``"MuJoCo"``).
        extra: the pip extra that installs the engine (``"mujoco"``), None for none.
        summary: a few words for the ``--plant`` help.
    """

    name: str
    cls: type[Plant]
    label: str
    extra: str | None
    summary: str

    @property
    def integrators(self) -> tuple[str, ...]:
        """The engine's integrators, its default first; () if it has one of its own."""
        return tuple(getattr(self.cls, "integrators", ()))

    @property
    def checks_model(self) -> bool:
        """Whether the engine has a model of its own that ``check_model`` compares."""
        return all(callable(getattr(self.cls, m, None)) for m in ENGINE_METHODS)

    def build(
        self,
        model: RobotModel,
        *,
        integrator: str | None = None,
        substeps: int | None = None,
        check: bool | None = None,
    ) -> Plant:
        """A plant of ``model`` (``integrator`` default the engine's first, ``substeps`` and
        ``check`` the class's defaults).

        Raises:
            ConfigurationError: an integrator for an engine that has only its own;
            MissingExtraError: the engine is not installed (the message names the extra).
        """
        kwargs: dict[str, Any] = {}
        if self.integrators:
            kwargs["integrator"] = integrator if integrator is not None else self.integrators[0]
        elif integrator is not None:
            raise ConfigurationError(
                f"{self.label} has one integrator of its own; got integrator {integrator!r}"
            )
        if substeps is not None:
            kwargs["substeps"] = substeps
        if check is not None:
            kwargs["check"] = check
        make: Callable[..., Plant] = self.cls  # a concrete subclass
        return make(model, **kwargs)


_ENTRIES: dict[str, EngineEntry] = {}


def register_engine(
    name: str,
    cls: type[Plant],
    *,
    label: str | None = None,
    extra: str | None = None,
    summary: str = "",
) -> EngineEntry:
    """Add the engine ``name`` (plants of class ``cls``) after those already registered.

    Raises:
        ConfigurationError: no name, a name taken, or ``cls`` not a :class:`Plant` class.
    """
    if not isinstance(name, str) or not name or name != name.strip():
        raise ConfigurationError(f"an engine needs a non-empty name, got {name!r}")
    if name in _ENTRIES:
        raise ConfigurationError(f"engine {name!r} is registered already")
    if not (isinstance(cls, type) and issubclass(cls, Plant)):
        raise ConfigurationError(f"{cls!r} is not a Plant class")
    entry = EngineEntry(name, cls, label or name, extra, summary or (label or name))
    _ENTRIES[name] = entry
    return entry


def unregister_engine(name: str) -> EngineEntry:
    """Remove the engine ``name`` and return its entry."""
    return _ENTRIES.pop(engine_entry(name).name)


def engine_entry(name: str) -> EngineEntry:
    """The entry of ``name``; a :class:`ConfigurationError` listing the engines if none."""
    try:
        return _ENTRIES[name]
    except (KeyError, TypeError):
        raise ConfigurationError(
            f"unknown engine {name!r}; choose one of {', '.join(_ENTRIES)}"
        ) from None


def engine_entries(*, checks_model: bool | None = None) -> tuple[EngineEntry, ...]:
    """The entries in registration order (the first is ``--plant``'s default); with
    ``checks_model``, only those that have (True) or have not (False) a model to check."""
    return tuple(
        e for e in _ENTRIES.values() if checks_model is None or e.checks_model == checks_model
    )


def engine_names(*, checks_model: bool | None = None) -> tuple[str, ...]:
    """The names of :func:`engine_entries`."""
    return tuple(e.name for e in engine_entries(checks_model=checks_model))


register_engine("pinocchio", ModelPlant, label="pinocchio", summary="the library's model")
register_engine("mujoco", MujocoPlant, label="MuJoCo", extra="mujoco", summary="MuJoCo")
register_engine("pybullet", PyBulletPlant, label="PyBullet", extra="pybullet", summary="PyBullet")
