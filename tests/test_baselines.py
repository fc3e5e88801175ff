"""The baselines of section 5.4: each law against a hand computation at one state, gain
parsing and defaults, the sampled form, and that no position-feedback law reads the velocity."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import cached_model

from isstrack_pin.control.baselines import (
    PAPER_GAINS_11,
    PAPER_GAINS_17,
    PAPER_GAINS_18,
    PAPER_GAINS_19,
    DirtyDerivativeController,
    FilteredQuantityController,
    FiniteTimeController,
    SlidingModeController,
    VelocityOracleController,
    signed_power,
)
from isstrack_pin.exceptions import ConfigurationError, ControllerError
from isstrack_pin.plants import ModelPlant
from isstrack_pin.simulation.continuous import simulate
from isstrack_pin.simulation.sample_and_hold import simulate_sampled
from isstrack_pin.trajectories import PaperTrajectory

# -- the 2-link arm of section 5.1 written out by hand (Table 2, g = 9.8) ----------------------
T_STATE = 0.7
Q = np.array([0.3, -0.4])
X_C = np.array([0.05, -0.12])
V = np.array([0.9, -1.4])  # the plant velocity (oracle only)
c = 0.5 * 1.0 * 1.0 * 3.0  # ½ l1 l2 m2


def M(q):
    m12 = c * np.cos(q[0] - q[1])
    return np.array([[0.25 + 0.75 + 3.0, m12], [m12, 0.25 + 0.75]])


def C(q, v):  # corrected eq (56)
    s = c * np.sin(q[0] - q[1])
    return np.array([[0.0, s * v[1]], [-s * v[0], 0.0]])


def grad_V(q):
    return np.array([(3.0 + 1.5) * 9.8 * np.cos(q[0]), 1.5 * 9.8 * np.cos(q[1])])


D0 = np.array([[2.0, -1.0], [-1.0, 1.0]])
G0 = np.array([[1.0, -1.0], [0.0, 1.0]])
QD = np.array([np.sin(T_STATE), np.cos(2 * T_STATE)])
QD_DOT = np.array([np.cos(T_STATE), -2 * np.sin(2 * T_STATE)])
QD_DDOT = np.array([-np.sin(T_STATE), -4 * np.cos(2 * T_STATE)])
QT = Q - QD
FF = grad_V(Q) + M(Q) @ QD_DDOT + C(Q, QD_DOT) @ QD_DOT  # without D0 q̇_d


def spow(x, a, delta=100.0):
    return np.array([np.sign(e) * min(abs(e), delta) ** a for e in x])


MODELS = ["paper_arm", "urdf_arm"]


def check(ctrl, tau, xc_dot, x_c=X_C):
    u, xd = ctrl.evaluate(T_STATE, Q, x_c)
    np.testing.assert_allclose(u, np.linalg.solve(G0, tau), rtol=1e-12, atol=1e-11)
    np.testing.assert_allclose(xd, xc_dot, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("name", MODELS)
def test_filtered_17_law(name):
    ctrl = FilteredQuantityController(cached_model(name), PaperTrajectory(), **PAPER_GAINS_17)
    tau = FF + D0 @ QD_DOT - 50.0 * QT - X_C
    check(ctrl, tau, -50.0 * QT - 10.0 * X_C)


@pytest.mark.parametrize("name", MODELS)
def test_finite_time_18_law(name):
    ctrl = FiniteTimeController(cached_model(name), PaperTrajectory(), **PAPER_GAINS_18)
    nu = X_C + QT
    tau = (
        FF
        + D0 @ QD_DOT
        - np.diag([7.0, 4.0]) @ spow(QT, 1 / 3)
        - np.diag([4.0, 2.0]) @ spow(nu, 1 / 3)
    )
    check(ctrl, tau, -7.0 * spow(nu, 2 / 3))


def test_signed_power_saturates():
    np.testing.assert_allclose(signed_power([-8.0, 0.0, 27.0], 1 / 3), [-2.0, 0.0, 3.0])
    np.testing.assert_allclose(signed_power([27.0, -0.125], 1 / 3, delta=8.0), [2.0, -0.5])


@pytest.mark.parametrize("name", MODELS)
def test_sliding_mode_19_law(name):
    ctrl = SlidingModeController(cached_model(name), PaperTrajectory(), **PAPER_GAINS_19)
    assert ctrl.n_states == 0
    tau = FF - 10.0 * np.sign(QT) - 10.0 * QT  # no D0 q̇_d term
    check(ctrl, tau, np.zeros(0), x_c=np.zeros(0))


@pytest.mark.parametrize("name", MODELS)
def test_dirty_derivative_11_law(name):
    ctrl = DirtyDerivativeController(cached_model(name), PaperTrajectory(), **PAPER_GAINS_11)
    theta = X_C + 2.0 * QT
    tau = -1.0 * QT - 16.0 * theta + FF  # no D0 q̇_d term
    check(ctrl, tau, -1.5 * theta)


@pytest.mark.parametrize("name", MODELS)
def test_oracle_law(name):
    ctrl = VelocityOracleController(cached_model(name), PaperTrajectory(), K_p=100.0, K_v=20.0)
    with pytest.raises(ControllerError, match="oracle_velocity=True"):
        ctrl.evaluate(T_STATE, Q, np.zeros(0))
    ctrl.observe_true_velocity(V)
    a = QD_DDOT - 20.0 * (V - QD_DOT) - 100.0 * QT
    tau = M(Q) @ a + C(Q, V) @ V + D0 @ V + grad_V(Q)
    check(ctrl, tau, np.zeros(0), x_c=np.zeros(0))


def test_gains_accept_scalars_vectors_and_matrices():
    model = cached_model("paper_arm")
    a = FilteredQuantityController(model, PaperTrajectory(), K1=5.0, K2=2.0)
    b = FilteredQuantityController(model, PaperTrajectory(), K1=[5.0, 5.0], K2=np.diag([2.0, 2.0]))
    np.testing.assert_array_equal(a.K1, b.K1)
    np.testing.assert_array_equal(a.K2, b.K2)
    with pytest.raises(ControllerError, match="positive definite"):
        FilteredQuantityController(model, PaperTrajectory(), K1=[5.0, -1.0])
    with pytest.raises(ControllerError, match="shape"):
        SlidingModeController(model, PaperTrajectory(), K1=[1.0, 2.0, 3.0])
    with pytest.raises(ControllerError, match="r1"):
        FiniteTimeController(model, PaperTrajectory(), r1=2.5)


def test_default_gains_scale_with_the_mass_matrix():
    """Defaults: an acceleration-level gain times M(q_ref), q_ref = q_d(0) by default."""
    model = cached_model("paper_arm")
    M_ref = M(PaperTrajectory().evaluate(0.0)[0])
    np.testing.assert_allclose(FilteredQuantityController(model, PaperTrajectory()).K1, 20 * M_ref)
    ft = FiniteTimeController(model, PaperTrajectory())
    np.testing.assert_allclose(ft.P, 1.5 * M_ref)
    np.testing.assert_allclose(ft.D, 5.0 * M_ref)
    sm = SlidingModeController(model, PaperTrajectory(), q_ref=[0.0, 0.0])
    np.testing.assert_allclose(sm.K1, 4.0 * M([0.0, 0.0]))
    dd = DirtyDerivativeController(model, PaperTrajectory())
    np.testing.assert_allclose(dd.a, 12.0 * np.eye(2))
    # triple pole at −4: s³ + a s² + (k_p + b k_d) s + a k_p per unit inertia
    kp, kd = 16.0 / 3.0, 64.0 / 3.0
    np.testing.assert_allclose(dd.k_p, kp * M_ref)
    np.testing.assert_allclose(dd.k_d, kd * M_ref)
    np.testing.assert_allclose(np.roots([1.0, 12.0, kp + 2.0 * kd, 12.0 * kp]), -4.0, atol=1e-4)


# -- nobody but the oracle reads the plant's velocity ----------------------------------------
class _SpyPlant(ModelPlant):
    """A plant whose velocity raises while a controller method runs."""

    inside_controller = False
    reads_outside = 0

    @property
    def v(self):
        if self.inside_controller:
            raise AssertionError("a controller read the plant velocity")
        self.reads_outside += 1
        return super().v


def _spy_on(ctrl, plant):
    for meth in ("reset", "step", "evaluate", "diagnostics"):
        inner = getattr(ctrl, meth)

        def wrapped(*args, _inner=inner, **kw):
            plant.inside_controller = True
            try:
                return _inner(*args, **kw)
            finally:
                plant.inside_controller = False

        setattr(ctrl, meth, wrapped)
    seen = []
    if ctrl.uses_true_velocity:
        inner_obs = ctrl.observe_true_velocity
        ctrl.observe_true_velocity = lambda v: (seen.append(np.array(v)), inner_obs(v))
    return seen


BASELINES = [
    (FilteredQuantityController, PAPER_GAINS_17),
    (FiniteTimeController, PAPER_GAINS_18),
    (SlidingModeController, PAPER_GAINS_19),
    (DirtyDerivativeController, PAPER_GAINS_11),
]


@pytest.mark.parametrize(("cls", "gains"), BASELINES)
def test_baselines_never_read_the_plant_velocity(cls, gains):
    model = cached_model("urdf_arm")
    plant = _SpyPlant(model)
    ctrl = cls(model, PaperTrajectory(), **gains)
    seen = _spy_on(ctrl, plant)
    res = simulate_sampled(ctrl, q0=(0, 0), p0=(-1, 2), t_span=(0.01, 0.3), rate=500, plant=plant)
    assert res.t.size > 100 and plant.reads_outside > 0 and not seen  # the loop's own logging
    with pytest.raises(ConfigurationError, match="takes no velocity"):
        simulate(ctrl, q0=(0, 0), p0=(-1, 2), t_span=(0.01, 0.1), oracle_velocity=True)


def test_oracle_gets_the_velocity_only_through_the_opt_in():
    model = cached_model("urdf_arm")
    plant = _SpyPlant(model)
    ctrl = VelocityOracleController(model, PaperTrajectory())
    seen = _spy_on(ctrl, plant)
    with pytest.raises(ConfigurationError, match="oracle_velocity=True"):
        simulate_sampled(ctrl, q0=(0, 0), p0=(-1, 2), t_span=(0.01, 0.1), rate=500, plant=plant)
    res = simulate_sampled(
        ctrl,
        q0=(0, 0),
        p0=(-1, 2),
        t_span=(0.01, 1.01),
        rate=1000,
        plant=plant,
        oracle_velocity=True,
    )
    assert len(seen) >= res.t.size
    np.testing.assert_allclose(seen[0], np.linalg.solve(M(np.zeros(2)), [-1.0, 2.0]))
    assert res.qe_norm[-1] < 1e-2 * res.qe_norm[0]  # computed torque, poles at −10 s⁻¹


# -- the sampled form converges to the continuous loop -----------------------------------------
@pytest.mark.parametrize(
    ("cls", "gains"), [b for b in BASELINES if b[0] is not SlidingModeController]
)
def test_sampled_form_converges_to_continuous_time(cls, gains):
    """Held torque at rate f: the end state differs from the continuous loop by O(1/f)."""
    model = cached_model("urdf_arm")
    span = (0.01, 0.51)
    cont = simulate(
        cls(model, PaperTrajectory(), **gains), q0=(0, 0), p0=(-1, 2), t_span=span, rtol=1e-9
    )
    errs = []
    for rate in (250, 500):
        samp = simulate_sampled(
            cls(model, PaperTrajectory(), **gains), q0=(0, 0), p0=(-1, 2), t_span=span, rate=rate
        )
        errs.append(np.abs(samp.q[-1] - cont.q[-1]).max())
    assert errs[1] < 2e-2, errs
    assert 1.6 < errs[0] / errs[1] < 2.5, errs  # first order in the period
    assert np.abs(cont.q[-1] - cont.q[0]).max() > 0.1  # the arm moved: the comparison is not void


# -- unequal gains: the paper's K₁ = K₂ and B = I would hide swapped gains or a dropped B ------
@pytest.mark.parametrize("name", MODELS)
def test_sliding_mode_19_law_with_unequal_gains(name):
    ctrl = SlidingModeController(cached_model(name), PaperTrajectory(), K1=10.0, K2=3.0)
    tau = FF - 10.0 * np.sign(QT) - 3.0 * QT  # K₁ on the relay, K₂ on q̃
    check(ctrl, tau, np.zeros(0), x_c=np.zeros(0))


@pytest.mark.parametrize("name", MODELS)
def test_finite_time_18_law_with_b_not_the_identity(name):
    gains = dict(PAPER_GAINS_18, B=2.0, A=5.0)
    ctrl = FiniteTimeController(cached_model(name), PaperTrajectory(), **gains)
    nu = X_C + 2.0 * QT  # ν = x + Bq̃
    tau = (
        FF
        + D0 @ QD_DOT
        - np.diag([7.0, 4.0]) @ spow(QT, 1 / 3)
        - np.diag([4.0, 2.0]) @ spow(nu, 1 / 3)
    )
    check(ctrl, tau, -5.0 * spow(nu, 2 / 3))
