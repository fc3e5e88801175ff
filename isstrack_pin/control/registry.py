"""The controllers of the comparison study (section 5.4), one entry each.

An entry says everything the study, the sweeps, Figure 7 and the command line need to know
about a controller: its name (``isstrack compare --controllers NAME``), its legend label,
its citation (the paper's reference number, e.g. ``"[17]"``), its class, its study tuning —
the keyword arguments it gets on the paper's 2-link arm (the gains of the paper's
comparison, its authors' code) and on any other arm (``{}``: the class's inertia-scaled
defaults) — and how the study integrates it in continuous time (``fixed_step``: classical
RK4 at that step for a discontinuous law, else the adaptive solver). Whether it needs the
plant's true velocity (the oracle) is the class's own ``uses_true_velocity``.

The order of registration is the order of the study's summary table. A new baseline is one
new module in :mod:`isstrack_pin.control.baselines` and one :func:`register_controller`
call; ``isstrack compare`` (its ``--controllers`` choices and help), ``isstrack sweep
--grid controller=...``, the study and Figure 7's legend follow from the registry.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from ..exceptions import ConfigurationError
from ..models.base import RobotModel
from ..trajectories import Trajectory
from .baselines import (
    PAPER_GAINS_11,
    PAPER_GAINS_17,
    PAPER_GAINS_18,
    PAPER_GAINS_19,
    DirtyDerivativeController,
    FilteredQuantityController,
    FiniteTimeController,
    SlidingModeController,
    VelocityOracleController,
)
from .interface import PositionFeedbackController
from .iss_controller import ISSTrackingController

__all__ = [
    "ISS_TUNINGS",
    "SLIDING_MODE_STEP",
    "ControllerEntry",
    "controller_entries",
    "controller_entry",
    "controller_names",
    "register_controller",
    "unregister_controller",
]


def _frozen(mapping: Mapping[str, Any] | None) -> Mapping[str, Any]:
    return MappingProxyType(dict(mapping or {}))


@dataclass(frozen=True)
class ControllerEntry:
    """One controller of the study.

    Attributes:
        name: the study's name (``"filtered-17"``).
        cls: the :class:`PositionFeedbackController` class, built as
            ``cls(model, trajectory, **gains)``.
        label: the legend label (``"filtered quantity [17]"``).
        citation: the paper's reference number (``"[17]"``); empty for the proposed scheme
            and the oracle.
        paper_gains: keyword arguments on the paper's 2-link arm (section 5.4).
        arm_gains: keyword arguments on any other arm (``{}``: the class's defaults).
        fixed_step: continuous time: integrate by fixed-step RK4 at this step (s) instead
            of the adaptive solver (a discontinuous law); None for the adaptive solver.
    """

    name: str
    cls: type[PositionFeedbackController]
    label: str
    citation: str
    paper_gains: Mapping[str, Any] = field(default_factory=dict)
    arm_gains: Mapping[str, Any] = field(default_factory=dict)
    fixed_step: float | None = None

    @property
    def uses_true_velocity(self) -> bool:
        """Whether the simulators must pass it the plant's velocity (``oracle_velocity``)."""
        return bool(self.cls.uses_true_velocity)

    def build(
        self,
        model: RobotModel,
        trajectory: Trajectory,
        *,
        paper_gains: bool = False,
        **overrides: Any,
    ) -> PositionFeedbackController:
        """The controller for ``model`` tracking ``trajectory`` with the study's tuning
        (:attr:`paper_gains` if ``paper_gains``, else :attr:`arm_gains`), ``overrides``
        replacing single gains (e.g. ``kappa=5.0``).

        Raises:
            ConfigurationError: an override the class does not take.
        """
        unknown = sorted(set(overrides) - set(inspect.signature(self.cls).parameters))
        if unknown:
            raise ConfigurationError(
                f"controller {self.name!r} ({self.cls.__name__}) takes no {', '.join(unknown)}"
            )
        gains = dict(self.paper_gains if paper_gains else self.arm_gains)
        gains.update(overrides)
        make: Callable[..., PositionFeedbackController] = self.cls  # a concrete subclass
        return make(model, trajectory, **gains)


_ENTRIES: dict[str, ControllerEntry] = {}


def register_controller(
    cls: type[PositionFeedbackController],
    *,
    name: str | None = None,
    label: str | None = None,
    citation: str | None = None,
    paper_gains: Mapping[str, Any] | None = None,
    arm_gains: Mapping[str, Any] | None = None,
    fixed_step: float | None = None,
) -> ControllerEntry:
    """Add a controller to the study, after those already registered.

    ``name``, ``label`` and ``citation`` default to the class attributes of the same names
    (every :class:`~isstrack_pin.control.baselines.BaselineController` has them); the label
    defaults further to the name. ``paper_gains`` and ``arm_gains`` default to none (the
    class's own defaults).

    Raises:
        ConfigurationError: no name, a name taken, or a fixed step that is not positive.
    """
    name = name if name is not None else getattr(cls, "name", "")
    if not isinstance(name, str) or not name or name != name.strip() or "," in name:
        raise ConfigurationError(f"a controller needs a name without commas, got {name!r}")
    if name in _ENTRIES:
        raise ConfigurationError(f"controller {name!r} is registered already")
    if not (isinstance(cls, type) and issubclass(cls, PositionFeedbackController)):
        raise ConfigurationError(f"{cls!r} is not a PositionFeedbackController class")
    if fixed_step is not None and not fixed_step > 0:
        raise ConfigurationError(f"fixed_step must be positive, got {fixed_step!r}")
    entry = ControllerEntry(
        name=name,
        cls=cls,
        label=label if label is not None else (getattr(cls, "label", "") or name),
        citation=citation if citation is not None else getattr(cls, "citation", ""),
        paper_gains=_frozen(paper_gains),
        arm_gains=_frozen(arm_gains),
        fixed_step=None if fixed_step is None else float(fixed_step),
    )
    _ENTRIES[name] = entry
    return entry


def unregister_controller(name: str) -> ControllerEntry:
    """Remove the controller ``name`` from the study and return its entry."""
    return _ENTRIES.pop(controller_entry(name).name)


def controller_entry(name: str) -> ControllerEntry:
    """The entry of ``name``; a :class:`ConfigurationError` listing the names if none."""
    try:
        return _ENTRIES[name]
    except (KeyError, TypeError):
        raise ConfigurationError(
            f"unknown controller {name!r}; choose from {', '.join(_ENTRIES)}"
        ) from None


def controller_entries() -> tuple[ControllerEntry, ...]:
    """Every entry, in the order of the study's summary table."""
    return tuple(_ENTRIES.values())


def controller_names() -> tuple[str, ...]:
    """The study's controller names, in the order of its summary table."""
    return tuple(_ENTRIES)


# -- the study's controllers -------------------------------------------------------------------
#: The two tunings of the proposed scheme in section 5.4 (κ, α, K_d, K_p), on every arm.
ISS_TUNINGS: Mapping[str, Mapping[str, float]] = MappingProxyType(
    {
        "iss-tuning-1": _frozen({"kappa": 1.0, "alpha": 0.1, "K_d": 10.0, "K_p": 6.0}),
        "iss-tuning-2": _frozen({"kappa": 0.3, "alpha": 0.18, "K_d": 0.3, "K_p": 1.4}),
    }
)

#: Fixed RK4 step (s) of the sliding mode [19] in continuous time (its law is discontinuous).
SLIDING_MODE_STEP = 1e-3

register_controller(
    ISSTrackingController,
    name="iss-tuning-1",
    label="proposed, tuning 1",
    citation="",
    paper_gains=ISS_TUNINGS["iss-tuning-1"],
    arm_gains=ISS_TUNINGS["iss-tuning-1"],
)
register_controller(
    ISSTrackingController,
    name="iss-tuning-2",
    label="proposed, tuning 2",
    citation="",
    paper_gains=ISS_TUNINGS["iss-tuning-2"],
    arm_gains=ISS_TUNINGS["iss-tuning-2"],
)
register_controller(FilteredQuantityController, paper_gains=PAPER_GAINS_17)
register_controller(FiniteTimeController, paper_gains=PAPER_GAINS_18)
register_controller(SlidingModeController, paper_gains=PAPER_GAINS_19, fixed_step=SLIDING_MODE_STEP)
register_controller(DirtyDerivativeController, paper_gains=PAPER_GAINS_11)
register_controller(VelocityOracleController)
