"""Gain tuning on top of :func:`~isstrack_pin.studies.sweeps.run.run_sweep`, of the proposed ISS
controller only (a ``controller`` search bound is refused: compare controllers with a sweep's
``controller`` grid).

Objective (for a scenario: robot, reference, constant disturbance δ): the steady tracking
error under δ,

    J(κ, α, K_p, K_d) = max ‖q_e(t)‖ over the last 20 % of the run  (rad),

with a cap on the input: a run whose peak |u_i| over the output samples exceeds ``cap_u``
(or that fails) is infeasible, J = +inf. Without a cap given, it is the peak |u_i| of the
scenario's default gains: better tracking for no more torque than the defaults use.

Search (all evaluations are sweeps, so each stage runs on all local cores or on a Dask
cluster, and an interrupted tuning resumes from ``sweep.csv``):

1. the scenario's default gains (the paper's tuning 1 for ``paper``) plus ``n_random`` points
   drawn log-uniformly from :data:`SEARCH_BOUNDS`;
2. ``rounds`` refinement rounds: ``batch`` points whose log-gains are the incumbent's plus
   Gaussian steps of standard deviation σ_r = ``sigma``·2⁻ʳ (clipped to the bounds).

This is a batch (1+λ) evolution strategy: derivative-free, because J is a maximum over
samples and the cap makes it discontinuous, and batch-parallel, which a sequential
``scipy.optimize`` method (Nelder–Mead, one evaluation per step) is not.

"Most influential" gains: the two with the largest |Spearman ρ| (rank correlation) between
gain and J over every feasible evaluated point, random and refinement stages together (a
tight cap can leave few feasible random points).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import ConfigurationError
from .sweeps.run import DEFAULT_METRICS, SweepResult, random_points, run_sweep
from .sweeps.scenario import GAIN_NAMES, SweepScenario

__all__ = [
    "SEARCH_BOUNDS",
    "TuneResult",
    "evaluate_objective",
    "influence",
    "objective",
    "tune",
]

#: Default search box (lo, hi) per gain; every range spans at least a decade (log-uniform).
SEARCH_BOUNDS: dict[str, tuple[float, float]] = {
    "kappa": (0.2, 20.0),
    "alpha": (0.02, 1.0),
    "kp": (1.0, 100.0),
    "kd": (1.0, 100.0),
}
_METRICS = (*DEFAULT_METRICS, "steady_qe_norm")


def objective(row: Mapping[str, Any], cap_u: float) -> float:
    """J of a sweep row: its ``steady_qe_norm``, or +inf if it failed or peak |u| > cap_u."""
    if row.get("error"):
        return math.inf
    peak, steady = float(row["peak_u"]), float(row["steady_qe_norm"])
    if not (math.isfinite(peak) and math.isfinite(steady)) or peak > cap_u:
        return math.inf
    return steady


def evaluate_objective(scenario: SweepScenario, gains: Mapping[str, float], cap_u: float) -> float:
    """Simulate one gain set (in this process) and return its J."""
    rows = run_sweep(scenario, points=[gains], workers=1, metrics=_METRICS, progress=False)
    return objective(rows.rows[0], cap_u)


def influence(rows: Sequence[Mapping[str, Any]], cap_u: float) -> dict[str, float]:
    """|Spearman ρ| between each gain and J over the feasible ``rows`` (NaN if undefined)."""
    from scipy.stats import spearmanr

    feas = [r for r in rows if math.isfinite(objective(r, cap_u))]
    J = np.array([objective(r, cap_u) for r in feas])
    out = {}
    for k in GAIN_NAMES:
        g = np.array([float(r[k]) for r in feas])
        if len(feas) < 5 or np.ptp(g) == 0 or np.ptp(J) == 0:
            out[k] = math.nan
        else:
            out[k] = float(abs(spearmanr(g, J).statistic))
    return out


@dataclass
class TuneResult:
    """The best gains found, J there and at the scenario's default gains, every evaluated
    row (with ``objective`` and ``stage``), and the gains ranked by influence."""

    best: dict[str, float]
    best_objective: float
    baseline: dict[str, float]
    baseline_objective: float
    cap_u: float
    rows: list[dict[str, Any]]
    influence: dict[str, float]
    files: dict[str, Path] = field(default_factory=dict)

    @property
    def most_influential(self) -> tuple[str, str]:
        ranked = sorted(
            GAIN_NAMES, key=lambda k: -self.influence[k] if np.isfinite(self.influence[k]) else 1
        )
        return ranked[0], ranked[1]


def tune(
    scenario: SweepScenario | str,
    *,
    cap_u: float | None = None,
    bounds: Mapping[str, tuple[float, float]] | None = None,
    n_random: int = 24,
    rounds: int = 3,
    batch: int = 8,
    sigma: float = 0.5,
    seed: int = 0,
    t_end: float | None = None,
    workers: int | None = None,
    scheduler: Any = None,
    out: str | os.PathLike | None = None,
    progress: bool = True,
) -> TuneResult:
    """Search κ, α, K_p, K_d minimising J (module docstring) with peak |u| ≤ ``cap_u``
    (default: the peak of the scenario's default gains).

    Writes into ``out`` (if given): ``sweep.csv``/``sweep.json`` (the sweep cache),
    ``tune.csv`` (every evaluated row with ``objective`` and ``stage``), ``tune.json``
    (best, baseline, influence, settings) and ``tune.png`` (J over the two most
    influential gains).
    """
    if isinstance(scenario, str):
        scenario = SweepScenario(scenario)
    if t_end is not None:
        scenario = replace(scenario, t_end=t_end)
    if cap_u is not None:
        cap_u = float(cap_u)
        if not math.isfinite(cap_u) or cap_u <= 0:
            raise ConfigurationError(f"the input cap must be a positive number, got {cap_u!r}")
    for name, val in (("n_random", n_random), ("batch", batch)):
        if int(val) != val or val < 1:
            raise ConfigurationError(f"{name} must be a positive integer, got {val!r}")
    if int(rounds) != rounds or rounds < 0:
        raise ConfigurationError(f"rounds must be a non-negative integer, got {rounds!r}")
    if bounds and "controller" in bounds:
        raise ConfigurationError(
            "tune searches the gains of the ISS controller only (kappa, alpha, kp, kd); "
            "compare controllers with a sweep: isstrack sweep --grid controller=..."
        )
    box = dict(SEARCH_BOUNDS, **(bounds or {}))
    lo = np.log([box[k][0] for k in GAIN_NAMES])
    hi = np.log([box[k][1] for k in GAIN_NAMES])
    baseline = scenario.default_gains()
    sweep_kw = {
        "workers": workers,
        "scheduler": scheduler,
        "out": out,
        "metrics": _METRICS,
        "progress": progress,
    }

    stage1 = [baseline, *random_points(n_random, box, seed)]
    res = run_sweep(scenario, points=stage1, **sweep_kw)
    rows = [dict(r, stage=0) for r in res.rows]
    if cap_u is None:
        if rows[0]["error"]:
            raise ConfigurationError(f"the default gains fail ({rows[0]['error']}); pass a cap")
        cap_u = float(rows[0]["peak_u"])
    baseline_J = objective(rows[0], cap_u)
    rng = np.random.default_rng([seed, 1])
    for r in range(int(rounds)):
        best = min(rows, key=lambda row: objective(row, cap_u))
        if not math.isfinite(objective(best, cap_u)):
            break  # nothing feasible to refine about
        centre = np.log([best[k] for k in GAIN_NAMES])
        steps = rng.standard_normal((int(batch), len(GAIN_NAMES))) * sigma * 0.5**r
        cand = np.exp(np.clip(centre + steps, lo, hi))
        pts = [dict(zip(GAIN_NAMES, map(float, c), strict=True)) for c in cand]
        res = run_sweep(scenario, points=pts, **sweep_kw)
        rows += [dict(row, stage=r + 1) for row in res.rows]
    for row in rows:
        row["objective"] = objective(row, cap_u)
    best = min(rows, key=lambda row: row["objective"])
    infl = influence(rows, cap_u)
    result = TuneResult(
        best={k: float(best[k]) for k in GAIN_NAMES},
        best_objective=float(best["objective"]),
        baseline=baseline,
        baseline_objective=baseline_J,
        cap_u=cap_u,
        rows=rows,
        influence=infl,
    )
    if out is not None:
        result.files = _write(result, Path(out), scenario, res)
    return result


def _write(result: TuneResult, out: Path, scenario: SweepScenario, res: SweepResult) -> dict:
    import csv

    cols = [*res.columns[:-2], "objective", "stage", "wall_time_s", "error"]
    csv_path = out / "tune.csv"
    with csv_path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for row in result.rows:  # floats by repr (exact); inf: infeasible, nan: failed run
            w.writerow([repr(row[c]) if isinstance(row[c], float) else row[c] for c in cols])
    summary = {
        "objective": "max ||q_e|| over the last 20% of the run (rad); infeasible if "
        f"peak |u_i| > {result.cap_u:g} or the run failed",
        "cap_u": result.cap_u,
        "scenario": scenario.describe(),
        "best": result.best,
        "best_objective": result.best_objective,
        "baseline": result.baseline,
        "baseline_objective": result.baseline_objective,
        "influence_abs_spearman": result.influence,
        "most_influential": list(result.most_influential),
        "evaluations": len(result.rows),
        "feasible": sum(math.isfinite(r["objective"]) for r in result.rows),
    }
    json_path = out / "tune.json"
    json_path.write_text(json.dumps(_finite(summary), indent=2) + "\n")
    return {"csv": csv_path, "summary": json_path}


def _finite(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj
