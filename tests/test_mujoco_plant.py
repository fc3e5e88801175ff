"""MujocoPlant: the same robot in MuJoCo, compared step by step with the library's own plant."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from isstrack_pin import load_robot
from isstrack_pin.control.iss_controller import ISSTrackingController
from isstrack_pin.exceptions import (
    ConfigurationError,
    DefaultLockWarning,
    MissingExtraError,
    ModelError,
)
from isstrack_pin.plants import ModelPlant
from isstrack_pin.plants.engine_urdf import dynamics_urdf
from isstrack_pin.plants.mujoco_plant import MujocoPlant, mujoco_urdf
from isstrack_pin.trajectories import SinusoidTrajectory

pytest.importorskip("mujoco")  # part of the test extra; absent only outside CI

D_PANDA = [0.3, 0.5, 0.2, 0.4, 0.1, 0.2, 0.05]  # N·m·s/rad, exercises the damping


def open_loop(plant, model, u_seq, h, q0, v0=None, disturbance=None):
    plant.reset(q0, np.zeros(model.nv) if v0 is None else v0)
    for u in u_seq:
        plant.step(u, h, disturbance)
    return plant.q, plant.v


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda", damping=D_PANDA, input_matrix=np.diag(np.linspace(0.8, 1.4, 7)))


def test_generated_urdf_is_dynamics_only(panda):
    xml = mujoco_urdf(panda)
    assert "<visual" not in xml and "<collision" not in xml and "<mesh" not in xml
    assert 'fusestatic="false"' in xml and 'balanceinertia="false"' in xml
    # the locked fingers are fixed joints: MuJoCo sees the 7 arm joints only
    plant = MujocoPlant(panda)
    assert plant.mj_model.nv == 7
    np.testing.assert_array_equal(plant.mj_model.dof_damping[plant._dofadr], D_PANDA)
    assert not plant.mj_model.dof_frictionloss.any() and not plant.mj_model.dof_armature.any()
    np.testing.assert_allclose(plant.mj_model.opt.gravity, [0, 0, -9.81])
    assert plant.check_report.worst < 1e-12


def test_rk4_matches_the_model_plant_with_damping_input_matrix_and_disturbance(panda):
    """Same held inputs → same trajectory to integrator accuracy (RK4 on both sides)."""
    rng = np.random.default_rng(3)
    u_seq = rng.normal(scale=3.0, size=(200, 7))
    q0 = panda.neutral() + rng.uniform(-0.5, 0.5, 7)
    v0 = rng.normal(size=7)
    delta = rng.normal(size=7)
    q_mj, v_mj = open_loop(MujocoPlant(panda, "RK4", substeps=2), panda, u_seq, 1e-3, q0, v0, delta)
    q_ref, v_ref = open_loop(ModelPlant(panda, "rk4", 8), panda, u_seq, 1e-3, q0, v0, delta)
    assert np.abs(q_ref - q0).max() > 0.05  # it moved
    np.testing.assert_allclose(q_mj, q_ref, atol=1e-9)
    np.testing.assert_allclose(v_mj, v_ref, atol=1e-7)
    # a wrong damping would show: the undamped plant ends elsewhere
    undamped = load_robot("panda", input_matrix=panda.input_matrix(q0))
    q_u, _ = open_loop(ModelPlant(undamped, "rk4", 8), undamped, u_seq, 1e-3, q0, v0, delta)
    assert np.abs(q_u - q_ref).max() > 1e-4


@pytest.mark.parametrize("integrator", ["implicit", "implicitfast", "Euler"])
def test_first_order_integrators_are_close_to_rk4(panda, integrator):
    rng = np.random.default_rng(4)
    u_seq = rng.normal(scale=3.0, size=(200, 7))
    q0 = panda.neutral() + 0.3
    q_1, _ = open_loop(MujocoPlant(panda, integrator, 4), panda, u_seq, 1e-3, q0)
    q_ref, _ = open_loop(ModelPlant(panda, "rk4", 4), panda, u_seq, 1e-3, q0)
    err = np.abs(q_1 - q_ref).max()
    assert 1e-9 < err < 1e-3  # first order: visibly different, yet close


def test_closed_loop_through_mujoco_equals_the_pinocchio_plant(get_model):
    """The ISS controller at 1 kHz on UR5, 0.3 s: MuJoCo RK4 and ModelPlant agree."""
    model = get_model("ur5")
    centre = model.neutral()
    centre[1], centre[2] = -1.0, 1.5
    ref = SinusoidTrajectory(centre, 0.3, 0.25, phase=np.linspace(0, np.pi, 6))
    q0 = ref.evaluate(0.0)[0] + 0.2
    runs = []
    for plant in (MujocoPlant(model), ModelPlant(model, "rk4", 4)):
        ctrl = ISSTrackingController(model, ref, kappa=5.0)
        ctrl.reset(0.0, q0)
        plant.reset(q0, np.zeros(6))
        for k in range(300):
            plant.step(ctrl.step(k * 1e-3, plant.q), 1e-3)
        runs.append(plant.q)
    assert np.abs(runs[1] - q0).max() > 0.01
    np.testing.assert_allclose(runs[0], runs[1], atol=1e-9)


def test_fused_static_links_are_refused(pybullet_panda):
    """MuJoCo's default fusestatic drops panda_link8's inertia (pybullet_data's Panda): the
    check on construction refuses the model, check=False builds it anyway."""
    xml = mujoco_urdf(pybullet_panda).replace('fusestatic="false"', 'fusestatic="true"')
    with pytest.raises(ModelError, match="mass_matrix"):
        MujocoPlant(pybullet_panda, xml=xml)
    plant = MujocoPlant(pybullet_panda, xml=xml, check=False)
    assert plant.check_report is None
    MujocoPlant(pybullet_panda)  # the generated model passes


@pytest.fixture(scope="module")
def pybullet_panda():
    pybullet_data = pytest.importorskip("pybullet_data")
    path = Path(pybullet_data.getDataPath()) / "franka_panda" / "panda.urdf"
    with pytest.warns(DefaultLockWarning, match="panda_finger_joint1"):  # fingers locked
        return load_robot(path)


def test_bad_input(panda, get_model, monkeypatch):
    with pytest.raises(ConfigurationError, match="integrator"):
        MujocoPlant(panda, "rk45")
    with pytest.raises(ConfigurationError, match="substeps"):
        MujocoPlant(panda, substeps=0)
    coupled = load_robot("two_link_vertical", damping=[[1.0, 0.2], [0.2, 1.0]])
    with pytest.raises(ModelError, match="not diagonal"):
        MujocoPlant(coupled)
    with pytest.raises(ConfigurationError, match="load_robot"):
        MujocoPlant(get_model("paper_arm"))
    other = dynamics_urdf(get_model("ur5"), None, {"angle": "radian"})
    with pytest.raises(ModelError, match="joints"):
        MujocoPlant(panda, xml=other)
    monkeypatch.setitem(sys.modules, "mujoco", None)
    with pytest.raises(MissingExtraError, match=r"isstrack_pin\[mujoco\]"):
        MujocoPlant(panda)


def test_simulate_sampled_through_mujoco(get_model):
    """The README scenario for 1 s through simulate_sampled: RK4 agrees with the Pinocchio
    plant to 1e-8 in ‖q_e‖, MuJoCo's Euler within the issue's 5 % (first order, 1 ms)."""
    from isstrack_pin.simulation.sample_and_hold import simulate_sampled

    model = get_model("panda")
    centre = model.neutral()
    centre[3] = -2.0
    ref = SinusoidTrajectory(centre, 0.3, 0.25, phase=np.linspace(0, np.pi, 7))

    def run(plant):
        ctrl = ISSTrackingController(model, ref, kappa=5.0)
        q0 = ref.evaluate(0.0)[0] + 0.2
        return simulate_sampled(
            ctrl, q0=q0, p0=np.zeros(7), t_span=(0.0, 1.0), rate=1000.0, plant=plant
        ).qe_norm

    base = run(ModelPlant(model, "rk4", 4))
    assert base[-1] < 0.6 * base[0]  # it converges
    rel = {}
    for integrator in ("RK4", "Euler"):
        with MujocoPlant(model, integrator) as plant:
            rel[integrator] = np.abs(run(plant) - base).max() / base.max()
    assert rel["RK4"] < 1e-8
    assert 1e-6 < rel["Euler"] < 0.05


def test_divergence_is_an_error_not_a_silent_reset(panda, tmp_path, monkeypatch):
    """MuJoCo resets an unstable state to qpos0 by default and logs to MUJOCO_LOG.TXT in the
    working directory; the plant disables the reset, keeps the log out and raises."""
    from isstrack_pin.exceptions import SimulationError

    monkeypatch.chdir(tmp_path)
    plant = MujocoPlant(panda, "Euler")
    assert plant.mj_model.opt.disableflags & int(plant._mj.mjtDisableBit.mjDSBL_AUTORESET)
    plant.reset(panda.neutral(), np.zeros(7))
    with pytest.raises(SimulationError, match=r"diverged.*MuJoCo: Nan, Inf or huge"):
        for _ in range(5):
            plant.step(np.full(7, 1e300), 1e-3)
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
    assert plant._mj.get_mju_user_warning() is None  # MuJoCo's handler restored


# -- MJCF robots: the file compiled by MuJoCo, only our torque acting -------------------------

ARM_HAND = Path(__file__).parent / "data" / "mjcf_arm_hand.xml"


def quiet_load(path, **kwargs):
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_robot(path, **kwargs)


@pytest.fixture(scope="module")
def arm_hand():
    return quiet_load(ARM_HAND)


def test_mjcf_plant_is_the_file_with_the_hand_welded(arm_hand):
    """The locked hand joints and the free target are deleted (welded at qpos0), with the
    equality, the tendon and the claw actuator that used them; the arm's position servos
    stay in the file but are switched off."""
    import mujoco

    with MujocoPlant(arm_hand) as plant:
        m = plant.mj_model
        assert m.njnt == m.nv == 3 and m.neq == 0 and m.ntendon == 0
        assert [m.actuator(a).name for a in range(m.nu)] == ["yaw", "shoulder", "elbow"]
        assert m.opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_ACTUATION)
        assert plant.check_report.passed(1e-12), plant.check_report.summary()


def _undo(plant, what: str, value) -> None:
    """Put back into the plant's MuJoCo model what the plant switches off."""
    import mujoco

    m = plant.mj_model
    if what == "actuation":
        m.opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_ACTUATION)
    elif what == "gravcomp":
        m.body_gravcomp[:] = value


def test_the_check_catches_servos_and_gravity_compensation(arm_hand, tmp_path):
    """The file's kp = 200, kv = 20 position servos, or a gravcomp body, acting in the plant
    change neither M, nor ∇V, nor D0 — only the applied force, which the check compares: it
    fails without the plant's fix and passes with it."""
    from isstrack_pin.plants.agreement import check_plant

    with MujocoPlant(arm_hand, check=False) as plant:
        assert check_plant(arm_hand, plant).passed(1e-12)
        _undo(plant, "actuation", None)
        report = check_plant(arm_hand, plant)
    assert report.errors["applied_force"] > 0.1, report.summary()
    assert max(report.errors[k] for k in ("mass_matrix", "gravity", "damping")) < 1e-12
    text = ARM_HAND.read_text(encoding="utf-8").replace(
        'meshdir="meshes"', f'meshdir="{ARM_HAND.parent / "meshes"}"'
    )
    path = tmp_path / "gravcomp.xml"
    path.write_text(
        text.replace(
            '<body name="link3" pos="0.4 0 0"', '<body name="link3" pos="0.4 0 0" gravcomp="1"'
        )
    )
    model = quiet_load(path)
    with MujocoPlant(model, check=False) as plant:
        assert check_plant(model, plant).passed(1e-12)
        import mujoco

        _undo(plant, "gravcomp", mujoco.MjModel.from_xml_path(str(path)).body_gravcomp)
        assert plant.mj_model.body_gravcomp.sum() == 1.0
        report = check_plant(model, plant)
    assert report.errors["applied_force"] > 1e-2 and report.errors["gravity"] < 1e-12


def test_the_check_catches_a_gear_ratio(tmp_path):
    """A plant that sent u through the file's gear-2 motors (ctrl = u) instead of
    qfrc_applied would apply 2u: the applied-force check sees it."""
    from isstrack_pin.plants.agreement import check_plant

    text = (Path(__file__).parent / "data" / "two_link_vertical.xml").read_text()
    motors = '<actuator><motor joint="joint1" gear="2"/><motor joint="joint2" gear="2"/></actuator>'
    path = tmp_path / "geared.xml"
    path.write_text(text.replace("</worldbody>", "</worldbody>" + motors))
    model = load_robot(path)

    class ThroughActuators(MujocoPlant):
        def _apply(self, d, force):
            d.qfrc_applied[:] = 0.0
            d.ctrl[:] = force

    with ThroughActuators(model, check=False) as plant:
        _undo(plant, "actuation", None)
        report = check_plant(model, plant)
    assert report.errors["applied_force"] > 0.1, report.summary()
    with MujocoPlant(model) as plant:
        assert plant.check_report.passed(1e-12)


def test_mjcf_locked_joint_with_ref_is_welded_where_the_library_locks_it():
    """Locking the shoulder (ref = 20°): MuJoCo welds its body at qpos0 and the library's
    reduced model locks it there too — the engine's tool is where the library's is."""
    import mujoco

    arm = quiet_load(ARM_HAND, locked_joints=("shoulder",))
    q = np.array([0.4, -0.7])
    with MujocoPlant(arm) as plant:
        assert plant.check_report.passed(1e-12), plant.check_report.summary()
        d = plant._at(q)
        tool = mujoco.mj_name2id(plant.mj_model, mujoco.mjtObj.mjOBJ_BODY, "tool")
        np.testing.assert_allclose(arm.frame_position(q, "tool"), d.xpos[tool], atol=1e-12)


def _run(tmp_path, robot: Path, plant: str, out: str, *extra: str) -> np.ndarray:
    from cli_support import read_csv

    from isstrack_pin.cli import main

    argv = ["run", str(robot), "--control-rate", "1000", "--plant", plant, "--t-end", "1",
            "--no-plots", "--no-html", "-q", "--out", str(tmp_path / out), *extra]  # fmt: skip
    assert main(argv) == 0
    head, rows = read_csv(tmp_path / out / "trajectory.csv")
    return rows[:, head.index("qe_norm")]


def test_mjcf_arm_with_hand_closed_loop_mujoco_equals_pinocchio(tmp_path):
    """The done-when item: the 1 kHz closed loop through --plant mujoco ends within 1e-3
    (relative) of --plant pinocchio (measured: 1.4e-11 at the end, 1.4e-10 at most; with the
    file's servos acting, as before the fix, the issue measured 0.43 rad against 5e-4 on a
    similar file)."""
    mj = _run(tmp_path, ARM_HAND, "mujoco", "mj")
    ref = _run(tmp_path, ARM_HAND, "pinocchio", "pin")
    assert ref[-1] < 0.5 * ref[0]  # it tracks
    assert abs(mj[-1] - ref[-1]) <= 1e-3 * ref[-1]
    assert np.abs(mj - ref).max() <= 1e-3 * ref.max()


def test_mjcf_closed_loop_with_the_servos_on_is_far_off(arm_hand):
    """What the check prevents: the same loop with the file's servos acting next to our
    torque (actuation switched back on) ends far from the library's plant."""
    from isstrack_pin.simulation.sample_and_hold import simulate_sampled

    ref = SinusoidTrajectory(arm_hand.neutral() + 0.3, 0.3, 0.25)
    q0 = ref.evaluate(0.0)[0] + 0.1

    def run(plant):
        ctrl = ISSTrackingController(arm_hand, ref, kappa=5.0)
        res = simulate_sampled(ctrl, q0=q0, p0=np.zeros(3), t_span=(0.0, 0.5), rate=1000.0,
                               plant=plant)  # fmt: skip
        return res.qe_norm[-1]

    base = run(ModelPlant(arm_hand, "rk4", 4))
    with MujocoPlant(arm_hand) as plant:
        assert abs(run(plant) - base) < 1e-6 * max(base, 1e-3)
    with MujocoPlant(arm_hand, check=False) as plant:
        _undo(plant, "actuation", None)
        assert run(plant) > 10 * base
