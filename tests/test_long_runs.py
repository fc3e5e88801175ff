"""Long runs of the sampled loop, CI-sized (benchmarks/long_sampled_runs.py runs 300 s):
φ and the jump count stay bounded, no drift, memory flat (tracemalloc)."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from isstrack_pin import load_robot, reparametrize
from isstrack_pin.control.iss_controller import ISSTrackingController
from isstrack_pin.models import PAPER_P
from isstrack_pin.plants import ModelPlant
from isstrack_pin.simulation.sample_and_hold import simulate_sampled
from isstrack_pin.studies.analysis import dissipation_rate_along
from isstrack_pin.trajectories import PaperTrajectory, SinusoidTrajectory


def _long_run(model, ref, kappa, q0, p0, delta, t_end, rate):
    ctrl = ISSTrackingController(model, ref, kappa=kappa)
    res = simulate_sampled(
        ctrl,
        q0=q0,
        p0=p0,
        t_span=(0.0, t_end),
        rate=rate,
        disturbance=delta,
        noise_std=1e-4,
        record_rate=10.0,
        controller_init={"p_hat0": np.zeros(model.nv)},
    )
    third = t_end / 3
    t = res.t
    # φ and the jumps: none after the transient
    assert np.all(res.jump_times <= third)
    assert res.phi[-1] == np.interp(third, t, res.phi)
    # no drift: the error of the last third is no larger than that of the middle third
    middle = res.qe_norm[(t > third) & (t <= 2 * third)].max()
    late = res.qe_norm[t > 2 * third].max()
    assert late < 1.5 * middle
    # memory flat: the controller and plant allocate nothing that stays (tracemalloc over
    # 1000 more samples of the same loop, driven by hand, nothing recorded)
    plant = ModelPlant(model)
    plant.reset(res.q[-1], res.qdot[-1])
    rng = np.random.default_rng(0)
    h = 1.0 / rate

    def steps(ks):
        for k in ks:
            q_m = plant.q + 1e-4 * rng.standard_normal(model.nv)
            plant.step(ctrl.step(t_end + k * h, q_m), h, delta)

    steps(range(200))
    tracemalloc.start()
    try:  # the live caches (geometries of the last samples) are replaced, never accumulated
        steps(range(200, 400))
        before = tracemalloc.get_traced_memory()[0]
        steps(range(400, 1400))
        growth = tracemalloc.get_traced_memory()[0] - before
    finally:
        tracemalloc.stop()
    assert growth < 5_000  # bytes over 1000 samples: no per-sample leak
    return res


def test_two_link_long_run_with_disturbance_and_noise():
    model = reparametrize(load_robot("two_link_vertical", gravity=9.8), PAPER_P)
    res = _long_run(
        model, PaperTrajectory(), 1.0, np.zeros(2), [-1.0, 2.0], [1.0, 1.0], 30.0, 200.0
    )
    # within the ISS bound (42): H̃_e ≥ ½λ_min(Q)‖q_e‖² and W → γ²/(2m̲κφ) with φ of (43)
    ctrl = ISSTrackingController(model, PaperTrajectory(), kappa=1.0)
    m_min = min(np.linalg.eigvalsh(model.mass_matrix(q))[0] for q in res.q)
    phi = min(1.0, dissipation_rate_along(model, res.q, ctrl.gains).min())
    W_bound = res.W[0] * np.exp(-phi * res.t) + 2.0 / (2 * m_min * 1.0 * phi)
    lam_Q = np.linalg.eigvalsh(ctrl.gains.Q())[0]
    assert np.all(res.qe_norm <= np.sqrt(2 * W_bound / lam_Q))
    assert np.all(res.W <= W_bound * 1.01)  # sampled: up to its O(h²) error


@pytest.mark.parametrize("t_end", [6.0])
def test_panda_long_run(t_end):
    model = load_robot("panda")
    qc = model.neutral()
    qc[3] = -2.0
    res = _long_run(
        model,
        SinusoidTrajectory(qc, 0.3, 0.25),
        5.0,
        qc + 0.1,
        np.zeros(7),
        np.full(7, 0.5),
        t_end,
        500.0,
    )
    assert np.isfinite(res.W).all()
