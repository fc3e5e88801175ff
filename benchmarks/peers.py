"""What a user could run instead of the library's ``step(t, q)``: the peers of issue 20.

Each peer is a function of no arguments that makes one control step on the next of the
benchmark's recorded 1 kHz samples, so that :func:`run.timings` can interleave it with the
library's ``step``:

* ``crba_gravity_eigh``: Pinocchio's CRBA, generalised gravity and ``numpy.linalg.eigh`` of M,
  what the position-only step cannot avoid (the floor of issue 20; issue 11's floor adds the n
  Coriolis matrices the library no longer calls);
* ``computed_torque``: τ = RNEA(q, q̇, q̈_d + K_d(q̇_d − q̇) + K_p(q_d − q)), plain Python on
  Pinocchio;
* ``pd_gravity``: τ = K_p(q_d − q) + K_d(q̇_d − q̇) + g(q), plain Python on Pinocchio;
* with ``pydrake`` installed (``pip install "isstrack_pin[bench]"``), on the Panda only:
  ``drake_idc``, one step of Drake's ``InverseDynamicsController`` (estimated and desired
  state written into the fixed inputs, the control output evaluated), and
  ``drake_mass_gravity_eigh``, Drake's ``CalcMassMatrix`` + ``CalcGravityGeneralizedForces``
  + ``numpy.linalg.eigh``.

The two laws and Drake's controller need the velocity q̇, which the library's controller does
not get: they are given the measured signal's exact derivative, and the reference (q_d, q̇_d,
q̈_d) is formed before the timing, as the measured q is for ``step``.

Drake parses the same URDF the library loaded, with the library's locked joints (the Panda's
fingers) made ``fixed`` at zero, where the library locks them, the root link welded to the
world (Pinocchio's fixed base) and one actuator per remaining joint. Before anything is timed,
:func:`drake_agreement` checks that Drake's M(q) and gravity equal Pinocchio's to 1e-12 at
random configurations, in Pinocchio's joint order (Drake's position indices are looked up by
joint name), and that the controller's torque, by the route that is timed, equals the
computed-torque law plus the URDF's joint damping D₀q̇ (which Drake applies) on consecutive
samples; if either fails, the Drake peers are not timed.
"""

from __future__ import annotations

import importlib.metadata
from collections.abc import Callable
from xml.etree import ElementTree

import numpy as np
import pinocchio as pin

__all__ = [
    "AGREEMENT_TOL",
    "LAW_TOL",
    "DrakePanda",
    "drake_agreement",
    "drake_peers",
    "pinocchio_peers",
]

#: Drake's M(q) and gravity must equal Pinocchio's to this (absolute, N·m and kg·m²).
AGREEMENT_TOL = 1e-12

#: Drake's controller torque must equal the computed-torque law + D₀q̇ to this (N·m; the
#: torques are up to ~100 N·m, so this is ~1e-12 relative).
LAW_TOL = 1e-10

#: Gains of the velocity-feedback peers (1/s², 1/s): a critically damped 10 rad/s loop.
KP, KD = 100.0, 20.0


def _cycle(items: list) -> Callable[[], object]:
    """A function returning the next item of ``items`` at each call, cyclically."""
    k = [0]
    size = len(items)

    def nxt():
        k[0] = (k[0] + 1) % size
        return items[k[0]]

    return nxt


def pinocchio_peers(
    model: pin.Model, samples: list[tuple[np.ndarray, ...]]
) -> dict[str, Callable[[], None]]:
    """The floor and the two velocity-feedback laws on Pinocchio.

    ``samples`` are (q, q̇, q_d, q̇_d, q̈_d) tuples of shape (n,) each, formed before the
    timing; every call uses the next one."""
    data = model.createData()
    nxt = _cycle(samples)

    def crba_gravity_eigh():
        q = nxt()[0]
        M = pin.crba(model, data, q)
        pin.computeGeneralizedGravity(model, data, q)
        np.linalg.eigh(M)

    def computed_torque():
        q, v, q_d, v_d, a_d = nxt()
        return pin.rnea(model, data, q, v, a_d + KD * (v_d - v) + KP * (q_d - q))

    def pd_gravity():
        q, v, q_d, v_d, _ = nxt()
        return KP * (q_d - q) + KD * (v_d - v) + pin.computeGeneralizedGravity(model, data, q)

    return {
        "crba_gravity_eigh": crba_gravity_eigh,
        "computed_torque": computed_torque,
        "pd_gravity": pd_gravity,
    }


def _drake_urdf(urdf_path: str, locked: tuple[str, ...]) -> tuple[str, str]:
    """The URDF text Drake parses (locked joints ``fixed`` at zero, no meshes, no
    transmissions, no ``safety_controller``, which Drake warns about) and the root link."""
    root = ElementTree.parse(urdf_path).getroot()
    for e in root.findall("transmission"):
        root.remove(e)
    for link in root.findall("link"):
        for tag in ("visual", "collision"):
            for e in link.findall(tag):
                link.remove(e)
    for joint in root.findall("joint"):
        for e in joint.findall("safety_controller"):
            joint.remove(e)
        if joint.get("name") in locked:  # the library locks these at q = 0: the joint origin
            joint.set("type", "fixed")
            for tag in ("limit", "mimic", "dynamics", "axis"):
                for e in joint.findall(tag):
                    joint.remove(e)
    children = {j.find("child").get("link") for j in root.findall("joint")}  # type: ignore[union-attr]
    roots = [link.get("name") for link in root.findall("link") if link.get("name") not in children]
    if len(roots) != 1:
        raise ValueError(f"{urdf_path}: expected one root link, found {roots}")
    return ElementTree.tostring(root, encoding="unicode"), str(roots[0])


class DrakePanda:
    """The library's robot as a Drake ``MultibodyPlant`` (see the module docstring).

    ``order[i]`` is Drake's position (and velocity) index of Pinocchio's i-th coordinate."""

    def __init__(self, robot) -> None:
        from pydrake.multibody.parsing import Parser
        from pydrake.multibody.plant import MultibodyPlant

        info = robot.info
        if info.urdf_path is None:
            raise ValueError(f"{info.source}: no URDF file to give Drake")
        text, base = _drake_urdf(info.urdf_path, tuple(info.locked_joints))
        plant = MultibodyPlant(0.0)
        Parser(plant).AddModelsFromString(text, "urdf")
        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(base))
        names = list(robot.model.names)[1:]
        for name in names:
            plant.AddJointActuator(f"{name}_actuator", plant.GetJointByName(name))
        plant.Finalize()
        self.plant = plant
        self.n = plant.num_positions()
        if self.n != robot.nv or plant.num_velocities() != robot.nv:
            raise ValueError(f"Drake has {self.n} positions, the library {robot.nv}")
        joints = [plant.GetJointByName(name) for name in names]
        self.order = np.array([j.position_start() for j in joints])
        if any(j.velocity_start() != j.position_start() for j in joints):
            raise ValueError("Drake's position and velocity orders differ")
        self.context = plant.CreateDefaultContext()

    def to_drake(self, x: np.ndarray) -> np.ndarray:
        """A vector in Pinocchio's order, in Drake's."""
        out = np.empty(self.n)
        out[self.order] = x
        return out

    def mass_and_gravity(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(M(q), g(q)) in Pinocchio's order and sign (Drake's τ_g is −g)."""
        self.plant.SetPositions(self.context, self.to_drake(q))
        M = self.plant.CalcMassMatrix(self.context)
        g = -self.plant.CalcGravityGeneralizedForces(self.context)
        return M[np.ix_(self.order, self.order)], g[self.order]


def drake_agreement(robot, drake: DrakePanda, count: int = 50, seed: int = 0) -> float:
    """The largest |M_Drake − M_Pinocchio| and |g_Drake − g_Pinocchio| over ``count`` random
    configurations, uniform within the joint limits."""
    model, data = robot.model, robot.model.createData()
    rng = np.random.default_rng(seed)
    worst = 0.0
    for _ in range(count):
        q = rng.uniform(model.lowerPositionLimit, model.upperPositionLimit)
        M, g = drake.mass_and_gravity(q)
        worst = max(
            worst,
            float(np.abs(M - pin.crba(model, data, q)).max()),
            float(np.abs(g - pin.computeGeneralizedGravity(model, data, q)).max()),
        )
    return worst


def drake_peers(
    robot, samples: list[tuple[np.ndarray, ...]]
) -> tuple[dict[str, Callable[[], None]], dict]:
    """Drake's ``InverseDynamicsController`` step and mass matrix + gravity + ``eigh``.

    Returns (functions, info); the functions are empty when pydrake is not installed or when
    Drake's M and gravity differ from Pinocchio's by more than :data:`AGREEMENT_TOL` (``info``
    says which, with the measured difference and Drake's version)."""
    try:
        import pydrake  # noqa: F401  (the check that it is installed)
        from pydrake.systems.controllers import InverseDynamicsController
    except ImportError:
        return {}, {"timed": False, "reason": 'pydrake not installed (pip install ".[bench]")'}
    drake = DrakePanda(robot)
    worst = drake_agreement(robot, drake)
    version = importlib.metadata.version("drake")
    info = {"drake": version, "agreement": worst, "tolerance": AGREEMENT_TOL}
    if not worst <= AGREEMENT_TOL:
        reason = f"Drake's M/gravity differ from Pinocchio's by {worst:.1e} > {AGREEMENT_TOL:g}"
        return {}, {**info, "timed": False, "reason": reason}
    n = drake.n
    ctrl = InverseDynamicsController(
        drake.plant,
        kp=np.full(n, KP),
        ki=np.zeros(n),
        kd=np.full(n, KD),
        has_reference_acceleration=False,
    )
    context = ctrl.CreateDefaultContext()
    # the inputs are fixed once; each step writes the new states into them in place. Through
    # GetMutableData, which tells the context that the inputs changed (a vector kept from an
    # earlier GetMutableData would not, and Eval would return the cached torque), this is
    # about 40 % faster than FixValue at every step, and gives the same torque
    zero = np.zeros(2 * n)
    estimated = ctrl.get_input_port_estimated_state().FixValue(context, zero)
    desired = ctrl.get_input_port_desired_state().FixValue(context, zero)
    control = ctrl.get_output_port_control()
    # the states in Drake's order, formed before the timing
    states = [
        (
            np.concatenate([drake.to_drake(q), drake.to_drake(v)]),
            np.concatenate([drake.to_drake(q_d), drake.to_drake(v_d)]),
        )
        for q, v, q_d, v_d, _ in samples
    ]
    nxt_state = _cycle(states)
    nxt_q = _cycle([s[0][:n] for s in states])
    plant, plant_context = drake.plant, drake.context

    def control_step(x, x_d):
        estimated.GetMutableData().get_mutable_value().SetFromVector(x)
        desired.GetMutableData().get_mutable_value().SetFromVector(x_d)
        return control.Eval(context)

    def drake_idc():
        return control_step(*nxt_state())

    def drake_mass_gravity_eigh():
        plant.SetPositions(plant_context, nxt_q())
        M = plant.CalcMassMatrix(plant_context)
        plant.CalcGravityGeneralizedForces(plant_context)
        np.linalg.eigh(M)

    # the controller's torque, by the timed route, is the computed-torque law (with q̈_d = 0)
    # plus the URDF's joint damping D₀q̇, which Drake applies and Pinocchio's RNEA does not:
    # check it on consecutive samples (a stale cached torque would fail)
    data, damping = robot.model.createData(), np.asarray(robot.model.damping)
    law_gap = 0.0
    for (q, v, q_d, v_d, _), (x, x_d) in zip(samples[:20], states, strict=False):
        got = np.asarray(control_step(x, x_d))[drake.order]
        tau = pin.rnea(robot.model, data, q, v, KD * (v_d - v) + KP * (q_d - q)) + damping * v
        law_gap = max(law_gap, float(np.abs(got - tau).max()))
    info["idc_vs_computed_torque"] = law_gap
    if not law_gap <= LAW_TOL:
        reason = f"Drake's controller differs from the computed-torque law by {law_gap:.1e} N·m"
        return {}, {**info, "timed": False, "reason": reason}
    funcs = {"drake_idc": drake_idc, "drake_mass_gravity_eigh": drake_mass_gravity_eigh}
    return funcs, {**info, "timed": True}
