"""MJCF (MuJoCo XML) robots through MuJoCo's own compiler, with the URDF path's guarantees.

:func:`~isstrack_pin.load_robot` dispatches here when the file's root element is
``<mujoco>``; it needs the ``mujoco`` extra (without it: ``MissingExtraError`` naming it).
MuJoCo compiles the file (:mod:`.spec`) and the library's Pinocchio model is built from
the compiled ``MjModel`` (:mod:`.build`), so that everything MuJoCo derives is
MuJoCo's by construction, not re-parsed.

**Supported**, as MuJoCo compiles it: ``<default>`` classes and ``childclass``, ``angle``
units, ``fromto`` geoms, geom-derived masses and inertias (mesh-only geoms too), explicit
``<inertial>``\\ s, ``settotalmass`` and the other compiler options; hinge and slide joints
with their ``ref`` (q is MuJoCo's ``qpos``), ``range`` only where MuJoCo limits the joint
(unlimited: ±inf), ``armature`` and ``damping`` (plus gear² × the rotor ``armature`` and
``damping`` of an actuator on that joint), several joints in one body (one coordinate each),
bodies without joints (welded to their parent), ``<option gravity>`` (zero when the file
disables gravity); effort limits (``torque_limits="urdf"``) from a joint's
``actuatorfrcrange``, else from its actuator's ``forcerange`` × gear.

**Locked by default** (:mod:`.default_locks`, a :class:`~isstrack_pin.exceptions.DefaultLockWarning`
names them; ``default_locks=False`` keeps them): gripper-like joints (names, short-stroke end
slides) and hand joints coupled by ``<equality>``, tendons or springs. A locked joint is fixed
at ``qpos0``, the pose the file is written in (its ``ref``, 0 unless given): that is where
MuJoCo welds a body whose joint is deleted, which the MuJoCo plant does.

**Refused** with one line: a free or ball joint in the robot; a joint spring
(``stiffness``) on a joint that is not locked (not part of V(q)); an active equality that
couples joints that are not locked, closes a loop (``connect``/``weld``) through them or ties
the robot to another body; a tendon with stiffness, damping or armature on such joints;
nonlinear damping; rotor armature or damping on a multi-joint transmission; a file MuJoCo
rejects; no joint at all.

**Ignored** with one :class:`~isstrack_pin.exceptions.MJCFWarning` line each: other moving body
trees
(objects, targets: the robot is the first fixed-base tree with a joint), friction loss
(named per joint), gravity compensation (``gravcomp``; the model has the full gravity),
fluid forces, and the file's actuators: the input u is the generalised joint force with
G0 = I unless ``input_matrix`` is given, whatever the file's gear, gains or servos. A file
whose actuators do not drive every joint (acrobot, cartpole) says so in one line: the
library's model is fully actuated (eq (1) needs G0 invertible). Inactive equalities,
sensors, cameras, lights, contacts and joint limits' softness play no part.
"""

from .loader import is_mjcf, load_mjcf
from .visual import visual_model

__all__ = ["is_mjcf", "load_mjcf", "visual_model"]
