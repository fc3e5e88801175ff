"""The recorder's batched outputs (isstrack_pin.simulation.recording) against the paper's
formulas written out (tests/paper_formulas.py), sample by sample: u (29), u_o (39), p̂ (19),
H̃_e (33), q_d and p = T⁻¹q̇ (10), at states chosen here (not a solver's), with a measurement
offset and with terms the simulator passes in."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import cached_model
from paper_formulas import paper_geometry, paper_law

from isstrack_pin import kernels as _kernels
from isstrack_pin import load_robot
from isstrack_pin.control.iss_controller import ISSTrackingController
from isstrack_pin.simulation.recording import record
from isstrack_pin.trajectories import SinusoidTrajectory

TOL = 1e-12


def _close(a, b, what):
    scale = max(1.0, float(np.abs(b).max()))
    np.testing.assert_allclose(a, b, rtol=0, atol=TOL * scale, err_msg=what)


def _damped_input():
    rng = np.random.default_rng(3)
    G0 = np.eye(6) + 0.2 * rng.standard_normal((6, 6))
    return load_robot("ur5", damping=np.linspace(0.5, 2.0, 6), input_matrix=G0)


@pytest.mark.parametrize("compiled", [False, True])
@pytest.mark.parametrize("name", ["paper_arm", "urdf_arm", "panda", "damped_input"])
@pytest.mark.parametrize("measured", [False, True])
def test_recorded_outputs_are_the_papers_formulas(name, measured, compiled, monkeypatch):
    monkeypatch.setattr(_kernels, "AVAILABLE", compiled)  # the terms' route; the law is plain
    model = _damped_input() if name == "damped_input" else cached_model(name)
    n = model.nv
    traj = SinusoidTrajectory(model.neutral(), 0.3, 0.4, phase=np.linspace(0, 1, n))
    ctrl = ISSTrackingController(
        model, traj, alpha=0.25, K_p=np.diag(np.linspace(2, 8, n)), K_d=5.0, kappa=2.0
    )
    rng = np.random.default_rng(n)
    N = 9
    t = np.sort(rng.uniform(0, 4, N))
    q = model.neutral() + rng.uniform(-0.5, 0.5, (N, n))
    v = rng.uniform(-1, 1, (N, n))
    x_c = rng.uniform(-2, 2, (N, n))
    phi = rng.uniform(2, 40, N)
    Y = np.hstack([q, v, x_c])
    offset = 0.01 * np.cos(np.arange(n))
    meas = (lambda s: offset * np.sin(s)) if measured else None
    # the simulator's terms at some samples (at the measured q it evaluated), none at others
    q_m = q + np.array([offset * np.sin(s) for s in t]) if measured else q
    known = [model.terms(q_m[k]) if k % 3 == 0 else None for k in range(N)]
    res = record(ctrl, model, t, Y, [{"phi": p} for p in phi], np.array([]), meas,
                 known_terms=known)  # fmt: skip
    for k in range(N):
        g = paper_geometry(model, q_m[k])
        want = paper_law(
            g, traj.evaluate(t[k]), x_c[k], phi[k], 0.25, ctrl.gains.K_p, 5.0 * np.eye(n)
        )
        for key in ("u", "u_o", "p_hat", "q_d"):
            _close(getattr(res, key)[k], want[key], f"{key} at sample {k}")
        _close(res.H_e[k], want["H_e"], f"H_e at sample {k}")
        p = paper_geometry(model, q[k]).T_inv @ v[k]  # (10) at the plant's q
        _close(res.p[k], p, f"p at sample {k}")
        _close(res.H_o[k], 0.5 * np.sum((want["p_hat"] - p) ** 2), f"H_o at sample {k}")
    np.testing.assert_array_equal(res.phi, phi)
