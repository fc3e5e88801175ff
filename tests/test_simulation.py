"""Closed-loop hybrid simulation: the paper's section 5 on the URDF arm and PaperArm, and Panda."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import cached_model

from isstrack_pin.control.iss_controller import ISSTrackingController
from isstrack_pin.exceptions import ConfigurationError, TooManyJumpsError
from isstrack_pin.models import PaperArm
from isstrack_pin.simulation.continuous import simulate
from isstrack_pin.simulation.noise import MeasurementNoise
from isstrack_pin.studies.analysis import dissipation_rate_along, iss_bound_along
from isstrack_pin.trajectories import PaperTrajectory, SinusoidTrajectory

Q0, P0 = [0.0, 0.0], [-1.0, 2.0]
GAINS = {"alpha": 0.1, "K_p": 6.0, "K_d": 10.0}
_RUNS: dict = {}


def paper_run(model_name: str, kappa: float, delta=(0.0, 0.0), rtol=1e-6, atol=1e-9, t_end=20.0):
    key = (model_name, kappa, tuple(delta), rtol, atol, t_end)
    if key not in _RUNS:
        ctrl = ISSTrackingController(
            cached_model(model_name), PaperTrajectory(), kappa=kappa, **GAINS
        )
        _RUNS[key] = (
            simulate(
                ctrl, q0=Q0, p0=P0, t_span=(0.0, t_end), disturbance=delta, rtol=rtol, atol=atol
            ),
            ctrl,
        )
    return _RUNS[key]


@pytest.mark.parametrize("kappa", [1.0, 5.0, 10.0])
def test_figure5_W_strictly_decreasing_and_exponential(kappa):
    res, ctrl = paper_run("urdf_arm", kappa, rtol=1e-10, atol=1e-13)
    above_floor = res.W > 1e-14  # below this the integration error (atol²-level) dominates W
    assert above_floor[: int(0.5 * len(res.W))].all()
    W = res.W[above_floor]
    assert np.all(np.diff(W) < 0)
    # (44): W(t) ≤ W(0) e^{−φt}, φ = min(κ, worst rate along the run)
    rate = dissipation_rate_along(cached_model("urdf_arm"), res.q[::10], ctrl.gains).min()
    phi = min(kappa, rate)
    assert np.all(res.W <= res.W[0] * np.exp(-phi * res.t) * (1 + 1e-6) + 1e-14)
    assert res.qe_norm[-1] < 1e-3
    assert np.linalg.norm(res.p_tilde[-1]) < 1e-3
    assert res.qe_norm[0] == pytest.approx(1.0)  # q(0) = 0, q_d(0) = [0, 1]


def test_jumps_are_located_on_the_flow_boundary():
    """κ = 1 leaves the flow set once; the event lies on λ_min(φT − symm S̄) = κ."""
    res, ctrl = paper_run("urdf_arm", 1.0)
    assert res.n_jumps >= 1
    assert res.phi[0] == pytest.approx(3.0)
    assert res.phi[-1] == pytest.approx(3.0 + res.n_jumps)
    for tj in np.unique(res.jump_times):
        i = int(np.flatnonzero(res.t == tj)[0])
        q, phi_after = res.q[i], res.phi[i]
        k = int(np.sum(res.jump_times == tj))
        p_hat = res.p_hat[i]
        x_before = p_hat - (phi_after - k) * q
        ctrl.set_discrete_state({"phi": phi_after - k})
        assert abs(ctrl.flow_margin(tj, q, x_before)) < 1e-6
        ctrl.set_discrete_state({"phi": phi_after})
        assert ctrl.flow_margin(tj, q, p_hat - phi_after * q) > 0
        # p̂ and W are continuous across the jump
        assert res.W[i] == pytest.approx(res.W[i - 1], rel=0.05)


def test_too_many_jumps_is_a_clear_error():
    ctrl = ISSTrackingController(cached_model("paper_arm"), PaperTrajectory(), kappa=1.0, **GAINS)
    with pytest.raises(TooManyJumpsError, match="max_jumps"):
        simulate(ctrl, q0=Q0, p0=P0, t_span=(0.0, 20.0), max_jumps=0)


def test_figure6_steady_W_ordered_by_kappa_and_under_iss_bound():
    finals = {}
    for kappa in (1.0, 5.0, 10.0):
        res, ctrl = paper_run("urdf_arm", kappa, delta=(1.0, 1.0))
        bound, rate, m_min = iss_bound_along(
            res, cached_model("urdf_arm"), ctrl.gains, gamma=np.sqrt(2.0)
        )
        assert rate > 0 and m_min > 0
        assert np.all(res.W <= bound)
        finals[kappa] = res.W[res.t >= 15.0].mean()
        assert res.W[res.t >= 15].max() < res.W[0]  # settled well below the start
    assert finals[1.0] > finals[5.0] > finals[10.0]


def test_urdf_and_paper_arm_give_the_same_W():
    ra, _ = paper_run("urdf_arm", 5.0, rtol=1e-9, atol=1e-12)
    rb, _ = paper_run("paper_arm", 5.0, rtol=1e-9, atol=1e-12)
    np.testing.assert_array_equal(ra.t, rb.t)
    np.testing.assert_allclose(ra.W, rb.W, rtol=1e-6)


def test_disturbance_sign_follows_eq1():
    """δ enters ṗ0 as −δ: on a model with zero gravity at rest, δ = +e₁ pushes q₁ negative."""
    model = PaperArm(g=0.0, d1=0.0, d2=0.0)

    class Zero(ISSTrackingController):
        def evaluate(self, t, q, x_c):
            u, xdot = super().evaluate(t, q, x_c)
            return np.zeros_like(u), xdot

    ctrl = Zero(model, lambda t: np.zeros(2), kappa=1.0)
    res = simulate(
        ctrl, q0=[0.0, 0.0], p0=[0.0, 0.0], t_span=(0.0, 0.05), disturbance=[1.0, 0.0], rtol=1e-10
    )
    p0_end = model.mass_matrix(res.q[-1]) @ res.qdot[-1]
    # ṗ0 = ½q̇ᵀ(∂M/∂q)q̇ − δ; the quadratic term is O(|q̇|²) ~ 1e-4 here
    assert p0_end[0] == pytest.approx(-0.05, rel=1e-3)
    assert abs(p0_end[1]) < 1e-4
    assert res.q[-1, 0] < 0


@pytest.fixture(scope="module")
def panda_case():
    model = cached_model("panda")
    q_ref = np.array([0.0, -0.4, 0.0, -2.0, 0.0, 1.6, 0.8])
    return model, q_ref, SinusoidTrajectory(q_ref, amplitude=0.3, frequency=0.25)


def test_panda_tracks_from_off_trajectory_with_zero_estimate(panda_case):
    model, q_ref, traj = panda_case
    ctrl = ISSTrackingController(model, traj, kappa=5.0, **GAINS)
    res = simulate(ctrl, q0=q_ref + 0.2, p0=np.zeros(7), t_span=(0.0, 12.0), sample_rate=50)
    assert res.qe_norm[0] > 0.5
    assert np.all(res.qe_norm[res.t >= 10.0] < 1e-3)
    assert np.linalg.norm(res.p_tilde[-1]) < 1e-3


def test_panda_constant_disturbance_bounded_and_shrinks_with_kappa(panda_case):
    model, q_ref, traj = panda_case
    steady = {}
    for kappa in (2.0, 10.0):
        ctrl = ISSTrackingController(model, traj, kappa=kappa, **GAINS)
        res = simulate(
            ctrl,
            q0=q_ref,
            p0=np.zeros(7),
            t_span=(0.0, 6.0),
            disturbance=np.full(7, 0.5),
            sample_rate=20,
        )
        assert np.all(np.isfinite(res.W))
        steady[kappa] = res.qe_norm[res.t >= 4.0].max()
        assert steady[kappa] < 1.0
    assert steady[10.0] < steady[2.0]


def test_model_error_payload_gives_bounded_nonzero_error():
    """The controller's model lacks 0.3 kg on link 2: tracking stays bounded, not exact."""
    ctrl = ISSTrackingController(PaperArm(), PaperTrajectory(), kappa=5.0, **GAINS)
    res = simulate(ctrl, q0=Q0, p0=P0, t_span=(0.0, 10.0), plant=PaperArm(m2=3.3))
    late = res.qe_norm[res.t >= 5.0]
    assert late.max() < 0.3  # measured 0.18 rad
    assert late.min() > 1e-2  # measured 0.17 rad: the model error is felt
    exact, _ = paper_run("paper_arm", 5.0)
    assert exact.qe_norm[-1] < 1e-3 < late.min()


def test_measurement_noise_reaches_the_controller_only():
    """The controller sees q + n(t); the plant state stays clean and tracking stays close."""
    seen = {}

    class Spy(ISSTrackingController):
        def diagnostics(self, t, q, x_c):
            seen[t] = q.copy()
            return super().diagnostics(t, q, x_c)

    noise = MeasurementNoise(1e-3, 2, (0.0, 2.0), rate=200.0, seed=3)
    ctrl = Spy(PaperArm(), PaperTrajectory(), kappa=5.0, **GAINS)
    res = simulate(ctrl, q0=Q0, p0=P0, t_span=(0.0, 2.0), noise=noise)
    assert len(seen) == len(res.t)
    for t, q in zip(res.t, res.q, strict=True):
        np.testing.assert_allclose(seen[t] - q, noise(t), atol=1e-15)
    assert 1e-4 < np.abs(np.array([noise(t) for t in res.t])).max() < 6e-3
    clean, _ = paper_run("paper_arm", 5.0)
    i = int(np.flatnonzero(clean.t == 2.0)[0])
    assert abs(res.qe_norm[-1] - clean.qe_norm[i]) < 1e-2  # mm-level noise, mrad-level effect
    assert abs(res.qe_norm[-1] - clean.qe_norm[i]) > 0


def test_csv_round_trip(tmp_path):
    from isstrack_pin.simulation.result import SimulationResult

    res, _ = paper_run("urdf_arm", 1.0)
    back = SimulationResult.from_csv(res.to_csv(tmp_path / "r.csv"))
    for attr in ("t", "q", "q_d", "p", "p_hat", "phi", "u", "W", "H_o", "H_e", "u_d"):
        np.testing.assert_array_equal(getattr(back, attr), getattr(res, attr))
    np.testing.assert_array_equal(np.unique(back.jump_times), np.unique(res.jump_times))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"q0": [0.0]}, "q0"),
        ({"q0": [0.0, np.nan]}, "q0"),
        ({"p0": [1.0, np.inf]}, "p0"),
        ({"t_span": (1.0, 0.0)}, "t_span"),
        ({"disturbance": [1.0, 2.0, 3.0]}, "disturbance"),
    ],
)
def test_bad_arguments(kwargs, match):
    ctrl = ISSTrackingController(PaperArm(), PaperTrajectory(), kappa=1.0)
    args = {"q0": Q0, "p0": P0, "t_span": (0.0, 1.0)} | kwargs
    with pytest.raises(ConfigurationError, match=match):
        simulate(ctrl, **args)


def test_simulate_warns_when_the_reference_leaves_joint_limits(panda_case):
    from isstrack_pin.exceptions import TrajectoryLimitWarning

    model, q_ref, _ = panda_case
    wide = SinusoidTrajectory(q_ref, amplitude=2.5, frequency=5.0)  # full swing by t = 0.05 s
    ctrl = ISSTrackingController(model, wide, kappa=2.0)
    with pytest.warns(TrajectoryLimitWarning, match=r"panda_joint\d.*t = \d"):
        res = simulate(ctrl, q0=q_ref, p0=np.zeros(7), t_span=(0.0, 0.05), t_eval=[0.0, 0.05])
    # jumps between output samples leave solver segments without outputs: still recorded
    assert res.n_jumps > 2
    assert np.all((res.jump_times > 0.0) & (res.jump_times < 0.05))
    assert set(res.t) == {0.0, 0.05} | set(res.jump_times)


def test_chunked_run_streams_every_sample_and_matches_the_single_piece_run():
    streamed = []
    one, _ = paper_run("paper_arm", 1.0, rtol=1e-9, atol=1e-12)
    ctrl = ISSTrackingController(cached_model("paper_arm"), PaperTrajectory(), kappa=1.0, **GAINS)
    res = simulate(
        ctrl,
        q0=Q0,
        p0=P0,
        t_span=(0.0, 20.0),
        rtol=1e-9,
        atol=1e-12,
        callback=lambda t, q, jumped: streamed.append((t, q, jumped)),
        chunk=0.7,
    )
    # no sample lost or doubled at piece ends; the event time agrees to the solver's accuracy
    np.testing.assert_allclose(res.t, one.t, rtol=0, atol=1e-8)
    # restarts change the step sequence: W agrees to the solver resolution (~1e-14 absolute)
    np.testing.assert_allclose(res.W, one.W, rtol=1e-5, atol=1e-13)
    np.testing.assert_allclose(res.jump_times, one.jump_times, atol=1e-8)
    assert [t for t, _, _ in streamed] == list(res.t)
    np.testing.assert_array_equal(np.array([q for _, q, _ in streamed]), res.q)
    assert [t for t, _, j in streamed if j] == list(np.unique(res.jump_times))


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_random_positive_gains_keep_W_under_its_exponential_bound(seed):
    """Proposition 4(c) holds for all positive gains: random α, K_p, K_d (full SPD matrices)
    and κ, each drawn log-uniformly over two decades, on the URDF arm."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((2, 2))
    K_p = A @ A.T + np.diag(10 ** rng.uniform(-0.5, 1.0, 2))
    B = rng.standard_normal((2, 2))
    K_d = B @ B.T + np.diag(10 ** rng.uniform(-0.5, 1.0, 2))
    alpha, kappa = 10 ** rng.uniform(-1.5, -0.3), 10 ** rng.uniform(-0.5, 1.0)
    model = cached_model("urdf_arm")
    ctrl = ISSTrackingController(
        model, PaperTrajectory(), alpha=alpha, K_p=K_p, K_d=K_d, kappa=kappa
    )
    res = simulate(ctrl, q0=Q0, p0=P0, t_span=(0.0, 4.0), rtol=1e-10, atol=1e-13, sample_rate=50)
    rate = dissipation_rate_along(model, res.q, ctrl.gains).min()
    bound = res.W[0] * np.exp(-min(kappa, rate) * res.t)
    assert rate > 0
    assert np.all(res.W <= bound * (1 + 1e-6) + 1e-14)
    assert np.all(np.diff(res.W[res.W > 1e-12]) < 0)


class _VelocityPD:
    """A minimal oracle controller: G0u = ∇V(q) − K(q − q_ref) − B q̇, given the true q̇."""

    from isstrack_pin.control.interface import PositionFeedbackController as _Base

    class Ctrl(_Base):
        uses_true_velocity = True

        def __init__(self, model):
            self.model, self.nv, self.n_states = model, model.nv, 0
            self.seen: list = []

        def reset(self, t0, q0, **initial):
            return self._begin_sampled(t0, q0, np.zeros(0))

        def observe_true_velocity(self, v):
            self.v = np.array(v)
            self.seen.append(self.v)

        def evaluate(self, t, q, x_c):
            tau = self.model.potential_gradient(q) - 40.0 * (q - 0.3) - 15.0 * self.v
            return np.linalg.solve(self.model.input_matrix(q), tau), np.zeros(0)


def test_velocity_oracle_needs_the_explicit_opt_in():
    model = cached_model("urdf_arm")
    oracle = _VelocityPD.Ctrl(model)
    with pytest.raises(ConfigurationError, match="oracle_velocity=True"):
        simulate(oracle, q0=Q0, p0=P0, t_span=(0.0, 1.0))
    res = simulate(oracle, q0=Q0, p0=P0, t_span=(0.0, 10.0), oracle_velocity=True)
    # the controller saw the plant's velocity: it damps the arm onto q = 0.3
    assert np.abs(res.q[-1] - 0.3).max() < 1e-3
    assert np.abs(res.qdot[-1]).max() < 1e-3
    ctrl = ISSTrackingController(model, PaperTrajectory(), **GAINS)
    with pytest.raises(ConfigurationError, match="takes no velocity"):
        simulate(ctrl, q0=Q0, p0=P0, t_span=(0.0, 1.0), oracle_velocity=True)


def test_continuous_simulators_refuse_torque_limits_they_would_ignore():
    """A controller's torque_limits act in its sampled step() only; the continuous-time
    simulators call the law itself, so they refuse it instead of running unsaturated."""
    from isstrack_pin.simulation.fixed_step import simulate_fixed_step

    arm = cached_model("urdf_arm")
    ctrl = ISSTrackingController(arm, PaperTrajectory(), torque_limits=[5.0, 2.0])
    for run in (simulate, simulate_fixed_step):
        with pytest.raises(ConfigurationError, match="simulate_sampled"):
            run(ctrl, q0=np.zeros(2), p0=np.zeros(2), t_span=(0.0, 0.1))
