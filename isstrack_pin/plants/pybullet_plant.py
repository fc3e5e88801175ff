"""PyBullet as the plant of the sampled loop (optional extra ``[pybullet]``).

The robot is loaded in a private ``DIRECT`` client from the controller's own URDF
(:func:`.engine_urdf.dynamics_urdf`: no geometry, locked joints fixed, no joint limits, joint
damping = the diagonal of D₀) with ``URDF_USE_INERTIA_FROM_FILE`` (otherwise PyBullet
recomputes the inertias from the collision shapes) and a fixed base. The default velocity
motors are switched off, linear and angular link damping set to 0, and the input
G0 u − δ applied with ``TORQUE_CONTROL``, mapped to PyBullet's joint indices by name.
PyBullet integrates with semi-implicit Euler (time step dt / substeps).

When built, the plant runs :func:`isstrack_pin.plants.agreement.check_plant` (mass matrix from
``calculateMassMatrix``, gravity torque from ``calculateInverseDynamics`` at zero velocity
and acceleration, damping as PyBullet stores it) and refuses a mismatch above ``tolerance``
unless ``check=False``.
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from collections.abc import Iterator

import numpy as np
from numpy.typing import ArrayLike

from .._extras import require
from .._validation import Matrix, Vector, as_positive, as_vector
from ..exceptions import ModelError, SimulationError
from ..models.pinocchio_model import PinocchioModel
from .base import EnginePlant
from .engine_urdf import dynamics_urdf, require_urdf, validated_damping

__all__ = ["PyBulletPlant"]


@contextlib.contextmanager
def _silenced() -> Iterator[None]:
    """Send the C library's stdout (``b3Warning`` lines from the URDF importer) to /dev/null,
    so that machine-readable output (``--json``) stays clean. Errors still raise."""
    sys.stdout.flush()
    saved = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


class PyBulletPlant(EnginePlant):
    """A PyBullet multibody of the same robot, advanced by PyBullet's integrator.

    Args:
        model: the library model (from :func:`~isstrack_pin.load_robot`); D₀ diagonal.
        substeps: PyBullet steps per control period (time step dt / substeps).
        check: run the model-agreement check on construction.
        tolerance: largest relative error of M, gravity torque and damping accepted.
        urdf: the engine model as URDF text instead of the generated one (joints matched by
            name; its inertias and damping are then the file's).

    Attributes:
        check_report: the :class:`~isstrack_pin.plants.agreement.ModelCheckReport` of the
            construction check (None with ``check=False``).

    Raises:
        MissingExtraError: ``pybullet`` is not installed.
        ModelError: the joints do not match, D₀ is not diagonal, or the check fails.
    """

    def __init__(
        self,
        model: PinocchioModel,
        substeps: int = 1,
        check: bool = True,
        tolerance: float = 1e-8,
        urdf: str | None = None,
    ) -> None:
        p = require("pybullet", "pybullet")
        require_urdf(model)
        self._bind(model, substeps)
        self._p = p
        self.integrator = "semi-implicit Euler"
        self.damping_limit = 2.0  # PyBullet's joint damping is explicit in the velocity
        text = (
            dynamics_urdf(model, validated_damping(model), strip_static_inertia=False)
            if urdf is None
            else urdf
        )
        self._cid = p.connect(p.DIRECT)
        try:
            self._body = self._load(text)
            self._jid = self._map_joints()
            self._configure()
        except BaseException:
            self.close()
            raise
        self._dt: float | None = None
        self.tolerance = as_positive(tolerance, "tolerance")
        self.check_report = None
        if check:
            self._check_agreement("pybullet", "PyBullet", self.tolerance)

    def _load(self, text: str) -> int:
        p = self._p
        fd, path = tempfile.mkstemp(suffix=".urdf")
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                f.write(text)
            try:
                with _silenced():
                    return p.loadURDF(
                        path,
                        useFixedBase=True,
                        flags=p.URDF_USE_INERTIA_FROM_FILE,
                        physicsClientId=self._cid,
                    )
            except p.error as exc:
                raise ModelError(
                    f"PyBullet cannot load the robot ({self.model.info.source}): {exc}"
                ) from exc
        finally:
            os.unlink(path)

    def _map_joints(self) -> list[int]:
        p, b, cid = self._p, self._body, self._cid
        movable = {}
        for j in range(p.getNumJoints(b, physicsClientId=cid)):
            info = p.getJointInfo(b, j, physicsClientId=cid)
            if info[2] in (p.JOINT_REVOLUTE, p.JOINT_PRISMATIC):
                movable[info[1].decode("utf-8")] = j
            elif info[2] != p.JOINT_FIXED:
                raise ModelError(f"PyBullet joint {info[1]!r} is neither revolute nor prismatic")
        if sorted(movable) != sorted(self.joint_names):
            raise ModelError(
                f"the PyBullet model's joints ({', '.join(movable)}) are not the library "
                f"model's ({', '.join(self.joint_names)})"
            )
        self._dof_order = sorted(movable.values())  # PyBullet's q order: by joint index
        return [movable[n] for n in self.joint_names]

    def _configure(self) -> None:
        p, b, cid = self._p, self._body, self._cid
        g = np.asarray(self.model.model.gravity.linear, dtype=np.float64)
        p.setGravity(*g.tolist(), physicsClientId=cid)
        for link in range(-1, p.getNumJoints(b, physicsClientId=cid)):
            p.changeDynamics(b, link, linearDamping=0.0, angularDamping=0.0, physicsClientId=cid)
        p.setJointMotorControlArray(
            b, self._jid, p.VELOCITY_CONTROL, forces=[0.0] * self.nv, physicsClientId=cid
        )

    def close(self) -> None:
        if getattr(self, "_cid", None) is not None:
            try:
                self._p.disconnect(physicsClientId=self._cid)
            except self._p.error:
                pass
            self._cid = None

    # -- Plant ---------------------------------------------------------------------------
    def reset(self, q: ArrayLike, v: ArrayLike) -> None:
        q, v = self._checked_state(q, v)
        for i, j in enumerate(self._jid):
            self._p.resetJointState(
                self._body, j, float(q[i]), float(v[i]), physicsClientId=self._cid
            )

    def _states(self) -> list:
        return self._p.getJointStates(self._body, self._jid, physicsClientId=self._cid)

    @property
    def q(self) -> Vector:
        return np.array([s[0] for s in self._states()], dtype=np.float64)

    @property
    def v(self) -> Vector:
        return np.array([s[1] for s in self._states()], dtype=np.float64)

    def step(self, u: ArrayLike, dt: float, disturbance: ArrayLike | None = None) -> None:
        dt, force = self._held_force(self.q, u, dt, disturbance)
        p, cid = self._p, self._cid
        h = dt / self.substeps
        self._check_damping_step(self.q, h)
        if self._dt != h:
            p.setTimeStep(h, physicsClientId=cid)
            self._dt = h
        for _ in range(self.substeps):  # torques are consumed by each stepSimulation
            p.setJointMotorControlArray(
                self._body, self._jid, p.TORQUE_CONTROL, forces=force.tolist(), physicsClientId=cid
            )
            p.stepSimulation(physicsClientId=cid)
        q, v = self.q, self.v
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            raise SimulationError(
                f"the PyBullet state became non-finite (dt = {dt:g} s): the closed loop diverged"
            )

    # -- the engine's model terms (for the agreement check) ------------------------------
    def _engine_q(self, q: ArrayLike) -> tuple[list[float], list[int]]:
        q = as_vector(q, self.nv, "q")
        index = {j: i for i, j in enumerate(self._jid)}
        order = [index[j] for j in self._dof_order]  # engine position k ← library i
        return [float(q[i]) for i in order], order

    def engine_mass_matrix(self, q: ArrayLike) -> Matrix:
        """PyBullet's ``calculateMassMatrix`` in the library's joint order, (n, n)."""
        qe, order = self._engine_q(q)
        M = np.asarray(
            self._p.calculateMassMatrix(self._body, qe, physicsClientId=self._cid), dtype=float
        )
        out = np.empty_like(M)
        out[np.ix_(order, order)] = M
        return out

    def engine_gravity(self, q: ArrayLike) -> Vector:
        """``calculateInverseDynamics`` at zero velocity and acceleration, shape (n,)."""
        qe, order = self._engine_q(q)
        zero = [0.0] * self.nv
        tau = self._p.calculateInverseDynamics(
            self._body, qe, zero, zero, physicsClientId=self._cid
        )
        out = np.empty(self.nv)
        out[order] = tau
        return out

    def engine_damping(self, q: ArrayLike) -> Matrix:
        """The joint damping PyBullet holds (``getJointInfo``), as a diagonal matrix."""
        return np.diag(
            [
                float(self._p.getJointInfo(self._body, j, physicsClientId=self._cid)[6])
                for j in self._jid
            ]
        )
