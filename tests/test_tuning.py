"""Gain tuning: the objective, the influence ranking, and a search that beats the paper's
tuning 1 on the 2-link arm under δ = [1, 1]."""

from __future__ import annotations

import csv
import itertools
import json
import math

import numpy as np
import pytest

from isstrack_pin.exceptions import ConfigurationError
from isstrack_pin.plots.tuning import plot_tuning
from isstrack_pin.studies.sweeps.scenario import SweepScenario
from isstrack_pin.studies.tuning import TuneResult, evaluate_objective, influence, objective, tune

TUNING_1 = {"kappa": 1.0, "alpha": 0.1, "kp": 6.0, "kd": 10.0}  # sections 5.2-5.3
CAP_U = 200.0  # tuning 1 peaks at about 141 N·m (the initial momentum error), so it is feasible
PAPER_DISTURBED = SweepScenario("paper", disturbance=(1.0, 1.0), t_end=5.0, rtol=1e-5, atol=1e-8)


def row(steady=0.1, peak=10.0, error="", **gains):
    return {"steady_qe_norm": steady, "peak_u": peak, "error": error, **TUNING_1, **gains}


def test_objective_is_the_steady_error_with_an_input_cap():
    assert objective(row(0.3, 50.0), cap_u=100.0) == 0.3
    assert objective(row(0.3, 100.0), cap_u=100.0) == 0.3  # the cap itself is allowed
    assert objective(row(0.3, 100.5), cap_u=100.0) == math.inf
    assert objective(row(math.nan, math.nan, "SimulationError: x"), cap_u=100.0) == math.inf
    assert objective(row(math.nan, 1.0), cap_u=100.0) == math.inf


def test_influence_ranks_by_rank_correlation():
    rng = np.random.default_rng(0)
    rows = []
    for _ in range(60):
        kp, kd, kappa, alpha = np.exp(rng.uniform(-2, 2, 4))
        # J falls with kp exactly, with kd partly (noise), independent of kappa and alpha
        J = 1.0 / kp + 0.2 / kd + 0.05 * rng.random()
        rows.append(row(J, 1.0, kappa=kappa, alpha=alpha, kp=kp, kd=kd))
    rows.append(row(0.01, 1e9, kp=1e6))  # infeasible rows are left out
    infl = influence(rows, cap_u=10.0)
    assert infl["kp"] > infl["kd"] > max(infl["kappa"], infl["alpha"])
    assert max(infl["kappa"], infl["alpha"]) < 0.35
    res = TuneResult(TUNING_1, 0.0, TUNING_1, 1.0, 10.0, rows, infl)
    assert res.most_influential == ("kp", "kd")


def test_bad_tuning_settings():
    with pytest.raises(ConfigurationError, match="cap"):
        tune(PAPER_DISTURBED, cap_u=-1.0, progress=False)
    with pytest.raises(ConfigurationError, match="batch"):
        tune(PAPER_DISTURBED, cap_u=1.0, batch=0, progress=False)


def test_tune_beats_tuning_1_on_the_paper_arm(tmp_path):
    res = tune(
        PAPER_DISTURBED,
        cap_u=CAP_U,
        n_random=8,
        rounds=2,
        batch=4,
        bounds={"kappa": (0.5, 20.0), "alpha": (0.02, 1.0), "kp": (1.0, 50.0), "kd": (1.0, 50.0)},
        seed=1,
        workers=2,
        out=tmp_path,
        progress=False,
    )
    # tuning 1's objective, computed independently of the search with the same function
    J1 = evaluate_objective(PAPER_DISTURBED, TUNING_1, CAP_U)
    assert 0.1 < J1 < 1.0 and res.baseline_objective == J1
    assert res.best_objective < 0.8 * J1, (res.best, res.best_objective, J1)
    # the reported best reproduces in a fresh in-process run, within the cap
    assert evaluate_objective(PAPER_DISTURBED, res.best, CAP_U) == res.best_objective
    assert len(res.rows) == 1 + 8 + 2 * 4
    assert {r["stage"] for r in res.rows} == {0, 1, 2}
    # files: every evaluated row with its objective; the summary; the plot
    with res.files["csv"].open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == len(res.rows)
    assert min(float(r["objective"]) for r in rows) == res.best_objective
    summary = json.loads(res.files["summary"].read_text())
    assert summary["best"] == res.best and summary["baseline_objective"] == J1
    assert summary["most_influential"] == list(res.most_influential)
    png = plot_tuning(res, tmp_path / "tune.png")
    assert png.read_bytes().startswith(b"\x89PNG\r\n\x1a\n")


def test_default_cap_is_the_peak_input_of_the_default_gains():
    from isstrack_pin.studies.paper import run_paper

    sc = SweepScenario("paper", disturbance=(1.0, 1.0), t_end=1.0, rtol=1e-4, atol=1e-7)
    res = tune(sc, n_random=1, rounds=0, workers=1, progress=False)
    direct = run_paper(1.0, [1.0, 1.0], t_end=1.0, rtol=1e-4, atol=1e-7)  # tuning 1
    assert res.cap_u == np.max(np.abs(direct.u))
    assert res.baseline == TUNING_1 and math.isfinite(res.baseline_objective)
    assert res.best_objective <= res.baseline_objective


# ---- issue 17: the incumbent moves with every round --------------------------------------------
#: a known optimum inside the search box, far from the default gains
OPTIMUM = {"kappa": 6.0, "alpha": 0.3, "kp": 40.0, "kd": 3.0}


def _fake_sweep(calls):
    """run_sweep with J = Σ (ln g − ln g*)² (a bowl in log-gains, minimum 0 at OPTIMUM) instead
    of simulations; every point feasible."""
    from isstrack_pin.studies.sweeps.run import SweepResult

    def run(scenario, *, points, **kwargs):
        calls.append([dict(p) for p in points])
        rows = []
        for p in points:
            J = sum(math.log(float(p[k]) / v) ** 2 for k, v in OPTIMUM.items())
            rows.append({**p, "steady_qe_norm": J, "peak_u": 1.0, "error": ""})
        return SweepResult(rows, (), len(rows), 0, None)

    return run


def test_the_refinement_rounds_move_the_incumbent_to_a_known_optimum(monkeypatch):
    """Each round is centred on the best point so far, so the incumbent walks to the bowl's
    minimum (J = 1e-5 here); centred on the first stage's best for ever, it stays at 0.2."""
    import isstrack_pin.studies.tuning as tuning

    calls = []
    monkeypatch.setattr(tuning, "run_sweep", _fake_sweep(calls))
    res = tune("paper", cap_u=10.0, n_random=8, rounds=10, batch=16, sigma=1.0, progress=False)
    assert len(calls) == 11  # the first stage and ten rounds
    stage0 = min(r["objective"] for r in res.rows if r["stage"] == 0)
    assert stage0 > 0.5  # the first stage alone is far from the optimum
    assert res.best_objective < 1e-3
    for k, v in OPTIMUM.items():
        assert res.best[k] == pytest.approx(v, rel=0.02), k
    best_so_far = [
        min(r["objective"] for r in res.rows if r["stage"] <= s) for s in range(len(calls))
    ]
    assert sum(b < a for a, b in itertools.pairwise(best_so_far)) >= 5  # it moved, often
