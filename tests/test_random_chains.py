"""Randomized (hypothesis) checks on serial chains built here with Pinocchio: 1–8 joints,
revolute and prismatic mixed, random axes, lengths, masses, inertias and damping.

Geometry identities of section 3.1 on every chain; closed-loop properties of Proposition 4
(W non-increasing during flow with δ = 0, finite jumps, W(t) ≤ W(0)e^{−φt} with φ of (43)
along the run) with gains over three decades, in continuous time and in the sampled loop at
a rate where the stiffness number is small. Sized for CI (few examples, derandomized)."""

from __future__ import annotations

import numpy as np
from conftest import random_chain
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from isstrack_pin import momentum_geometry
from isstrack_pin.control.iss_controller import ISSTrackingController
from isstrack_pin.simulation.continuous import simulate
from isstrack_pin.simulation.sample_and_hold import simulate_sampled
from isstrack_pin.studies.analysis import dissipation_rate_along
from isstrack_pin.trajectories import SinusoidTrajectory

CI = settings(
    max_examples=25,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)


chains = st.tuples(st.integers(0, 10_000), st.integers(1, 8))


@CI
@given(chains)
def test_geometry_identities_on_random_chains(spec):
    seed, n = spec
    robot = random_chain(seed, n)
    rng = np.random.default_rng(seed + 1)
    q = rng.uniform(-1.0, 1.0, n)
    g = momentum_geometry(robot, q)
    M = robot.mass_matrix(q)
    scale = np.abs(M).max()
    np.testing.assert_allclose(g.T @ g.T @ M, np.eye(n), atol=1e-8 * np.linalg.cond(M))
    eps = 1e-6
    for i in range(n):
        e = np.zeros(n)
        e[i] = eps
        # ∂M/∂qᵢ (Pinocchio's Coriolis matrix) against central differences of CRBA
        dM_fd = (robot.mass_matrix(q + e) - robot.mass_matrix(q - e)) / (2 * eps)
        np.testing.assert_allclose(g.terms.dM[i], dM_fd, atol=1e-6 * scale)
        X = g.dT_inv[i]
        # (14): ∂M/∂qᵢ = X T⁻¹ + T⁻¹ X
        np.testing.assert_allclose(X @ g.T_inv + g.T_inv @ X, g.terms.dM[i], atol=1e-9 * scale)
        fd = (momentum_geometry(robot, q + e).T_inv - momentum_geometry(robot, q - e).T_inv) / (
            2 * eps
        )
        np.testing.assert_allclose(X, fd, atol=1e-5 * max(1.0, np.abs(fd).max()))
    a, b = rng.standard_normal(n), rng.standard_normal(n)
    S = g.S(a)
    np.testing.assert_allclose(S, -S.T, atol=1e-10 * max(1.0, np.abs(S).max()))
    np.testing.assert_allclose(g.S_bar(a) @ b, g.S(b) @ a, atol=1e-9 * max(1.0, np.abs(S).max()))


gains = st.tuples(
    st.integers(0, 10_000),
    st.integers(1, 4),
    st.floats(-1, 2),  # log10 κ
    st.floats(-2, 1),  # log10 α
    st.floats(-1, 2),  # log10 K_p
    st.floats(-1, 2),  # log10 K_d
)


def _closed_loop_case(spec):
    seed, n, lk, la, lp, ld = spec
    robot = random_chain(seed, n)
    rng = np.random.default_rng(seed + 2)
    q_c = rng.uniform(-0.5, 0.5, n)
    ref = SinusoidTrajectory(q_c, amplitude=0.2, frequency=0.3)
    ctrl = ISSTrackingController(robot, ref, alpha=10**la, K_p=10**lp, K_d=10**ld, kappa=10**lk)
    init = {"p_hat0": rng.standard_normal(n)}
    q0 = q_c + 0.2 * rng.standard_normal(n)
    p0 = rng.standard_normal(n)
    return robot, ctrl, init, q0, p0


def _decay_rate(robot, ctrl, res):
    rate = dissipation_rate_along(robot, res.q, ctrl.gains).min()
    return min(ctrl.gains.kappa, rate)  # φ of (43) along the run


@settings(CI, max_examples=6)
@given(gains)
def test_W_decays_on_random_chains_and_gains(spec):
    robot, ctrl, init, q0, p0 = _closed_loop_case(spec)
    res = simulate(
        ctrl, q0=q0, p0=p0, t_span=(0.0, 0.3), controller_init=init, rtol=1e-9, atol=1e-12
    )
    assert np.all(np.isfinite(res.W)) and np.all(np.isfinite(res.phi))
    assert res.n_jumps < 1000
    tol = 1e-6 * res.W[0] + 1e-12
    # W never increases during flow (between samples of one flow segment: φ unchanged)
    same_phi = res.phi[1:] == res.phi[:-1]
    assert np.all(np.diff(res.W)[same_phi] <= tol)
    phi = _decay_rate(robot, ctrl, res)
    assert np.all(res.W <= res.W[0] * np.exp(-phi * (res.t - res.t[0])) + tol)  # (44)


@settings(CI, max_examples=4, phases=[Phase.explicit, Phase.generate])
@given(gains)
def test_W_decays_in_the_sampled_loop_at_a_small_stiffness(spec):
    robot, ctrl, init, q0, p0 = _closed_loop_case(spec)
    # φ grows with the motion (jumps): take its largest value from the continuous run, and a
    # rate where the stiffness h·(φλ_max(T) + λ_max(D)) stays about 0.05 (at least 500 Hz);
    # runs of at most 1500 samples keep CI fast
    ref = simulate(ctrl, q0=q0, p0=p0, t_span=(0.0, 0.3), controller_init=init)
    # The tracking part is stiff too for large α, K_p, K_d: its linear part F_e Q of (33)
    # has ‖F_e Q‖ ≤ λ_max(Q)(max(αλ_max(T), λ_max(D + K_d)) + λ_max(T)); take the larger.
    gn = ctrl.gains
    lam_Q = np.linalg.eigvalsh(gn.Q())[-1]
    z_per_h = 0.0
    for q, phi in zip(ref.q, ref.phi, strict=True):
        g = momentum_geometry(robot, q)
        lam_T, lam_D = 1 / np.sqrt(g.eigenvalues[0]), np.linalg.eigvalsh(g.D + gn.K_d)[-1]
        z_track = lam_Q * (max(gn.alpha * lam_T, lam_D) + lam_T)
        z_per_h = max(z_per_h, phi * lam_T + np.linalg.eigvalsh(g.D)[-1], z_track)
    rate = max(500.0, z_per_h / 0.05)
    t_end = min(0.3, 1500 / rate)
    res = simulate_sampled(ctrl, q0=q0, p0=p0, t_span=(0.0, t_end), rate=rate, controller_init=init)
    assert np.all(np.isfinite(res.W))
    assert res.n_jumps < 1000
    phi = _decay_rate(robot, ctrl, res)
    # the sampled loop follows the continuous bound up to its O(h²) error
    assert np.all(res.W <= res.W[0] * (np.exp(-phi * (res.t - res.t[0])) + 1e-3) + 1e-10)


SAMPLED = settings(
    max_examples=12,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
    phases=[Phase.explicit, Phase.generate],
)


@SAMPLED
@given(
    st.tuples(st.integers(0, 10_000), st.integers(2, 5)),
    st.floats(-0.5, 1.2),  # log10 κ
    st.floats(-1.5, -0.3),  # log10 α
    st.floats(0.0, 2.0),  # log10 K_p
    st.floats(-0.5, 1.5),  # log10 K_d
)
def test_at_240_hz_on_an_engine_like_plant_the_loop_tracks_or_warns(spec, lk, la, lp, ld):
    # issue 19: PyBullet's default rate, the plant stepped once per period by semi-implicit
    # Euler (as PyBullet and MuJoCo step): the sampled loop ends within 2× the continuous
    # loop's ‖q_e‖ (+1e-3 rad), or the library warns naming the sample period (or refuses)
    import warnings

    from isstrack_pin.exceptions import IsstrackError, IsstrackWarning
    from isstrack_pin.plants.model_plant import ModelPlant

    seed, n = spec
    robot = random_chain(seed, n)
    rng = np.random.default_rng(seed + 7)
    q_c = rng.uniform(-1.0, 1.0, n)
    ref = SinusoidTrajectory(q_c, amplitude=0.2, frequency=0.3)
    gains = dict(alpha=10**la, K_p=10**lp, K_d=10**ld, kappa=10**lk)
    q0, p0 = q_c + 0.05, np.zeros(n)
    cont = simulate(ISSTrackingController(robot, ref, **gains), q0=q0, p0=p0, t_span=(0, 2))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            res = simulate_sampled(
                ISSTrackingController(robot, ref, **gains), q0=q0, p0=p0, t_span=(0, 2),
                rate=240.0, plant=ModelPlant(robot, "semi-implicit-euler", substeps=1),
            )  # fmt: skip
        except IsstrackError as exc:
            assert "sample period" in str(exc) or "h = " in str(exc), str(exc)
            return
    if res.qe_norm[-1] <= 2.0 * cont.qe_norm[-1] + 1e-3:
        return
    named = [
        w for w in caught if issubclass(w.category, IsstrackWarning) and "h = " in str(w.message)
    ]
    assert named, f"‖q_e‖ {res.qe_norm[-1]:.3g} against {cont.qe_norm[-1]:.3g} without a word"
