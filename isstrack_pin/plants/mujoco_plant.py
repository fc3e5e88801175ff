"""MuJoCo as the plant of the sampled loop (optional extra ``[mujoco]``).

The MuJoCo model is compiled from the controller's own URDF (:func:`.engine_urdf.dynamics_urdf`:
no geometry, locked joints fixed, no joint limits) with
``<compiler discardvisual="true" fusestatic="false" balanceinertia="false"/>``: MuJoCo's default
``fusestatic`` would fuse zero-mass fixed links away together with their inertia. Joint damping
is the model's D₀ (diagonal), armature the model's (Pinocchio ``model.armature``, zero for a
URDF), friction loss zero, gravity the model's, contacts and limits disabled. Torques
G0 u − δ enter through ``qfrc_applied``, mapped to MuJoCo's dof order by joint name.

An MJCF robot is compiled from its own file by MuJoCo, the joints the library model lacks
(locked ones, other bodies') deleted with what used them
(:func:`~isstrack_pin.models.mjcf.spec.engine_model`). In both cases only our torque acts:
the file's actuators are disabled (their rotor armature and damping are in the joints'),
gravity compensation, fluid forces and equality constraints are off.

When built, the plant runs :func:`isstrack_pin.plants.agreement.check_plant` and refuses an engine
model whose M(q), gravity torque, damping or applied force (G0u − D0q̇, through the plant's
own path) differ from the library's by more than ``tolerance`` (relative), unless
``check=False``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .._extras import require
from .._validation import Matrix, Vector, as_positive, as_vector
from ..exceptions import ConfigurationError, ModelError, SimulationError
from ..models.pinocchio_model import PinocchioModel
from .base import EnginePlant
from .engine_urdf import dynamics_urdf, require_urdf, validated_damping

__all__ = ["MUJOCO_COMPILER", "MUJOCO_INTEGRATORS", "MujocoPlant", "mujoco_urdf"]

#: integrator name → ``mujoco.mjtIntegrator`` member.
MUJOCO_INTEGRATORS = {
    "RK4": "mjINT_RK4",
    "implicit": "mjINT_IMPLICIT",
    "implicitfast": "mjINT_IMPLICITFAST",
    "Euler": "mjINT_EULER",
}

#: compiler options of the generated model: inertias exactly as in the file.
MUJOCO_COMPILER = {
    "angle": "radian",
    "discardvisual": "true",
    "fusestatic": "false",
    "balanceinertia": "false",
    "inertiafromgeom": "false",
    "boundmass": "0",
    "boundinertia": "0",
}


def mujoco_urdf(model: PinocchioModel) -> str:
    """The URDF text (with its ``<mujoco>`` compiler block) :class:`MujocoPlant` compiles."""
    return dynamics_urdf(model, validated_damping(model), MUJOCO_COMPILER)


class MujocoPlant(EnginePlant):
    """A MuJoCo model of the same robot, advanced by MuJoCo's own integrator.

    A URDF robot is compiled from :func:`mujoco_urdf`; an MJCF robot (loaded from a
    ``<mujoco>`` file) from its own file, joints the library model lacks deleted.

    Args:
        model: the library model (from :func:`~isstrack_pin.load_robot`) the engine model is
            built from; its D₀ must be diagonal.
        integrator: ``"RK4"``, ``"implicit"``, ``"implicitfast"`` or ``"Euler"`` (MuJoCo's
            semi-implicit Euler, damping integrated implicitly).
        substeps: MuJoCo steps per control period (timestep = dt / substeps).
        check: run the model-agreement check on construction.
        tolerance: largest relative error of M, gravity torque and damping the check accepts.
        xml: the engine model as XML text (a URDF with a ``<mujoco>`` block, or MJCF) instead
            of the generated :func:`mujoco_urdf`; joints are matched by name. Damping,
            armature and friction loss are then the file's, not the model's.
        armature: rotor inertia per joint (kg·m², shape (n,)) given to MuJoCo; default the
            model's own (``model.model.armature``). A value the library model does not have
            is a model error the check reports.
        frictionloss: dry friction per joint (N·m, shape (n,)); default 0. The library model
            has none: a nonzero value is a deliberate model error (not checked).

    Attributes:
        mj_model, mj_data: MuJoCo's ``MjModel`` and ``MjData`` (inspect, do not re-time).
        check_report: the :class:`~isstrack_pin.plants.agreement.ModelCheckReport` of the
            construction check (None with ``check=False``).

    Raises:
        MissingExtraError: ``mujoco`` is not installed.
        ModelError: the engine's joints do not match, D₀ is not diagonal, or the check fails.
    """

    integrators = tuple(MUJOCO_INTEGRATORS)

    def __init__(
        self,
        model: PinocchioModel,
        integrator: str = "RK4",
        substeps: int = 1,
        check: bool = True,
        tolerance: float = 1e-8,
        xml: str | None = None,
        armature: ArrayLike | None = None,
        frictionloss: ArrayLike | None = None,
    ) -> None:
        mujoco = require("mujoco", "mujoco")
        if integrator not in MUJOCO_INTEGRATORS:
            raise ConfigurationError(
                f"unknown MuJoCo integrator {integrator!r}; choose one of "
                f"{', '.join(MUJOCO_INTEGRATORS)}"
            )
        mjcf_path = getattr(getattr(model, "info", None), "mjcf_path", None)
        if not mjcf_path:
            require_urdf(model)
        self._bind(model, substeps)
        self._mj = mujoco
        self.integrator = integrator
        generated = xml is None
        try:
            if generated and mjcf_path:
                self.mj_model = self._compile_mjcf(mjcf_path)
            else:
                text = mujoco_urdf(model) if generated else xml
                self.mj_model = mujoco.MjModel.from_xml_string(text)
        except ValueError as exc:
            reason = "; ".join(line.strip() for line in str(exc).splitlines() if line.strip())
            hint = (
                ". MuJoCo rejects physically invalid inertias that Pinocchio accepts: fix the "
                "<inertial> of that link (or pass your own xml=..., then check the mismatch)"
                if "inertia" in reason or "mass" in reason
                else ""
            )
            raise ModelError(
                f"MuJoCo cannot compile the robot ({model.info.source}): {reason}{hint}"
            ) from exc
        m = self.mj_model
        self._qadr, self._dofadr = self._map_joints()
        if generated:
            m.dof_damping[self._dofadr] = validated_damping(model)
            pin_armature = np.asarray(model.model.armature, dtype=np.float64)
            m.dof_armature[self._dofadr] = (
                pin_armature if armature is None else as_vector(armature, self.nv, "armature")
            )
        elif armature is not None:
            m.dof_armature[self._dofadr] = as_vector(armature, self.nv, "armature")
        if generated or frictionloss is not None:
            m.dof_frictionloss[self._dofadr] = (
                0.0 if frictionloss is None else as_vector(frictionloss, self.nv, "frictionloss")
            )
        m.jnt_limited[:] = 0
        m.opt.gravity[:] = np.asarray(model.model.gravity.linear, dtype=np.float64)
        m.opt.integrator = int(getattr(mujoco.mjtIntegrator, MUJOCO_INTEGRATORS[integrator]))
        off = mujoco.mjtDisableBit
        # only our torque acts: the file's actuators off (servos, gear), their rotor
        # armature and damping already in the joints' (the model's), no gravity
        # compensation, no fluid forces, no equality constraints (the loader refused those
        # that act on the robot); no contacts, no limits; and no silent reset to qpos0 when
        # the state blows up (MuJoCo's default), so that a diverging loop is an error
        m.actuator_armature[:] = 0.0
        m.actuator_damping[:] = 0.0
        m.actuator_dampingpoly[:] = 0.0
        m.body_gravcomp[:] = 0.0
        m.opt.density = m.opt.viscosity = 0.0
        m.opt.wind[:] = 0.0
        m.opt.disableflags |= (
            int(off.mjDSBL_CONTACT) | int(off.mjDSBL_LIMIT) | int(off.mjDSBL_AUTORESET)
            | int(off.mjDSBL_ACTUATION) | int(off.mjDSBL_EQUALITY)
        )  # fmt: skip
        # gravity and damping are the model's (set above), whatever the file's flags say
        m.opt.disableflags &= ~(int(off.mjDSBL_GRAVITY) | int(off.mjDSBL_DAMPER))
        self.mj_data = mujoco.MjData(m)
        self.tolerance = as_positive(tolerance, "tolerance")
        self.check_report = None
        if check:
            self._check_agreement("mujoco", "MuJoCo", self.tolerance)

    def _compile_mjcf(self, path: str):
        """An MJCF robot: MuJoCo compiles the file itself; joints the library model does not
        have (locked ones, other free-standing bodies) are deleted, which welds their bodies
        at qpos0, where the library locks them; tendons, equalities and actuators that used
        them go too (:func:`~isstrack_pin.models.mjcf.spec.engine_model`)."""
        from ..models.mjcf.spec import engine_model

        return engine_model(path, self.joint_names)

    def _map_joints(self) -> tuple[np.ndarray, np.ndarray]:
        m, mujoco = self.mj_model, self._mj
        hinge_or_slide = {int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)}
        names = []
        for j in range(m.njnt):
            if int(m.jnt_type[j]) not in hinge_or_slide:
                raise ModelError(
                    f"the MuJoCo model has a free or ball joint {m.joint(j).name!r}: only "
                    "fixed-base robots with hinge/slide joints are supported"
                )
            names.append(m.joint(j).name)
        if sorted(names) != sorted(self.joint_names) or m.nv != self.nv:
            raise ModelError(
                f"the MuJoCo model's joints ({', '.join(names)}) are not the library model's "
                f"({', '.join(self.joint_names)})"
            )
        ids = [names.index(n) for n in self.joint_names]
        return (
            np.array([m.jnt_qposadr[j] for j in ids], dtype=int),
            np.array([m.jnt_dofadr[j] for j in ids], dtype=int),
        )

    # -- Plant ---------------------------------------------------------------------------
    def reset(self, q: ArrayLike, v: ArrayLike) -> None:
        d = self.mj_data
        self._mj.mj_resetData(self.mj_model, d)
        d.qpos[self._qadr], d.qvel[self._dofadr] = self._checked_state(q, v)
        self._mj.mj_forward(self.mj_model, d)

    @property
    def q(self) -> Vector:
        return self.mj_data.qpos[self._qadr].copy()

    @property
    def v(self) -> Vector:
        return self.mj_data.qvel[self._dofadr].copy()

    def _apply(self, d, force: Vector) -> None:
        """The generalised force G0u − δ (library order) as MuJoCo's applied force: the one
        path by which the plant drives MuJoCo (:meth:`step` and :meth:`engine_acceleration`)."""
        d.qfrc_applied[:] = 0.0
        d.qfrc_applied[self._dofadr] = force

    def step(self, u: ArrayLike, dt: float, disturbance: ArrayLike | None = None) -> None:
        dt, force = self._held_force(self.q, u, dt, disturbance)
        m, d = self.mj_model, self.mj_data
        m.opt.timestep = dt / self.substeps
        self._apply(d, force)
        bad_qacc = d.warning[int(self._mj.mjtWarning.mjWARN_BADQACC)]
        before = bad_qacc.number
        messages: list[str] = []
        previous = self._mj.get_mju_user_warning()
        # MuJoCo's own warning handler prints and appends to MUJOCO_LOG.TXT in the working
        # directory; collect the message instead (and raise below)
        self._mj.set_mju_user_warning(messages.append)
        try:
            for _ in range(self.substeps):
                self._mj.mj_step(m, d)
        finally:
            self._mj.set_mju_user_warning(previous)
        finite = np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))
        if messages or bad_qacc.number != before or not finite:
            raise SimulationError(
                f"the MuJoCo state became non-finite or unstable ({self.integrator}, "
                f"dt = {dt:g} s): the closed loop diverged"
                + (f" (MuJoCo: {messages[0].strip()})" if messages else "")
            )

    # -- the engine's model terms (for the agreement check) ------------------------------
    def _at(self, q: ArrayLike, v: ArrayLike | None = None, force: ArrayLike | None = None):
        m = self.mj_model
        d = self._mj.MjData(m)
        d.qpos[self._qadr] = as_vector(q, self.nv, "q")
        if v is not None:
            d.qvel[self._dofadr] = as_vector(v, self.nv, "v")
        if force is not None:
            self._apply(d, as_vector(force, self.nv, "force"))
        self._mj.mj_forward(m, d)
        return d

    def engine_applied_force(self, q: ArrayLike, v: ArrayLike, u: ArrayLike) -> Vector:
        """The generalised force MuJoCo applies at (q, q̇ = v) with the input u applied as
        :meth:`step` applies it (G0u through ``qfrc_applied``, ``ctrl`` = 0): everything but
        the bias (gravity and Coriolis), ``qfrc_applied + qfrc_actuator + qfrc_passive +
        qfrc_constraint``, library order, shape (n,). The library's plant applies G0u − D0v;
        a file's servos or gear, gravity compensation, fluid or constraint forces show here.
        """
        force = self.model.input_matrix(q) @ as_vector(u, self.nv, "u")
        d = self._at(q, v, force)
        total = d.qfrc_applied + d.qfrc_actuator + d.qfrc_passive + d.qfrc_constraint
        return total[self._dofadr].copy()

    def engine_mass_matrix(self, q: ArrayLike) -> Matrix:
        """MuJoCo's M(q) (``mj_fullM``, armature included), library joint order, (n, n)."""
        d = self._at(q)
        M = np.zeros((self.mj_model.nv, self.mj_model.nv))
        self._mj.mj_fullM(self.mj_model, d, M)
        return M[np.ix_(self._dofadr, self._dofadr)]

    def engine_gravity(self, q: ArrayLike) -> Vector:
        """MuJoCo's gravity torque ∇V(q) (``qfrc_bias`` at q̇ = 0), shape (n,)."""
        return self._at(q).qfrc_bias[self._dofadr].copy()

    def engine_damping(self, q: ArrayLike) -> Matrix:
        """MuJoCo's damping matrix: column i is −``qfrc_passive`` at q̇ = e_i, (n, n)."""
        D = np.empty((self.nv, self.nv))
        for i in range(self.nv):
            D[:, i] = -self._at(q, np.eye(self.nv)[i]).qfrc_passive[self._dofadr]
        return D
