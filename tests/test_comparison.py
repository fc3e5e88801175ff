"""The comparison study of section 5.4: the paper's orders of magnitude and ordering, the
files it writes, the summary measures, the disturbance and arm scenarios."""

from __future__ import annotations

import csv
import warnings

import numpy as np
import pytest

from isstrack_pin.control.registry import controller_names
from isstrack_pin.exceptions import ConfigurationError
from isstrack_pin.models import load_robot
from isstrack_pin.plots.comparison import plot_figure7
from isstrack_pin.studies.comparison import (
    SUMMARY_COLUMNS,
    WARM_UP_SPAN,
    ControllerRun,
    arm_scenario,
    paper_scenario,
    run_comparison,
    run_controller,
    summary_row,
)

_CACHE: dict = {}


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """The default study (section 5.4, all seven controllers), run once per session."""
    if "paper" not in _CACHE:
        out = tmp_path_factory.mktemp("figure7")
        _CACHE["paper"] = (run_comparison(out_dir=out), out)
    return _CACHE["paper"]


def final(study, name):
    return study[0].runs[name].qe_norm[-1]


def within_decade(value, paper):
    return paper / 10.0 <= value <= paper * 10.0


@pytest.mark.parametrize(
    ("name", "paper"),
    [
        ("iss-tuning-1", 7e-6),
        ("iss-tuning-2", 2e-3),
        ("filtered-17", 2e-2),
        ("dirty-derivative-11", 0.1),
    ],
)
def test_final_errors_have_the_papers_order_of_magnitude(study, name, paper):
    assert within_decade(final(study, name), paper), final(study, name)


def test_finite_time_18_reaches_the_numerical_floor(study):
    """The paper's 2e-7 is, as it says, numerical precision: MATLAB's ode45 at AbsTol 1e-6. At
    the same tolerances the error ends at ≈ 1e-6 (1e-8 at atol 1e-9: it scales with atol)."""
    assert final(study, "finite-time-18") < 1e-5
    run = study[0].runs["finite-time-18"]
    assert run.qe_norm[run.t <= 5.0].min() > 1e-3  # not converged halfway: finite time late


def test_ordering_of_final_errors_matches_the_paper(study):
    """Paper: [18] < tuning 1 < tuning 2 < [17] < [11]."""
    order = ["finite-time-18", "iss-tuning-1", "iss-tuning-2", "filtered-17", "dirty-derivative-11"]
    values = [final(study, n) for n in order]
    assert values == sorted(values), dict(zip(order, values, strict=True))


def test_initial_input_deviation_matches_the_paper(study):
    """At t = 0.01 s: ‖u − u_d‖ ≈ 102 (tuning 1, the largest of the position-only laws) and
    ≈ 15 (tuning 2)."""
    runs = study[0].runs
    assert runs["iss-tuning-1"].udiff_norm[0] == pytest.approx(102.0, rel=0.02)
    assert runs["iss-tuning-2"].udiff_norm[0] == pytest.approx(15.0, rel=0.02)
    position_only = [n for n in controller_names() if n != "oracle-velocity"]
    first = {n: runs[n].udiff_norm[0] for n in position_only}
    assert max(first, key=first.get) == "iss-tuning-1"


def test_sliding_mode_19_chatters(study):
    """[19]: ‖u − u_d‖ swings between ≈ 8 and ≈ 24 over the last second (paper: 8 to 24);
    ‖q_e‖ oscillates there between ≈ 4e-5 and 2.6e-2 (the paper's end value ≈ 1e-3 lies inside)."""
    run = study[0].runs["sliding-mode-19"]
    last = run.t >= run.t[-1] - 1.0
    assert 5.0 < run.udiff_norm[last].min() < 12.0
    assert 18.0 < run.udiff_norm[last].max() < 32.0
    assert run.qe_norm[last].min() < 1e-3 < run.qe_norm[last].max() < 5e-2
    rows = {r["controller"]: r for r in study[0].summary}
    smooth = max(r["chattering"] for n, r in rows.items() if n != "sliding-mode-19")
    assert rows["sliding-mode-19"]["chattering"] > 50 * smooth


def test_oracle_converges(study):
    run = study[0].runs["oracle-velocity"]
    assert run.qe_norm[-1] < 1e-6 and run.qe_norm[0] > 0.5
    assert summary_row(run)["settle_time_1e-2"] < 1.0


def test_files_written(study):
    res, out = study
    for name in controller_names():
        with (out / f"{name}.csv").open() as fh:
            rows = list(csv.reader(fh))
        assert rows[0] == ["t", "qe_norm", "udiff_norm", "u_1", "u_2"]
        t = np.array([float(r[0]) for r in rows[1:]])
        assert t[0] == pytest.approx(0.01) and t[-1] == pytest.approx(10.0)
        assert np.diff(t).max() <= 0.01 + 1e-12  # 100 Hz or finer
        np.testing.assert_allclose(
            [float(x) for x in rows[-1][1:]],
            [res.runs[name].qe_norm[-1], res.runs[name].udiff_norm[-1], *res.runs[name].u[-1]],
        )
    with (out / "summary.csv").open() as fh:
        summary = list(csv.DictReader(fh))
    assert tuple(summary[0]) == SUMMARY_COLUMNS
    assert [r["controller"] for r in summary] == list(controller_names())
    assert plot_figure7(res, out / "figure7.png").stat().st_size > 20_000


def test_summary_row_by_hand():
    t = np.linspace(9.0, 11.0, 201)
    e = np.where(t < 10.0, 0.5, 1e-3)
    u = np.zeros((t.size, 2))
    u[t >= 10.0, 0] = np.where(np.arange((t >= 10.0).sum()) % 2 == 0, 1.0, -1.0)
    run = ControllerRun("x", "x", t, e, np.full(t.size, 2.0), u, 0.5, "test")
    row = summary_row(run)
    assert row["final_qe_norm"] == 1e-3
    assert row["settle_time_1e-2"] == pytest.approx(10.0)
    assert row["integral_qe_norm"] == pytest.approx(0.5 * 1.0 + 1e-3 * 1.0, rel=1e-2)
    assert row["peak_udiff"] == 2.0 and row["rms_udiff"] == pytest.approx(2.0)
    # last second [10, 11]: 101 samples alternating ±1 in u_1 → 100 jumps of 2 in 1 s
    assert row["chattering"] == pytest.approx(200.0, rel=1e-9)
    never = ControllerRun("y", "y", t, np.full(t.size, 0.5), np.zeros(t.size), u, 0.0, "")
    assert np.isnan(summary_row(never)["settle_time_1e-2"])


def test_closed_form_arm_gives_the_same_runs():
    """PaperArm (eqs 51–53, 56) and the URDF through Pinocchio: the same study."""
    a = run_controller("filtered-17", paper_scenario("urdf", t_end=2.0))
    b = run_controller("filtered-17", paper_scenario("closed_form", t_end=2.0))
    np.testing.assert_allclose(a.qe_norm, b.qe_norm, rtol=1e-5, atol=1e-9)
    np.testing.assert_allclose(a.u, b.u, rtol=1e-5, atol=1e-8)


def test_disturbance_every_controller_has_a_steady_error_and_iss_shrinks_with_kappa():
    """δ = [1, 1] (section 5.3): no law rejects it exactly; the proposed scheme's steady error
    shrinks as κ grows (ISS gain γ²/(2m̲κφ) of eq 42)."""
    res = run_comparison(
        paper_scenario(t_end=6.0),
        controllers=["filtered-17", "oracle-velocity"],
        disturbance=[1.0, 1.0],
        iss_kappas=(1.0, 5.0, 10.0),
    )
    rows = {r["controller"]: r for r in res.summary}
    for row in rows.values():
        assert row["max_qe_norm_last_1s"] > 1e-3  # a steady error, not convergence
    steady = [rows[f"iss-kappa-{k:g}"]["max_qe_norm_last_1s"] for k in (1, 5, 10)]
    assert steady[0] > steady[1] > steady[2], steady


def test_noise_is_seeded_and_reaches_the_controller():
    sc = paper_scenario(t_end=0.3)
    clean = run_controller("filtered-17", sc)
    a = run_controller("filtered-17", sc, noise_std=1e-3, seed=3)
    b = run_controller("filtered-17", sc, noise_std=1e-3, seed=3)
    np.testing.assert_array_equal(a.u, b.u)
    # K1 = 50 on a 1e-3 rad noise: the inputs differ by about 0.05 N·m
    assert 1e-3 < np.abs(a.u - clean.u).max() < 1.0


def test_unknown_names_and_bad_values_raise():
    with pytest.raises(ConfigurationError, match="unknown controller"):
        run_comparison(controllers=["pid"])
    with pytest.raises(ConfigurationError, match="noise"):
        run_comparison(controllers=["filtered-17"], noise_std=-1.0)
    with pytest.raises(ConfigurationError, match="disturbance"):
        run_controller("filtered-17", paper_scenario(t_end=0.1), disturbance=[1.0, 2.0, 3.0])


@pytest.fixture(scope="module")
def panda_study():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return run_comparison(arm_scenario("panda", t_end=5.0))


@pytest.mark.parametrize(
    ("name", "bound"),
    [
        ("iss-tuning-1", 1e-3),
        ("finite-time-18", 1e-6),
        ("dirty-derivative-11", 0.05),
        ("oracle-velocity", 1e-6),
        ("filtered-17", 0.25),  # decays at < 0.5 s⁻¹ by structure (filtered_17 docstring)
    ],
)
def test_default_gains_converge_on_panda(panda_study, name, bound):
    run = panda_study.runs[name]
    assert run.qe_norm[0] == pytest.approx(0.2 * np.sqrt(7))
    assert run.qe_norm[-1] < bound * run.qe_norm[0] / 0.53, run.qe_norm[-1]


def test_sliding_mode_19_needs_joint_damping_on_panda(panda_study):
    """[19] has no damping of its own: on the Panda (URDF damping 0.003) ‖q_e‖ grows; with
    joint damping 2·diag(M(q_ref)) N·m·s/rad it decays."""
    undamped = panda_study.runs["sliding-mode-19"]
    assert undamped.qe_norm[-1] > undamped.qe_norm[0]
    sc = arm_scenario("panda", t_end=5.0)
    damping = 2.0 * np.diag(sc.model.mass_matrix(sc.trajectory.evaluate(0.0)[0]))
    damped = load_robot("panda", damping=list(damping))
    sc.model = damped
    run = run_controller("sliding-mode-19", sc)
    assert run.qe_norm[-1] < 0.4 * run.qe_norm[0]


@pytest.mark.parametrize("rate", [None, 1000.0])
def test_each_run_is_warmed_up_untimed_and_its_compile_time_kept_apart(rate, monkeypatch):
    """Issue 16: the first run's wall time included numba's one-off compile (35 s). Each run
    now has an untimed warm-up over its first 0.01 s (same controller, same path), whose time
    is ``compile_time_s``, apart from ``wall_time_s``."""
    from isstrack_pin.simulation import sample_and_hold as sampled_loop
    from isstrack_pin.studies import comparison

    spans = []
    real = {"continuous": comparison.simulate_continuous, "sampled": sampled_loop.simulate_sampled}

    def spy(kind):
        def run(*args, **kwargs):
            spans.append(kwargs["t_span"])
            return real[kind](*args, **kwargs)

        return run

    monkeypatch.setattr(comparison, "simulate_continuous", spy("continuous"))
    monkeypatch.setattr(sampled_loop, "simulate_sampled", spy("sampled"))
    scenario = paper_scenario(t_end=0.3)
    run = run_controller("iss-tuning-1", scenario, control_rate=rate)
    assert spans == [(0.01, 0.01 + WARM_UP_SPAN), (0.01, 0.3)]  # the warm-up, then the run
    assert run.t[-1] == pytest.approx(0.3) and run.compile_time > 0.0
    row = summary_row(run)
    assert row["compile_time_s"] == run.compile_time and row["wall_time_s"] == run.wall_time
    spans.clear()
    cold = run_controller("iss-tuning-1", scenario, control_rate=rate, warm_up=False)
    assert spans == [(0.01, 0.3)] and cold.compile_time == 0.0
    np.testing.assert_array_equal(cold.qe_norm, run.qe_norm)  # the warm-up changes nothing
