"""The second-order sampled-data step of the ISS controller (isstrack_pin.control.sampled_step,
its stiffness number in isstrack_pin.control.stiffness).

Plants are integrated outside the controller's formulas (ModelPlant: Pinocchio's ABA with RK4
or semi-implicit Euler, the scheme of MuJoCo and PyBullet)."""

from __future__ import annotations

import math
import os
import re
import warnings

import numpy as np
import pytest

from isstrack_pin import load_robot, reparametrize
from isstrack_pin.control.iss_controller import ISSTrackingController
from isstrack_pin.control.sampled_step import LOOP_STIFFNESS_THRESHOLD
from isstrack_pin.control.stiffness import (
    STIFFNESS_LIMIT,
    STIFFNESS_THRESHOLD,
    damping_rate,
    max_stable_kappa,
    sampled_stiffness,
)
from isstrack_pin.exceptions import (
    ControllerError,
    DefaultLockWarning,
    IsstrackWarning,
    PlantIntegrationWarning,
    SampledLoopStiffnessWarning,
    SampledPeriodTooLongError,
)
from isstrack_pin.geometry.momentum import momentum_geometry
from isstrack_pin.geometry.prediction import predicted_geometry
from isstrack_pin.models import PAPER_P
from isstrack_pin.plants import ModelPlant
from isstrack_pin.trajectories import PaperTrajectory, SinusoidTrajectory

P0 = np.array([-1.0, 2.0])


@pytest.fixture(scope="module")
def arm():
    return reparametrize(load_robot("two_link_vertical", gravity=9.8), PAPER_P)


@pytest.fixture(scope="module")
def kuka():
    pybullet_data = pytest.importorskip("pybullet_data")
    return load_robot(os.path.join(pybullet_data.getDataPath(), "kuka_iiwa/model.urdf"))


def run_loop(ctrl, plant, q0, v0, rate, t_end, record=None, **reset):
    """reset + step once per sample, torque held over the period (a hand-written loop)."""
    plant.reset(q0, v0)
    ctrl.reset(0.0, plant.q, **reset)
    h = 1.0 / rate
    n = round(t_end * rate)
    for k in range(n + 1):
        t = k * h
        u = ctrl.step(t, plant.q)
        if record is not None:
            record(t, plant, ctrl)
        if k < n:
            plant.step(u, h)
    return plant


def paper_error(arm, rate, integrator="rk4", substeps=4):
    """Largest ‖q_e‖ over 8–10 s of section 5.1's scenario (κ = 1) in the sampled loop."""
    ctrl = ISSTrackingController(arm, PaperTrajectory(), kappa=1.0)
    ref = PaperTrajectory()
    worst = [0.0]

    def record(t, plant, ctrl):
        if t >= 8.0 - 1e-9:
            worst[0] = max(worst[0], float(np.linalg.norm(plant.q - ref.evaluate(t)[0])))

    v0 = np.linalg.solve(arm.mass_matrix(np.zeros(2)), P0)
    plant = ModelPlant(arm, integrator, substeps=substeps)
    run_loop(ctrl, plant, np.zeros(2), v0, rate, 10.0, record, p_hat0=np.zeros(2))
    return worst[0]


@pytest.mark.parametrize(("rate", "integrator"), [(1000, "rk4"), (500, "rk4")])
def test_paper_scenario_sampled_error_matches_the_continuous_loop(arm, rate, integrator):
    # issue 10's target: ≤ 5e-5 (continuous loop 2.4e-5; the first-order step gave 1.3e-3).
    # An accurate plant: a semi-implicit Euler plant is itself off by ~1e-3 here.
    assert paper_error(arm, rate, integrator) <= 5e-5


def kuka_run(kuka, kappa, rate, t_end, integrator="semi-implicit-euler", scheme="heun"):
    """The KUKA iiwa loop; Heun's scheme by default (these tests are about its limit)."""
    qc = kuka.neutral()
    qc[1], qc[3] = 0.5, -1.0
    ref = SinusoidTrajectory(qc, 0.3, 0.25)
    ctrl = ISSTrackingController(kuka, ref, kappa=kappa, sampled_scheme=scheme)
    plant = ModelPlant(kuka, integrator, substeps=1)  # one semi-implicit step per ms, as engines
    qe = []
    run_loop(
        ctrl,
        plant,
        qc + 0.1,
        np.zeros(kuka.nv),
        rate,
        t_end,
        lambda t, p, c: qe.append(np.linalg.norm(p.q - ref.evaluate(t)[0])),
    )
    return ctrl, np.array(qe)


def test_stiff_kuka_converges_at_kappa_20_and_1khz_with_a_semi_implicit_plant(kuka):
    lam_min = momentum_geometry(kuka, kuka.neutral()).eigenvalues[0]
    assert 5e-4 < lam_min < 2e-3  # the stiff arm of the issue (≈ 9e-4)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ctrl, qe = kuka_run(kuka, 20.0, 1000, 3.0)
    # the first-order step blew up within 10 ms here (φ → 3e5); now it converges
    assert np.all(np.isfinite(qe))
    assert qe[-1] < 0.05 < qe[0]
    assert qe[-1] < qe[len(qe) // 2] < qe[0]
    assert ctrl.last.stiffness < STIFFNESS_LIMIT
    # κ = 20 at 1 kHz is close to the limit: it warns, once
    stiff = [w for w in caught if issubclass(w.category, SampledLoopStiffnessWarning)]
    assert len(stiff) == 1
    # here the damping alone is under the threshold (h·λ_max(D) ≈ 0.56): lower κ, or the rate
    text = str(stiff[0].message)
    z = float(re.search(r"λ_max\(D\)\) = ([0-9.e+-]+) exceeds", text).group(1))
    assert "lower κ (≤ " in text and "joint damping alone" not in text
    assert f"at least {z * 1000 / STIFFNESS_THRESHOLD:.3g} Hz" in text


def test_the_exponential_scheme_runs_the_stiff_kuka_where_heun_cannot(kuka):
    # the default scheme at κ = 20 and 1 kHz (Heun warns there, above) converges without the
    # observer's stiffness warning (100 Hz against a 1 kHz plant: tests/test_exponential.py;
    # this semi-implicit plant stepped once per 10 ms is itself unstable)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ctrl, qe = kuka_run(kuka, 20.0, 1000, 3.0, scheme="exponential")
    assert np.all(np.isfinite(qe)) and qe[-1] < 0.05 < qe[0]
    assert not [w for w in caught if "φλ_max(T)" in str(w.message)]
    assert ctrl.last.stiffness > 1.0  # Heun's stiffness number, past its warning threshold


def test_too_slow_a_loop_warns_then_raises_naming_the_sample_period(kuka):
    # (both categories matched: pytest.warns re-emits what it does not match)
    with pytest.warns((SampledLoopStiffnessWarning, PlantIntegrationWarning)) as record:
        with pytest.raises(SampledPeriodTooLongError) as err:
            kuka_run(kuka, 20.0, 100, 1.0)
    assert any(w.category is SampledLoopStiffnessWarning for w in record)
    text = next(str(w.message) for w in record if w.category is SampledLoopStiffnessWarning)
    assert "h = 0.01 s" in text and "λ_max(T)" in text
    # the plant stepped once per 10 ms is itself unstable for this damping, and says so
    assert any(w.category is PlantIntegrationWarning for w in record)
    # at 100 Hz this KUKA's damping alone passes the threshold (h·λ_max(D) ≈ 5.6): no κ helps
    assert "joint damping alone" in text and "lower κ" not in text
    lam_T = 1.0 / math.sqrt(momentum_geometry(kuka, kuka.neutral()).eigenvalues[0])
    assert f"{lam_T:.2f}"[:3] in text  # λ_max(T) ≈ 33 of this model
    msg = str(err.value)
    assert "sample period h = 0.01 s is too long" in msg and "κ = 20" in msg
    assert "initial estimate" not in msg
    assert issubclass(SampledPeriodTooLongError, ControllerError)
    assert issubclass(SampledLoopStiffnessWarning, IsstrackWarning)


def test_a_runaway_under_the_threshold_names_the_period_not_the_initial_estimate(get_model):
    """TIAGo dual (example-robot-data, fingers locked: λ_min(M) ≈ 1e-5) holding its pose at
    1 kHz: the default loop diverges at ζ ≈ 1.4, under the warning's threshold, within ~40
    samples; at 2 kHz (ζ ≈ 0.7) it holds. The error blames the period, not the initial
    estimate the loop accepted samples earlier."""
    with warnings.catch_warnings():  # (its finger locks are announced where it loads)
        warnings.simplefilter("ignore", DefaultLockWarning)
        model = get_model("tiago_dual")
    c = model.neutral()

    def hold(rate: int, samples: int) -> ISSTrackingController:
        plant = ModelPlant(model, "rk4", substeps=4)
        plant.reset(c + 0.02, np.zeros(model.nv))
        ctrl = ISSTrackingController(model, SinusoidTrajectory(c, 0.0, 0.25), kappa=5.0)
        ctrl.reset(0.0, plant.q)
        for k in range(samples):
            plant.step(ctrl.step(k / rate, plant.q), 1.0 / rate)
        return ctrl

    with pytest.raises(ControllerError) as err:
        hold(1000, 200)
    msg = str(err.value)
    assert "ran away at t = 0.0" in msg and "h = 0.001 s" in msg, msg
    assert "initial estimate" not in msg
    zeta = float(re.search(r"ζ = ([0-9.]+)", msg).group(1))
    assert zeta < LOOP_STIFFNESS_THRESHOLD  # (above it, loop_too_long speaks instead)
    ctrl = hold(2000, 200)  # the same robot at twice the rate holds its pose
    assert ctrl.last.loop_stiffness < 1.0 and ctrl.last.jumps == 0


def test_last_record_matches_independent_formulas(arm):
    ctrl = ISSTrackingController(arm, PaperTrajectory(), kappa=2.0, K_d=5.0)
    plant = ModelPlant(arm)
    h = 2e-3
    run_loop(ctrl, plant, np.zeros(2), np.array([0.5, -0.3]), 1 / h, 0.2)
    last = ctrl.last
    q = plant.q  # measured q of the last sample (no noise)
    g = momentum_geometry(arm, q)
    np.testing.assert_allclose(last.p_hat, ctrl.x_p + ctrl.phi * q, atol=1e-14)
    np.testing.assert_allclose(last.qdot_hat, g.T @ last.p_hat, rtol=1e-12)
    Sb = g.S_bar(last.p_hat)
    margin = np.linalg.eigvalsh(ctrl.phi * g.T - 0.5 * (Sb + Sb.T))[0] - ctrl.gains.kappa
    assert last.flow_margin == pytest.approx(margin, rel=1e-10)
    lam_T = np.linalg.eigvalsh(g.T)[-1]
    lam_D = np.linalg.eigvalsh(g.T @ arm.damping_matrix(q) @ g.T)[-1]
    assert last.stiffness == pytest.approx(h * (last.phi * lam_T + lam_D), rel=1e-9)
    assert last.phi == ctrl.phi and last.jumps == 0 and not last.saturated
    with pytest.raises(AttributeError):
        last.phi = 0.0  # frozen


def test_initial_state_outside_the_flow_set_jumps_at_the_first_sample(arm):
    ctrl = ISSTrackingController(arm, PaperTrajectory(), kappa=1.0)
    ctrl.reset(0.0, np.zeros(2), p_hat0=np.zeros(2), phi0=0.0)
    ctrl.step(0.0, np.zeros(2))
    # (19): outside C (λ_min(0·T) − κ < 0), jump until strictly inside: φ = 3κ (section 5.1)
    assert ctrl.last.jumps == 3 and ctrl.phi == 3.0
    assert ctrl.last.flow_margin > 0.0
    # and the run then converges like the one started inside C
    v0 = np.linalg.solve(arm.mass_matrix(np.zeros(2)), P0)
    qe = []
    run_loop(
        ctrl,
        ModelPlant(arm),
        np.zeros(2),
        v0,
        500,
        4.0,
        lambda t, p, c: qe.append(np.linalg.norm(p.q - PaperTrajectory().evaluate(t)[0])),
        p_hat0=np.zeros(2),
        phi0=0.0,
    )
    assert qe[-1] < 1e-2 * max(qe)


def test_predicted_geometry_is_second_order_accurate(kuka):
    q = kuka.neutral() + 0.2
    g = momentum_geometry(kuka, q)
    H = kuka.potential_hessian(q)
    d = np.random.default_rng(1).standard_normal(kuka.nv)
    errs = []
    for eps in (1e-2, 5e-3):
        gp = predicted_geometry(g, eps * d, H)
        gx = momentum_geometry(kuka, q + eps * d)
        errs.append(
            [
                np.abs(gp.T_inv - gx.T_inv).max(),
                np.abs(gp.T - gx.T).max() / np.abs(gx.T).max(),
                np.abs(gp.grad_V - gx.grad_V).max(),
            ]
        )
    ratio = np.array(errs[0]) / np.array(errs[1])
    assert np.all(ratio > 3.5) and np.all(ratio < 4.5)  # O(δq²)


def test_potential_hessian_against_finite_differences(arm, kuka):
    for model in (arm, kuka):
        q = np.linspace(0.1, 0.7, model.nv)
        eps = 1e-6
        fd = np.column_stack(
            [
                (model.potential_gradient(q + eps * e) - model.potential_gradient(q - eps * e))
                / (2 * eps)
                for e in np.eye(model.nv)
            ]
        )
        np.testing.assert_allclose(model.potential_hessian(q), fd, atol=1e-6 * np.abs(fd).max())


def test_max_stable_kappa_keeps_the_stiffness_at_rest_under_the_threshold(kuka):
    rate = 1000.0
    q = kuka.neutral()
    k = max_stable_kappa(kuka, rate, configurations=[q])
    g = momentum_geometry(kuka, q)
    # at rest the initial gain is the smallest multiple of κ with φλ_min(T) > κ
    j = math.floor(math.sqrt(np.linalg.eigvalsh(kuka.mass_matrix(q))[-1])) + 1
    lam_T = np.linalg.eigvalsh(g.T)[-1]
    lam_D = np.linalg.eigvalsh(g.D)[-1]
    assert k == pytest.approx((STIFFNESS_THRESHOLD * rate - lam_D) / (j * lam_T), rel=1e-9)
    ctrl = ISSTrackingController(kuka, SinusoidTrajectory(q, 0.0, 1.0), kappa=k)
    ctrl.reset(0.0, q)
    assert ctrl.phi == pytest.approx(j * k)
    assert sampled_stiffness(g, ctrl.phi, 1 / rate) == pytest.approx(STIFFNESS_THRESHOLD)
    # the default samples several configurations: never more permissive than one of them
    assert max_stable_kappa(kuka, rate) <= k + 1e-12
    assert max_stable_kappa(kuka, 2 * rate, configurations=[q]) > 2 * k
    with pytest.raises(Exception, match="rate"):
        max_stable_kappa(kuka, 0.0)


def test_torque_limits_saturate_count_and_report(arm):
    ctrl = ISSTrackingController(arm, PaperTrajectory(), kappa=1.0, torque_limits=[5.0, 2.0])
    v0 = np.linalg.solve(arm.mass_matrix(np.zeros(2)), P0)
    seen = []
    run_loop(
        ctrl,
        ModelPlant(arm),
        np.zeros(2),
        v0,
        500,
        0.5,
        lambda t, p, c: seen.append((c.last.u.copy(), c.last.saturated)),
        p_hat0=np.zeros(2),
    )
    u = np.array([s[0] for s in seen])
    sat = np.array([s[1] for s in seen])
    assert np.all(np.abs(u) <= [5.0, 2.0])
    assert sat.sum() == ctrl.last.saturated_samples > 0
    assert np.all(np.isclose(np.abs(u[sat]), [5.0, 2.0]).any(axis=1))
    urdf = ISSTrackingController(arm, PaperTrajectory(), torque_limits="urdf")
    np.testing.assert_array_equal(urdf.torque_limits, [500.0, 500.0])  # the shipped URDF
    for bad in ("effort", [1.0, 0.0], [1.0, np.inf], [1.0, 2.0, 3.0]):
        with pytest.raises(ControllerError):
            ISSTrackingController(arm, PaperTrajectory(), torque_limits=bad)


def test_urdf_without_effort_limits_is_an_error():
    xml = """<robot name="r"><link name="base"/><link name="l1"><inertial><mass value="1"/>
    <origin xyz="0 0 0.5"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/>
    </inertial></link><joint name="j1" type="continuous"><parent link="base"/>
    <child link="l1"/><axis xyz="0 1 0"/></joint></robot>"""
    model = load_robot(xml)
    with pytest.raises(ControllerError, match="j1"):
        ISSTrackingController(model, SinusoidTrajectory([0.0], 0.1, 1.0), torque_limits="urdf")


def test_step_validates_its_calls(arm):
    ctrl = ISSTrackingController(arm, PaperTrajectory())
    with pytest.raises(ControllerError, match="reset"):
        ctrl.step(0.0, np.zeros(2))
    ctrl.reset(0.0, np.zeros(2))
    ctrl.step(0.1, np.zeros(2))
    with pytest.raises(ControllerError, match="increasing"):
        ctrl.step(0.05, np.zeros(2))
    with pytest.raises(ControllerError, match="geometry_prediction"):
        ISSTrackingController(arm, PaperTrajectory(), geometry_prediction="cubic")


def test_known_measurement_delay_is_compensated(arm):
    """A one-sample encoder delay costs 5e-3 rad uncompensated at 500 Hz (README table); with
    ``measurement_delay=1`` the observer runs on the measurement times and the torque is
    predicted over 1.5 periods, and the error is back at the undelayed level."""
    from isstrack_pin.simulation.sample_and_hold import simulate_sampled

    ctrl = ISSTrackingController(arm, PaperTrajectory(), kappa=1.0, measurement_delay=1)
    res = simulate_sampled(
        ctrl,
        q0=np.zeros(2),
        p0=P0,
        t_span=(0.0, 10.0),
        rate=500.0,
        delay=1,
        record_rate=100.0,
        controller_init={"p_hat0": np.zeros(2)},
    )
    assert res.qe_norm[res.t >= 8.0 - 1e-9].max() <= 5e-5
    with pytest.raises(ControllerError, match="measurement_delay"):
        ISSTrackingController(arm, PaperTrajectory(), measurement_delay=-1)


def test_a_runaway_after_one_long_period_still_blames_the_period():
    """One 1.8 s gap between samples leaves the observer far off; the jump rule then runs
    away at a normal 1 ms sample. The error must name the long period, not the estimate."""
    import warnings

    from isstrack_pin import load_robot
    from isstrack_pin.exceptions import SampledPeriodTooLongError
    from isstrack_pin.trajectories import SinusoidTrajectory

    panda = load_robot("panda")
    c0 = panda.neutral()
    ctrl = ISSTrackingController(
        panda, SinusoidTrajectory(c0, 0.3, 0.25), kappa=5.0, sampled_scheme="heun"
    )
    ctrl.reset(0.0, c0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for k in range(3200):
            ctrl.step(1e-3 * (k + 1), c0 + 0.01 * np.sin(1e-3 * k))
        with pytest.raises(SampledPeriodTooLongError, match=r"h = 1\.8\d* s is too long"):
            for k in range(5000, 5100):
                ctrl.step(1e-3 * (k + 1), c0 + 0.01 * np.sin(1e-3 * k))


def _lambda_max_D(model, q):
    """λ_max(T D0 T) with T = M^{-1/2} from numpy's eigh, independently of the library."""
    lam, U = np.linalg.eigh(model.mass_matrix(q))
    T = U @ np.diag(lam**-0.5) @ U.T
    return float(np.linalg.eigvalsh(T @ model.damping_matrix(q) @ T)[-1])


def test_damping_that_alone_is_too_stiff_is_named_and_no_kappa_is_advised():
    """A URDF damping large against a small inertia (pybullet_data's xArm6: h·λ_max(D) ≈ 13
    at 1 kHz) cannot be fixed by κ: the warning, the error and damping_rate say so."""
    model = load_robot("panda", damping=40.0)
    q0 = model.neutral()
    lam_D = _lambda_max_D(model, q0)
    rate = 1000.0
    assert lam_D / rate > 1.0  # the damping alone passes the threshold at this rate
    assert damping_rate(model, configurations=[q0]) == pytest.approx(lam_D, rel=1e-9)
    assert max_stable_kappa(model, rate, configurations=[q0]) == 0.0
    ctrl = ISSTrackingController(
        model, SinusoidTrajectory(q0, 0.1, 0.2), kappa=1.0, sampled_scheme="heun"
    )
    ctrl.reset(0.0, q0)
    with pytest.warns(SampledLoopStiffnessWarning) as record:
        for k in range(3):
            ctrl.step(k / rate, q0)
    text = str(record[0].message)
    assert "joint damping alone" in text and "no κ lowers" in text and "lower κ" not in text
    assert f"{lam_D / STIFFNESS_THRESHOLD:.3g} Hz" in text and "damping=" in text
    # above that rate some κ is safe again, and the advice names it
    fast = 4.0 * lam_D
    assert max_stable_kappa(model, fast, configurations=[q0]) > 0.0


def test_damping_rate_is_the_worst_over_the_configurations():
    model = load_robot("ur5", damping=np.linspace(0.5, 2.0, 6))
    qs = [model.neutral(), model.neutral() + 0.4, model.neutral() - 0.7]
    want = max(_lambda_max_D(model, q) for q in qs)
    assert damping_rate(model, configurations=qs) == pytest.approx(want, rel=1e-9)
    assert damping_rate(load_robot("ur5", damping=0.0), configurations=qs) == 0.0


def test_finite_difference_hessian_of_the_closed_form_arm_against_eq_52():
    """PaperArm (eqs 51–53) has neither Pinocchio's gravity derivatives nor a chain rule, so
    ∂∇V/∂q comes from central differences: against the Hessian of (52) written out,
    V = (m₂l₁ + ½m₁l₁) g sin θ₁ + ½m₂l₂ g sin θ₂, Table 2 (m = 3, l = 1, g = 9.8)."""
    from isstrack_pin.models import PaperArm

    arm = PaperArm()
    for q in ([0.3, -0.4], [1.2, 2.5], [-2.0, 0.7]):
        q = np.array(q)
        exact = np.diag([-(3.0 + 1.5) * 9.8 * np.sin(q[0]), -1.5 * 9.8 * np.sin(q[1])])
        np.testing.assert_allclose(arm.potential_hessian(q), exact, rtol=0, atol=1e-7)


def test_the_advised_kappa_brings_the_stiffness_to_the_threshold(kuka):
    """The warning's "lower κ (≤ κ')": φ ∝ κ at a given state, so with κ' the stiffness
    h·(φκ'/κ·λ_max(T) + λ_max(D)) of that sample is the threshold, the damping's share
    h·λ_max(D) (≈ 0.56 for this KUKA at 1 kHz) included."""
    q, h, kappa = kuka.neutral(), 1e-3, 20.0
    ctrl = ISSTrackingController(
        kuka, SinusoidTrajectory(q, 0.0, 1.0), kappa=kappa, sampled_scheme="heun"
    )
    ctrl.reset(0.0, q)
    with pytest.warns(SampledLoopStiffnessWarning) as record:
        ctrl.step(0.0, q)
        ctrl.step(h, q)
    text = str(record[0].message)
    advised = float(re.search(r"lower κ \(≤ ([0-9.e+-]+) keeps", text).group(1))
    g = momentum_geometry(kuka, q)
    lam_T = np.linalg.eigvalsh(g.T)[-1]
    lam_D = np.linalg.eigvalsh(g.T @ kuka.damping_matrix(q) @ g.T)[-1]
    assert 0.3 < h * lam_D < 0.9 and ctrl.last.stiffness > STIFFNESS_THRESHOLD
    z = h * (ctrl.phi * advised / kappa * lam_T + lam_D)
    assert z == pytest.approx(STIFFNESS_THRESHOLD, abs=5e-3)  # κ' is printed to 3 digits
