"""Measurement noise reaches both the control law and the event function of ``simulate`` (a
test that fails if either path drops it)."""

from __future__ import annotations

import numpy as np
import pytest

from isstrack_pin import PAPER_P, load_robot, reparametrize
from isstrack_pin.controller import ISSTrackingController
from isstrack_pin.simulation import simulate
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
