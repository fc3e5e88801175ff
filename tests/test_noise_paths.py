"""Measurement noise reaches both the control law and the event function of ``simulate`` (a
test that fails if either path drops it)."""

from __future__ import annotations

import numpy as np
import pytest

from isstrack_pin import load_robot, reparametrize
from isstrack_pin.control.iss_controller import ISSTrackingController
from isstrack_pin.models import PAPER_P
from isstrack_pin.simulation.continuous import simulate
from isstrack_pin.trajectories import PaperTrajectory

OFFSET = np.array([0.05, -0.03])  # a smooth, known "noise": a constant encoder offset


class Spy(ISSTrackingController):
    """Records every q the simulator hands to the law and to the flow-set test."""

    def __init__(self, *a, **kw):
        super().__init__(*a, **kw)
        self.seen = {"evaluate": [], "flow_margin": []}

    def evaluate(self, t, q, x_c):
        self.seen["evaluate"].append((t, q.copy()))
        return super().evaluate(t, q, x_c)

    def flow_margin(self, t, q, x_c):
        self.seen["flow_margin"].append((t, q.copy()))
        return super().flow_margin(t, q, x_c)


@pytest.fixture(scope="module")
def arm():
    return reparametrize(load_robot("two_link_vertical", gravity=9.8), PAPER_P)


def test_noise_reaches_the_law_and_the_event_function(arm):
    ctrl = Spy(arm, PaperTrajectory(), kappa=1.0)
    res = simulate(
        ctrl,
        q0=np.zeros(2),
        p0=[-1.0, 2.0],
        t_span=(0.0, 1.0),
        noise=lambda t: OFFSET,
        controller_init={"p_hat0": np.zeros(2)},
        sample_rate=1000.0,
    )
    for where, calls in ctrl.seen.items():
        calls = [(t, q) for t, q in calls if 0.05 < t < 0.95]
        assert len(calls) > 20, where
        t = np.array([c[0] for c in calls])
        q = np.array([c[1] for c in calls])
        q_true = np.column_stack([np.interp(t, res.t, res.q[:, i]) for i in range(2)])
        # what the controller saw is the plant's q plus the offset (1 kHz record: interp ~1e-4)
        np.testing.assert_allclose(q - q_true, np.broadcast_to(OFFSET, q.shape), atol=3e-3)


class JumpSpy(ISSTrackingController):
    """Records the q the simulator hands to the jump map and to the count of jumps."""

    def __init__(self, *a, **kw):
        super().__init__(*a, **kw)
        self.seen = {"jump": [], "jumps_needed": []}

    def jump(self, t, q, x_c):
        self.seen["jump"].append((t, q.copy()))
        return super().jump(t, q, x_c)

    def jumps_needed(self, t, q, x_c):
        self.seen["jumps_needed"].append((t, q.copy()))
        return super().jumps_needed(t, q, x_c)


def test_noise_reaches_the_jump_map(arm):
    """A run that jumps (from φ(0) = 0, and three times as p̂ grows, κ = 0.3): the jump map
    (19) and the count of jumps see the measured q, the plant's q plus the offset, at the jump
    instants (which are samples of the result, so the plant's q there is exact)."""
    ctrl = JumpSpy(arm, PaperTrajectory(), kappa=0.3)
    res = simulate(
        ctrl,
        q0=np.array([0.2, -0.1]),
        p0=[-1.0, 2.0],
        t_span=(0.0, 1.0),
        noise=lambda t: OFFSET,
        controller_init={"p_hat0": np.zeros(2), "phi0": 0.0},
    )
    assert len(set(res.jump_times)) >= 3  # at t = 0 and during the flow
    for where, calls in ctrl.seen.items():
        assert calls, where
        for t, q in calls:
            i = np.flatnonzero(res.t == t)
            assert i.size, (where, t)
            np.testing.assert_allclose(q - res.q[i[-1]], OFFSET, rtol=0, atol=1e-12)
