"""The paper's section-5 example: models, Figure 1, the κ = 5 run, CSV/JSON outputs."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from isstrack_pin import momentum_geometry
from isstrack_pin.control.feedforward import nominal_input
from isstrack_pin.control.iss_controller import TrackingGains
from isstrack_pin.exceptions import ConfigurationError
from isstrack_pin.models import PaperArm, ReparametrizedModel
from isstrack_pin.simulation.result import SimulationResult
from isstrack_pin.studies.analysis import (
    dissipation_rate,
    dissipation_rate_along,
    iss_bound,
)
from isstrack_pin.studies.paper import (
    PAPER_GAINS,
    PAPER_P0,
    PAPER_Q0,
    figure1_data,
    figure1_rate,
    paper_model,
    run_paper,
    summarize,
    write_outputs,
)
from isstrack_pin.trajectories import PaperTrajectory

LEADING_COLUMNS = [
    "t",
    "q_1",
    "q_2",
    "qd_1",
    "qd_2",
    "p_1",
    "p_2",
    "p_hat_1",
    "p_hat_2",
    "phi",
    "u_1",
    "u_2",
    "H_o",
    "H_e",
    "W",
    "qe_norm",
]
SUMMARY_KEYS = {
    "gains",
    "n_jumps",
    "phi_final",
    "W_initial",
    "W_final",
    "qe_norm_final",
    "dissipation_rate_figure1",
    "wall_time_s",
}
ARRAYS = ("t", "q", "q_d", "p", "p_hat", "phi", "u", "H_o", "H_e", "W", "qdot", "u_o", "u_d")


@pytest.fixture(scope="module")
def run5() -> SimulationResult:
    """Section 5.2 with κ = 5 for 3 s."""
    return run_paper(kappa=5.0, t_end=3.0)


@pytest.fixture(scope="module")
def run_jumps() -> SimulationResult:
    """κ = 0.3 (section 5.4's second observer gain) jumps within the first second."""
    return run_paper(kappa=0.3, t_end=1.0)


# ---- models ------------------------------------------------------------------------------
def test_paper_model_kinds_agree():
    urdf, closed = paper_model("urdf"), paper_model("closed_form")
    assert isinstance(urdf, ReparametrizedModel)
    assert isinstance(closed, PaperArm)
    assert type(paper_model()) is ReparametrizedModel
    rng = np.random.default_rng(54)
    for th in rng.uniform(-np.pi, np.pi, (5, 2)):
        np.testing.assert_allclose(
            urdf.mass_matrix(th), closed.mass_matrix(th), rtol=1e-13, atol=1e-13
        )
        np.testing.assert_allclose(
            urdf.potential_gradient(th), closed.potential_gradient(th), rtol=1e-13, atol=1e-12
        )
        np.testing.assert_allclose(urdf.damping_matrix(th), closed.damping_matrix(th), atol=1e-15)
        np.testing.assert_allclose(urdf.input_matrix(th), closed.input_matrix(th), atol=1e-15)
    # g = 9.8, not Pinocchio's 9.81: ∇V(0) = g·[4.5, 1.5]
    np.testing.assert_allclose(
        urdf.potential_gradient([0.0, 0.0]), [4.5 * 9.8, 1.5 * 9.8], rtol=1e-13
    )


@pytest.mark.parametrize("kind", ["URDF", "paper", "", "pinocchio"])
def test_paper_model_bad_kind(kind):
    with pytest.raises(ConfigurationError, match="urdf"):
        paper_model(kind)


# ---- Figure 1 ----------------------------------------------------------------------------
def test_figure1_rate_is_printed_value():
    assert round(figure1_rate(), 4) == 0.7294


def test_figure1_data_shapes_and_ranges():
    alphas, kps, rate = figure1_data()
    assert alphas.shape == (60,) and kps.shape == (60,) and rate.shape == (60, 60)
    assert alphas[0] == pytest.approx(0.01) and alphas[-1] == pytest.approx(0.5)
    assert kps[0] == pytest.approx(0.1) and kps[-1] == pytest.approx(25.0)
    assert np.all(np.diff(alphas) > 0) and np.all(np.diff(kps) > 0)
    assert np.all(np.isfinite(rate)) and np.all(rate > 0)
    # rows are K_p, columns α; K_d = 10, T = 1, the D term dropped
    for i, j in ((0, 0), (13, 41), (59, 7), (30, 59)):
        g = TrackingGains.create(1, alphas[j], kps[i], 10.0, 1.0)
        assert rate[i, j] == pytest.approx(dissipation_rate(1.0, None, g), rel=1e-14)
    # the rate is a genuine function of both gains (neither axis is constant)
    assert np.ptp(rate[13, :]) > 0.1 and np.ptp(rate[:, 41]) > 0.1
    a, k, r = figure1_data(n_alpha=7, n_kp=4)
    assert a.shape == (7,) and k.shape == (4,) and r.shape == (4, 7)
    np.testing.assert_allclose(a[[0, -1]], [0.01, 0.5])
    np.testing.assert_allclose(k[[0, -1]], [0.1, 25.0])


# ---- the κ = 5 run of section 5.2 ----------------------------------------------------------
def test_run_paper_initial_state(run5, get_model):
    assert run5.t[0] == 0.0 and run5.t[-1] == pytest.approx(3.0)
    assert run5.phi[0] == pytest.approx(15.0, rel=1e-12)  # φ(0) = 3κ
    np.testing.assert_array_equal(run5.q[0], PAPER_Q0)
    np.testing.assert_array_equal(run5.p_hat[0], [0.0, 0.0])
    # p(0) = T(q0) p0(0) (eq 10) with p0(0) = [-1, 2]
    T0 = momentum_geometry(get_model("urdf_arm"), np.zeros(2)).T
    np.testing.assert_allclose(run5.p[0], T0 @ np.array(PAPER_P0), atol=1e-12)
    np.testing.assert_allclose(run5.q_d[0], [0.0, 1.0], atol=1e-15)
    assert run5.qe_norm[0] == pytest.approx(1.0)
    assert run5.W[0] > 0
    np.testing.assert_allclose(run5.W, run5.H_o + run5.H_e, rtol=1e-14)


def test_run_paper_W_decreases(run5):
    assert run5.n_jumps == 0
    np.testing.assert_array_equal(run5.phi, 15.0)
    assert np.all(np.diff(run5.W) < 0)
    assert run5.W[-1] < 0.05 * run5.W[0]
    assert run5.qe_norm[-1] < 0.2 * run5.qe_norm[0]


def test_run_paper_iss_bound(run5, get_model):
    bound = run5.meta["iss_bound"]
    assert isinstance(bound, np.ndarray) and bound.shape == run5.t.shape
    assert np.all(run5.W <= bound)
    # δ = 0: the bound is W(0)e^{-φt} with φ = min(κ, worst rate along the run) (44)
    rate, m_min = run5.meta["worst_dissipation_rate"], run5.meta["m_min"]
    np.testing.assert_allclose(
        bound, iss_bound(run5.t, run5.W[0], 5.0, rate, m_min, 0.0), rtol=1e-14
    )
    g = TrackingGains.create(2, PAPER_GAINS["alpha"], PAPER_GAINS["K_p"], PAPER_GAINS["K_d"], 5.0)
    rates = dissipation_rate_along(get_model("urdf_arm"), run5.q[::5], g)
    assert rate == pytest.approx(rates.min(), rel=1e-12)
    assert 0 < rate < 5.0
    assert run5.meta["gains"] == {"alpha": 0.1, "K_p": 6.0, "K_d": 10.0, "kappa": 5.0}
    assert run5.meta["disturbance"] == [0.0, 0.0]


def test_run_paper_nominal_input(run5, get_model):
    np.testing.assert_allclose(
        run5.u_d,
        nominal_input(get_model("paper_arm"), PaperTrajectory(), run5.t),
        rtol=1e-10,
        atol=1e-10,
    )


def test_run_paper_with_disturbance_respects_iss_bound():
    res = run_paper(kappa=5.0, disturbance=(1.0, 1.0), t_end=1.0)
    bound = res.meta["iss_bound"]
    assert res.meta["disturbance"] == [1.0, 1.0]
    # the steady-state term γ²/(2 m̲ κ φ) with γ = ‖[1, 1]‖ = √2
    phi = min(5.0, res.meta["worst_dissipation_rate"])
    floor = 2.0 / (2.0 * res.meta["m_min"] * 5.0 * phi)
    assert bound[-1] - res.W[0] * np.exp(-phi * res.t[-1]) == pytest.approx(floor, rel=1e-12)
    assert np.all(res.W <= bound)


def test_run_paper_closed_form_matches_urdf():
    a = run_paper(kappa=5.0, t_end=0.5)
    b = run_paper(kappa=5.0, t_end=0.5, model="closed_form")
    np.testing.assert_allclose(a.q, b.q, atol=1e-6)
    np.testing.assert_allclose(a.W, b.W, rtol=1e-5)


def test_run_paper_jumps(run_jumps):
    """φ(0) = 3κ, then φ⁺ = φ + κ at each jump; the jump times are samples of the run."""
    assert run_jumps.phi[0] == pytest.approx(0.9, rel=1e-12)
    assert run_jumps.n_jumps >= 1
    assert run_jumps.phi[-1] == pytest.approx(0.9 + 0.3 * run_jumps.n_jumps, rel=1e-12)
    assert np.all(np.isin(run_jumps.jump_times, run_jumps.t))
    assert np.all(np.diff(run_jumps.t) >= 0)


# ---- outputs -------------------------------------------------------------------------------
def test_write_outputs_csv_layout(run5, tmp_path):
    files = write_outputs(run5, tmp_path / "out")
    assert files["csv"] == tmp_path / "out" / "trajectory.csv"
    assert files["summary"] == tmp_path / "out" / "summary.json"
    with files["csv"].open(newline="") as fh:
        rows = list(csv.reader(fh))
    header, body = rows[0], np.array(rows[1:], dtype=float)
    assert header[: len(LEADING_COLUMNS)] == LEADING_COLUMNS
    assert len(header) > len(LEADING_COLUMNS)
    assert len(set(header)) == len(header)
    assert body.shape == (len(run5.t), len(header))
    t = body[:, 0]
    assert len(t) >= 100 * 3.0 + 1
    assert np.max(np.diff(t)) <= 0.01 + 1e-9
    col = {name: body[:, i] for i, name in enumerate(header)}
    np.testing.assert_array_equal(col["phi"], run5.phi)
    np.testing.assert_array_equal(col["W"], run5.W)
    np.testing.assert_array_equal(col["qe_norm"], run5.qe_norm)
    np.testing.assert_array_equal(col["qd_2"], run5.q_d[:, 1])
    np.testing.assert_array_equal(col["u_1"], run5.u[:, 0])


def test_write_outputs_summary(run5, tmp_path):
    files = write_outputs(run5, tmp_path)
    summary = json.loads(files["summary"].read_text())
    assert SUMMARY_KEYS <= set(summary)
    assert summary == json.loads(json.dumps(summarize(run5)))
    assert summary["gains"] == {"alpha": 0.1, "K_p": 6.0, "K_d": 10.0, "kappa": 5.0}
    assert summary["n_jumps"] == 0
    assert summary["phi_final"] == 15.0
    assert summary["W_initial"] == pytest.approx(float(run5.W[0]), rel=1e-15)
    assert summary["W_final"] == pytest.approx(float(run5.W[-1]), rel=1e-15)
    assert summary["qe_norm_final"] == pytest.approx(float(run5.qe_norm[-1]), rel=1e-15)
    assert round(summary["dissipation_rate_figure1"], 4) == 0.7294
    assert summary["wall_time_s"] > 0


@pytest.mark.parametrize("which", ["run5", "run_jumps"])
def test_csv_round_trip(which, request, tmp_path):
    res = request.getfixturevalue(which)
    back = SimulationResult.from_csv(write_outputs(res, tmp_path)["csv"], meta={"x": 1})
    for name in ARRAYS:
        np.testing.assert_array_equal(getattr(back, name), getattr(res, name), err_msg=name)
    np.testing.assert_array_equal(back.jump_times, res.jump_times)
    assert back.n_jumps == res.n_jumps
    assert back.meta == {"x": 1}


def test_csv_round_trip_keeps_simultaneous_jumps(tmp_path):
    """Two jumps at one instant (``ISSTrackingController.jump`` may apply k > 1 at once; the
    simulator then lists the time k times but records one sample there)."""
    t = np.array([0.0, 0.25, 0.3, 0.5])
    n, N = 2, len(t)
    vec = np.arange(N * n, dtype=float).reshape(N, n) / 10.0
    res = SimulationResult(
        t=t,
        q=vec,
        q_d=vec + 1,
        p=vec + 2,
        p_hat=vec + 3,
        phi=np.array([0.9, 0.9, 1.5, 1.5]),
        u=vec + 4,
        H_o=np.ones(N),
        H_e=np.ones(N),
        W=2 * np.ones(N),
        qdot=vec + 5,
        u_o=vec + 6,
        u_d=vec + 7,
        jump_times=np.array([0.3, 0.3]),
    )
    back = SimulationResult.from_csv(res.to_csv(tmp_path / "r.csv"))
    np.testing.assert_array_equal(back.q, res.q)
    assert back.n_jumps == 2
    np.testing.assert_array_equal(back.jump_times, [0.3, 0.3])
