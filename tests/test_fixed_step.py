"""The fixed-step RK4 closed-loop simulator: fourth order on a smooth loop, output times hit
exactly, the same plant as simulate, and the oracle opt-in rule."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import cached_model

from isstrack_pin.control.baselines import (
    PAPER_GAINS_17,
    FilteredQuantityController,
    VelocityOracleController,
)
from isstrack_pin.exceptions import ConfigurationError
from isstrack_pin.simulation.continuous import simulate
from isstrack_pin.simulation.fixed_step import simulate_fixed_step
from isstrack_pin.trajectories import PaperTrajectory

SPAN = (0.01, 0.41)


def _ctrl():
    return FilteredQuantityController(cached_model("urdf_arm"), PaperTrajectory(), **PAPER_GAINS_17)


def test_rk4_is_fourth_order_and_matches_simulate():
    ref = simulate(_ctrl(), q0=(0, 0), p0=(-1, 2), t_span=SPAN, rtol=1e-11, atol=1e-12)
    errs = []
    for h in (0.02, 0.01):
        res = simulate_fixed_step(_ctrl(), q0=(0, 0), p0=(-1, 2), t_span=SPAN, step=h, t_eval=[])
        np.testing.assert_allclose(res.t, SPAN, atol=1e-12)
        assert res.meta["n_steps"] == round(0.4 / h)
        errs.append(np.abs(res.q[-1] - ref.q[-1]).max())
    assert errs[1] < 1e-4
    assert 10.0 < errs[0] / errs[1] < 24.0, errs  # 2⁴ = 16
    np.testing.assert_allclose(res.u_d[-1], ref.u_d[-1], atol=1e-12)  # the same u_d (57)


def test_output_times_are_hit_and_disturbance_enters_as_minus_delta():
    t_eval = [0.0123, 0.2, 0.31415]
    res = simulate_fixed_step(
        _ctrl(),
        q0=(0, 0),
        p0=(-1, 2),
        t_span=SPAN,
        step=1e-3,
        t_eval=t_eval,
        disturbance=[1.0, -2.0],
    )
    np.testing.assert_allclose(res.t, [SPAN[0], *t_eval, SPAN[1]], atol=1e-12)
    ref = simulate(
        _ctrl(),
        q0=(0, 0),
        p0=(-1, 2),
        t_span=SPAN,
        t_eval=res.t,
        rtol=1e-10,
        atol=1e-12,
        disturbance=[1.0, -2.0],
    )
    np.testing.assert_allclose(res.q, ref.q, atol=1e-8)


def test_oracle_needs_the_opt_in():
    ctrl = VelocityOracleController(cached_model("urdf_arm"), PaperTrajectory())
    with pytest.raises(ConfigurationError, match="oracle_velocity=True"):
        simulate_fixed_step(ctrl, q0=(0, 0), p0=(-1, 2), t_span=SPAN)
    res = simulate_fixed_step(
        ctrl, q0=(0, 0), p0=(-1, 2), t_span=SPAN, step=1e-3, oracle_velocity=True
    )
    assert res.qe_norm[-1] < 0.2 * res.qe_norm[0]
    with pytest.raises(ConfigurationError, match="step"):
        simulate_fixed_step(_ctrl(), q0=(0, 0), p0=(-1, 2), t_span=SPAN, step=0.0)
