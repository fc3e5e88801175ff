"""The plant interface of the sampled loop: reset, read q, apply a held input, advance."""

from __future__ import annotations

import warnings
from abc import ABC, abstractmethod
from typing import TYPE_CHECKING, ClassVar

import numpy as np
from numpy.typing import ArrayLike

from .._validation import Vector, as_positive, as_vector
from ..exceptions import ConfigurationError, ModelError, PlantIntegrationWarning
from ..models.base import RobotModel
from ..models.pinocchio_model import PinocchioModel

if TYPE_CHECKING:
    from .agreement import ModelCheckReport

__all__ = ["EnginePlant", "Plant"]


class Plant(ABC):
    """A simulated robot driven by a held input over each control period.

    The plant integrates eq (1) with its own physics:
    M(q)q̈ + C(q, q̇)q̇ + ∇V(q) = G0(q)u − D0(q)q̇ − δ_{p0}, the input u and the disturbance δ
    held over the period. Its state is exposed to the simulator only: :attr:`q` is what an
    encoder would read, :attr:`v` (the true velocity) is for analysis (W, H_o) and for the
    velocity oracle of the comparison study, never for a position-feedback controller.

    Attributes:
        model: the library model the plant was built from (its G0, D0 and the analysis of
            the run: p = T⁻¹(q)q̇, W, u_d).
        nv: number of degrees of freedom n.
        joint_names: one name per coordinate.
        integrators: the integrators the class's ``integrator`` argument takes, its default
            first (class attribute; empty for an engine with one of its own).
    """

    model: RobotModel
    nv: int
    joint_names: tuple[str, ...]
    integrators: ClassVar[tuple[str, ...]] = ()

    @abstractmethod
    def reset(self, q: ArrayLike, v: ArrayLike) -> None:
        """Set the state to configuration q (rad or m, shape (n,)) and velocity v (shape (n,))."""

    @property
    @abstractmethod
    def q(self) -> Vector:
        """The current configuration, shape (n,) (a copy)."""

    @property
    @abstractmethod
    def v(self) -> Vector:
        """The current true velocity q̇, shape (n,) (a copy; analysis only)."""

    @abstractmethod
    def step(self, u: ArrayLike, dt: float, disturbance: ArrayLike | None = None) -> None:
        """Advance by ``dt`` s with the input u (shape (n,), N·m or N) and δ_{p0} held.

        The generalised force applied is G0 u − δ; damping D0 q̇ is the plant's own physics.
        """

    # -- shared by the implementations ----------------------------------------------------
    def _bind(self, model: RobotModel, substeps: int) -> None:
        """Set :attr:`model`, :attr:`nv`, :attr:`joint_names` and the checked ``substeps``
        (steps per control period, a positive integer)."""
        if int(substeps) != substeps or substeps < 1:
            raise ConfigurationError(f"substeps must be a positive integer, got {substeps!r}")
        self.model = model
        self.nv = model.nv
        self.joint_names = tuple(model.joint_names)
        self.substeps = int(substeps)

    #: The real-axis stability limit of the plant's integrator on the damping mode
    #: −M⁻¹D0 (h·λ beyond it makes the plant's own integration unstable), or None when the
    #: damping is implicit or the integrator adaptive.
    damping_limit: float | None = None

    def _check_damping_step(self, q: Vector, h: float) -> None:
        """Warn once (:class:`~isstrack_pin.exceptions.PlantIntegrationWarning`) when the
        plant's step h passes :attr:`damping_limit` on the fastest damping mode at q:
        h·λ_max(M⁻¹D0) (the eigenvalues of D = T D0 T, eq 12)."""
        limit = self.damping_limit
        if limit is None or getattr(self, "_damping_checked", None) == h:
            return
        self._damping_checked = h
        D0 = self.model.damping_matrix(q)
        if not np.any(D0):
            return
        M = self.model.mass_matrix(q)
        L = np.linalg.cholesky(M)
        Li = np.linalg.inv(L)
        lam = float(np.linalg.eigvalsh(Li @ D0 @ Li.T)[-1])  # λ_max(M⁻¹D0)
        if h * lam > limit:
            steps = int(np.ceil(h * lam / (0.9 * limit)))
            who = getattr(self, "integrator", "its integrator")
            warnings.warn(
                f"the plant's step h = {h:g} s is too long for its joint damping: "
                f"h·λ_max(M⁻¹D0) = {h * lam:.3g} > {limit:g} ({who} treats the damping "
                "explicitly), so the plant itself is integrated wrong; use at least "
                f"{steps * self.substeps} substeps per period (steps of {h / steps:.3g} s or "
                "shorter)",
                PlantIntegrationWarning,
                stacklevel=4,
            )

    def _checked_state(self, q: ArrayLike, v: ArrayLike) -> tuple[Vector, Vector]:
        """The arguments of :meth:`reset` validated: q against the model, v of shape (n,)."""
        return self.model.check_configuration(q, "q"), as_vector(v, self.nv, "v")

    def _held_force(
        self, q: Vector, u: ArrayLike, dt: float, disturbance: ArrayLike | None
    ) -> tuple[float, Vector]:
        """The arguments of :meth:`step` validated, and the generalised force G0(q)u − δ held
        over the period at the current configuration q: (dt in s, force of shape (n,))."""
        dt = as_positive(dt, "dt")
        force = self.model.input_matrix(q) @ as_vector(u, self.nv, "u")
        if disturbance is not None:
            force = force - as_vector(disturbance, self.nv, "disturbance")
        return dt, force

    def close(self) -> None:  # noqa: B027 - nothing to release by default
        """Release engine resources."""

    def __enter__(self) -> Plant:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class EnginePlant(Plant):
    """A plant another physics engine integrates (MuJoCo, PyBullet), built from a
    :class:`~isstrack_pin.models.pinocchio_model.PinocchioModel` and checked against it.

    Attributes:
        check_report: the :class:`~isstrack_pin.plants.agreement.ModelCheckReport` of the
            construction check (``None`` with ``check=False``).
    """

    model: PinocchioModel
    check_report: ModelCheckReport | None = None

    def _check_agreement(self, engine: str, label: str, tolerance: float) -> None:
        """Run :func:`~isstrack_pin.plants.agreement.check_plant` into :attr:`check_report`; close
        the plant and raise :class:`ModelError` when M, gravity or damping differ by more than
        ``tolerance`` (relative)."""
        from .agreement import check_plant

        report = check_plant(self.model, self, engine=engine)
        self.check_report = report
        if not report.passed(tolerance):
            self.close()
            raise ModelError(
                f"the {label} model of {self.model.info.source} does not match the library "
                f"model: {report.summary()} (tolerance {tolerance:g}). Pass check=False to "
                "simulate it anyway."
            )
