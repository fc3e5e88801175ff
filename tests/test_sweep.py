"""Sweeps: designs, metrics against direct runs, local pool and Dask against the in-process
backend, resuming, per-run errors."""

from __future__ import annotations

import csv
import itertools
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from isstrack_pin.exceptions import ConfigurationError, IsstrackError, SimulationError
from isstrack_pin.studies.paper import run_paper
from isstrack_pin.studies.sweeps.run import (
    DEFAULT_METRICS,
    METRICS,
    run_sweep,
    steady_qe_norm,
)
from isstrack_pin.studies.sweeps.scenario import SweepScenario

COLUMNS = ["kappa", "alpha", "kp", "kd", *DEFAULT_METRICS, "wall_time_s", "error"]
#: short, loose-but-honest runs: the backends are compared with each other, not with the paper
FAST = SweepScenario("paper", disturbance=(1.0, 1.0), t_end=1.0, rtol=1e-4, atol=1e-7)


def read_rows(path: Path) -> tuple[list[str], list[dict[str, str]]]:
    with path.open(newline="") as fh:
        reader = csv.DictReader(fh)
        return list(reader.fieldnames or []), list(reader)


def without_wall_time(rows):
    """The rows without the wall time, NaN (a baseline's W) as "nan" so that equal rows
    compare equal."""
    nan = lambda v: "nan" if isinstance(v, float) and math.isnan(v) else v  # noqa: E731
    return [{k: nan(v) for k, v in r.items() if k != "wall_time_s"} for r in rows]


# ---- designs: bad input -----------------------------------------------------------------
@pytest.mark.parametrize(
    "kwargs, fragment",
    [
        ({"grid": {"gamma": [1.0]}}, "unknown parameter 'gamma'"),
        ({"grid": {"kp": [1.0, -2.0]}}, "positive"),
        ({"grid": {"kp": [0.0]}}, "positive"),
        ({"grid": {"kp": [math.nan]}}, "positive"),
        ({"random": 3, "ranges": {"kp": (5.0, 1.0)}}, "lo < hi"),
        ({"random": 3, "ranges": {"kp": (-1.0, 1.0)}}, "positive"),
        ({"random": 3}, "range"),
        ({"ranges": {"kp": (1.0, 2.0)}}, "random"),
        ({"grid": {"kp": [1.0]}, "random": 2, "ranges": {"kp": (1.0, 2.0)}}, "both"),
    ],
)
def test_bad_designs_raise_configuration_errors(kwargs, fragment):
    with pytest.raises(ConfigurationError, match=fragment):
        run_sweep(FAST, workers=1, progress=False, **kwargs)


# ---- metrics against independent runs --------------------------------------------------
def test_paper_rows_match_run_paper_called_directly():
    res = run_sweep(FAST, grid={"kappa": [2.0]}, base={"kp": 8.0}, workers=1, progress=False)
    (row,) = res.rows
    direct = run_paper(
        2.0,
        [1.0, 1.0],
        t_end=1.0,
        gains={"alpha": 0.1, "K_p": 8.0, "K_d": 10.0},
        rtol=1e-4,
        atol=1e-7,
    )
    assert (row["kappa"], row["alpha"], row["kp"], row["kd"]) == (2.0, 0.1, 8.0, 10.0)
    assert row["final_qe_norm"] == direct.qe_norm[-1]
    assert row["final_qe_norm"] == pytest.approx(np.hypot(*(direct.q[-1] - direct.q_d[-1])), 1e-14)
    assert row["final_W"] == direct.W[-1]
    assert row["jumps"] == len(direct.jump_times)
    assert row["peak_u"] == np.max(np.abs(direct.u))
    assert row["error"] == "" and row["wall_time_s"] > 0
    assert list(res.rows[0]) == COLUMNS


def test_steady_qe_norm_is_the_max_over_the_last_fifth():
    class Fake:
        t = np.linspace(0.0, 10.0, 11)
        qe_norm = np.array([9.0, 8, 7, 6, 5, 4, 3, 2, 0.5, 1.5, 0.1])

    # t >= 8: samples 8, 9, 10 -> max(0.5, 1.5, 0.1)
    assert steady_qe_norm(Fake()) == 1.5
    assert steady_qe_norm(Fake(), fraction=0.05) == 0.1
    Fake.u = np.array([[1.0, -7.5], [3.0, 2.0]])
    assert METRICS["peak_u"](Fake()) == 7.5  # |u_i|: a negative peak counts


def test_robot_scenario_is_the_one_isstrack_run_simulates(tmp_path):
    """The same numbers as `isstrack run ROBOT` with its defaults (sine about neutral)."""
    from isstrack_pin.cli import main

    out = tmp_path / "run"
    argv = ["run", "two_link_vertical", "--t-end", "1", "--rtol", "1e-4", "--atol", "1e-7"]
    assert (
        main([*argv, "--disturbance", "0.5", "--no-html", "--no-plots", "-q", "--out", str(out)])
        == 0
    )
    with (out / "trajectory.csv").open() as fh:
        samples = list(csv.DictReader(fh))
    last = samples[-1]
    u = np.array([[float(r["u_1"]), float(r["u_2"])] for r in samples])
    sc = SweepScenario("two_link_vertical", disturbance=(0.5,), t_end=1.0, rtol=1e-4, atol=1e-7)
    (row,) = run_sweep(sc, workers=1, progress=False).rows
    assert row["kappa"] == 5.0  # `isstrack run`'s default κ
    assert row["final_qe_norm"] == pytest.approx(float(last["qe_norm"]), rel=1e-12)
    assert row["final_W"] == pytest.approx(float(last["W"]), rel=1e-12)
    assert row["peak_u"] == pytest.approx(np.abs(u).max(), rel=1e-12)


# ---- backends ----------------------------------------------------------------------------
GRID = {"kappa": [1.0, 4.0], "kd": [5.0, 10.0]}


@pytest.fixture(scope="module")
def in_process(tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    return run_sweep(FAST, grid=GRID, workers=1, out=out, progress=False)


def test_in_process_sweep_writes_the_csv(in_process):
    header, rows = read_rows(in_process.path)
    assert header == COLUMNS
    expected = [(a, b) for a, b in itertools.product(GRID["kappa"], GRID["kd"])]
    assert [(float(r["kappa"]), float(r["kd"])) for r in rows] == expected
    assert all(r["error"] == "" for r in rows)
    for r, mem in zip(rows, in_process.rows, strict=True):
        for c in COLUMNS[:-1]:
            assert float(r[c]) == mem[c]  # repr round trip: exact
    assert in_process.computed == 4 and in_process.reused == 0


def test_process_pool_matches_in_process(in_process, tmp_path):
    pool = run_sweep(FAST, grid=GRID, workers=2, out=tmp_path, progress=False)
    assert without_wall_time(pool.rows) == without_wall_time(in_process.rows)
    assert read_rows(pool.path)[1] != [] and pool.computed == 4


@pytest.fixture(scope="module")
def dask_cluster():
    import distributed  # in the [test] extra

    cluster = distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
    )
    yield cluster
    cluster.close()


def test_dask_cluster_matches_the_local_backend(dask_cluster, in_process, tmp_path):
    res = run_sweep(
        FAST, grid=GRID, scheduler=dask_cluster.scheduler_address, out=tmp_path, progress=False
    )
    assert without_wall_time(res.rows) == without_wall_time(in_process.rows)
    # the runs went to the cluster: its scheduler has seen the four tasks finish
    prefix = dask_cluster.scheduler.task_prefixes.get("evaluate")
    assert prefix is not None and prefix.state_counts["memory"] >= 4
    header, rows = read_rows(res.path)
    assert header == COLUMNS and len(rows) == 4


def test_cli_sweep_on_the_cluster(dask_cluster, in_process, tmp_path):
    from isstrack_pin.cli import main

    argv = ["sweep", "paper", "--disturbance", "1,1", "--t-end", "1", "--rtol", "1e-4"]
    argv += ["--atol", "1e-7", "--grid", "kappa=1,4", "--grid", "kd=5,10", "-q"]
    assert main([*argv, "--scheduler", dask_cluster.scheduler_address, "--out", str(tmp_path)]) == 0
    _, rows = read_rows(tmp_path / "sweep.csv")
    _, local = read_rows(in_process.path)
    assert without_wall_time(rows) == without_wall_time(local)


def test_dask_accepts_a_client(dask_cluster, in_process):
    from distributed import Client

    with Client(dask_cluster) as client:
        res = run_sweep(FAST, grid=GRID, scheduler=client, progress=False)
    assert without_wall_time(res.rows) == without_wall_time(in_process.rows)


def test_missing_dask_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import now raises ImportError
    with pytest.raises(IsstrackError, match=r"isstrack_pin\[dask\]"):
        run_sweep(FAST, grid=GRID, scheduler="tcp://127.0.0.1:1", progress=False)


# ---- resuming and errors -----------------------------------------------------------------
@pytest.fixture
def counted(monkeypatch):
    """Count (and optionally fail) simulations run in this process."""
    calls: list[tuple[float, ...]] = []
    real = SweepScenario.simulate
    fail: dict[str, object] = {}

    def simulate(self, kappa, alpha, kp, kd, **kw):
        calls.append((kappa, alpha, kp, kd))
        if "raise_at" in fail and kappa == fail["raise_at"]:
            raise SimulationError("provoked failure\nsecond line")
        if "interrupt_after" in fail and len(calls) > fail["interrupt_after"]:
            raise KeyboardInterrupt
        return real(self, kappa, alpha, kp, kd, **kw)

    monkeypatch.setattr(SweepScenario, "simulate", simulate)
    return calls, fail


def test_resume_skips_rows_already_written(counted, tmp_path, in_process):
    calls, _ = counted
    part = run_sweep(
        FAST, grid={"kappa": [1.0], "kd": [5.0, 10.0]}, workers=1, out=tmp_path, progress=False
    )
    assert len(calls) == 2 and part.computed == 2
    full = run_sweep(FAST, grid=GRID, workers=1, out=tmp_path, progress=False)
    assert len(calls) == 4  # only the two κ = 4 rows were simulated
    assert (full.computed, full.reused) == (2, 2)
    assert without_wall_time(full.rows) == without_wall_time(in_process.rows)
    assert [r["wall_time_s"] for r in full.rows[:2]] == [r["wall_time_s"] for r in part.rows]
    again = run_sweep(FAST, grid=GRID, workers=1, out=tmp_path, progress=False)
    assert len(calls) == 4 and again.computed == 0
    assert len(read_rows(tmp_path / "sweep.csv")[1]) == 4


def test_interrupted_sweep_keeps_finished_rows_and_resumes(counted, tmp_path):
    calls, fail = counted
    fail["interrupt_after"] = 3
    with pytest.raises(KeyboardInterrupt):
        run_sweep(FAST, grid=GRID, workers=1, out=tmp_path, progress=False)
    assert len(read_rows(tmp_path / "sweep.csv")[1]) == 3
    # a line cut short by the interruption is recomputed, not misread
    with (tmp_path / "sweep.csv").open("a") as fh:
        fh.write("4.0,0.1,6.0,10.0,0.12")
    del fail["interrupt_after"]
    res = run_sweep(FAST, grid=GRID, workers=1, out=tmp_path, progress=False)
    assert (res.computed, res.reused) == (1, 3)
    assert calls[-1] == (4.0, 0.1, 6.0, 10.0) and len(calls) == 5
    assert all(r["error"] == "" for r in res.rows)


def test_a_failing_run_records_its_error_and_the_sweep_goes_on(counted, tmp_path):
    calls, fail = counted
    fail["raise_at"] = 4.0
    res = run_sweep(FAST, grid={"kappa": [1.0, 4.0, 2.0]}, workers=1, out=tmp_path, progress=False)
    assert len(calls) == 3
    bad = res.rows[1]
    assert bad["error"] == "SimulationError: provoked failure"
    assert all(math.isnan(bad[m]) for m in DEFAULT_METRICS)
    assert all(
        r["error"] == "" and math.isfinite(r["final_qe_norm"]) for r in (res.rows[0], res.rows[2])
    )
    _, rows = read_rows(tmp_path / "sweep.csv")
    assert rows[1]["error"] == "SimulationError: provoked failure"
    assert all(rows[1][m] == "" for m in DEFAULT_METRICS) and rows[1]["kappa"] == "4.0"
    # an error row is a finished run: resuming does not recompute it
    again = run_sweep(
        FAST, grid={"kappa": [1.0, 4.0, 2.0]}, workers=1, out=tmp_path, progress=False
    )
    assert len(calls) == 3 and again.rows[1]["error"] == bad["error"]


def test_errors_raised_in_pool_workers_become_rows(tmp_path):
    """A library error inside the worker process (δ of the wrong size for the 2-link arm)."""
    sc = SweepScenario("paper", disturbance=(1.0, 1.0, 1.0), t_end=1.0, rtol=1e-4)
    res = run_sweep(sc, grid={"kappa": [1.0, 2.0]}, workers=2, out=tmp_path, progress=False)
    assert [r["error"].split(":")[0] for r in res.rows] == ["ConfigurationError"] * 2
    assert all("disturbance" in r["error"] for r in res.rows)


def test_resuming_another_scenario_is_refused(in_process):
    other = SweepScenario("paper", disturbance=(0.0, 0.0), t_end=1.0, rtol=1e-4, atol=1e-7)
    with pytest.raises(ConfigurationError, match="another scenario"):
        run_sweep(other, grid=GRID, workers=1, out=in_process.path.parent, progress=False)


def test_rows_of_lost_workers_are_simulated_again(counted, tmp_path):
    calls, _ = counted
    run_sweep(FAST, grid={"kappa": [1.0, 4.0]}, workers=1, out=tmp_path, progress=False)
    path = tmp_path / "sweep.csv"
    header, rows = read_rows(path)
    rows[1].update({m: "" for m in DEFAULT_METRICS})
    rows[1]["error"] = "WorkerError: BrokenProcessPool: a process was terminated abruptly"
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, header)
        writer.writeheader()
        writer.writerows(rows)
    res = run_sweep(FAST, grid={"kappa": [1.0, 4.0]}, workers=1, out=tmp_path, progress=False)
    assert (res.computed, res.reused) == (1, 1) and calls[-1][0] == 4.0
    assert res.lost == [] and read_rows(path)[1][1]["error"] == ""


# ---- the controller as a sweep parameter ---------------------------------------------------
CONTROLLER_COLUMNS = ["controller", *COLUMNS]
#: 2 controllers × 2 kp values: the baseline ignores kp (it runs with the paper's gains)
CGRID = {"controller": ["iss", "filtered-17"], "kp": [3.0, 6.0]}


@pytest.fixture(scope="module")
def controller_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("controllers")
    return run_sweep(FAST, grid=CGRID, workers=1, out=out, progress=False)


def direct_baseline(kind, gains):
    """[17] or [11] on the 2-link arm of section 5, built and simulated without the sweep."""
    from isstrack_pin.simulation.continuous import simulate
    from isstrack_pin.studies.paper import PAPER_P0, PAPER_Q0, paper_model
    from isstrack_pin.trajectories import PaperTrajectory

    ctrl = kind(paper_model("urdf"), PaperTrajectory(), **gains)
    return simulate(
        ctrl, q0=PAPER_Q0, p0=PAPER_P0, t_span=(0.0, 1.0), disturbance=[1.0, 1.0],
        rtol=1e-4, atol=1e-7,
    )  # fmt: skip


def test_controller_grid_rows_match_direct_simulations(controller_sweep):
    from isstrack_pin.control.baselines import PAPER_GAINS_17, FilteredQuantityController
    from isstrack_pin.studies.comparison import ComparisonScenario as Study
    from isstrack_pin.studies.comparison import run_controller
    from isstrack_pin.studies.paper import PAPER_P0, PAPER_Q0, paper_model
    from isstrack_pin.trajectories import PaperTrajectory

    res = controller_sweep
    assert [(r["controller"], r["kp"]) for r in res.rows] == [
        ("iss", 3.0), ("iss", 6.0), ("filtered-17", 3.0), ("filtered-17", 6.0)
    ]  # fmt: skip
    assert list(res.rows[0]) == CONTROLLER_COLUMNS and res.columns == tuple(CONTROLLER_COLUMNS)
    for row in res.rows[:2]:  # the proposed controller with the row's gains
        direct = run_paper(
            1.0, [1.0, 1.0], t_end=1.0, gains={"alpha": 0.1, "K_p": row["kp"], "K_d": 10.0},
            rtol=1e-4, atol=1e-7,
        )  # fmt: skip
        assert row["final_qe_norm"] == direct.qe_norm[-1] and row["final_W"] == direct.W[-1]
        assert row["jumps"] == len(direct.jump_times)
        assert row["peak_u"] == np.max(np.abs(direct.u))
    assert res.rows[0]["final_qe_norm"] != res.rows[1]["final_qe_norm"]  # kp applies
    direct = direct_baseline(FilteredQuantityController, PAPER_GAINS_17)
    study = Study(
        "paper", paper_model("urdf"), PaperTrajectory(), np.array(PAPER_Q0), np.array(PAPER_P0),
        0.0, 1.0, paper_gains=True,
    )  # fmt: skip
    compared = run_controller("filtered-17", study, disturbance=[1.0, 1.0], rtol=1e-4, atol=1e-7)
    for row in res.rows[2:]:  # the paper's gains K1 = 50, K2 = 10 whatever kp says
        assert row["final_qe_norm"] == direct.qe_norm[-1]
        assert row["final_qe_norm"] == pytest.approx(compared.qe_norm[-1], rel=1e-12)
        assert row["peak_u"] == np.max(np.abs(direct.u))
        assert math.isnan(row["final_W"]) and row["jumps"] == 0 and row["error"] == ""
    # the two baseline rows differ only in a gain it ignores: one simulation
    assert res.computed == 3 and res.rows[2]["wall_time_s"] == res.rows[3]["wall_time_s"]


def test_controller_column_in_the_csv_reads_back_and_resumes(controller_sweep, counted):
    calls, _ = counted
    header, rows = read_rows(controller_sweep.path)
    assert header == CONTROLLER_COLUMNS
    assert [r["controller"] for r in rows] == ["iss", "iss", "filtered-17", "filtered-17"]
    assert rows[2]["final_W"] == "nan" and rows[2]["jumps"] == "0"
    grid = dict(CGRID, controller=["iss", "filtered-17", "dirty-derivative-11"])
    res = run_sweep(FAST, grid=grid, workers=1, out=controller_sweep.path.parent, progress=False)
    assert (res.computed, res.reused) == (1, 4) and len(calls) == 1  # [11] once, for both kp
    assert without_wall_time(res.rows[:4]) == without_wall_time(controller_sweep.rows)
    from isstrack_pin.control.baselines import PAPER_GAINS_11, DirtyDerivativeController

    direct = direct_baseline(DirtyDerivativeController, PAPER_GAINS_11)
    assert [r["final_qe_norm"] for r in res.rows[4:]] == [direct.qe_norm[-1]] * 2
    assert len(read_rows(res.path)[1]) == 6


def test_a_sweep_without_controller_keeps_its_columns_and_refuses_one(in_process):
    """Sweeps naming no controller write the columns they always did; adding a controller
    grid to such a folder is refused rather than mixing two layouts."""
    assert in_process.columns == tuple(COLUMNS)
    with pytest.raises(ConfigurationError, match="other columns"):
        run_sweep(
            FAST, grid={**GRID, "controller": ["iss"]}, out=in_process.path.parent, progress=False
        )
    fixed = run_sweep(FAST, base={"controller": "iss"}, workers=1, progress=False)
    (plain,) = run_sweep(FAST, workers=1, progress=False).rows
    assert fixed.columns == tuple(CONTROLLER_COLUMNS) and fixed.rows[0]["controller"] == "iss"
    assert fixed.rows[0]["final_qe_norm"] == plain["final_qe_norm"]


@pytest.mark.parametrize(
    "kwargs, fragment",
    [
        ({"grid": {"controller": ["iss", "filtered_17"]}}, "unknown controller 'filtered_17'"),
        ({"base": {"controller": "pid"}}, "choose from iss, iss-tuning-1"),
        ({"points": [{"controller": 3}]}, "unknown controller 3"),
        ({"random": 2, "ranges": {"controller": ("iss", "filtered-17")}}, "not numeric"),
    ],
)
def test_bad_controllers_raise_configuration_errors(kwargs, fragment):
    with pytest.raises(ConfigurationError, match=fragment) as excinfo:
        run_sweep(FAST, workers=1, progress=False, **kwargs)
    assert "oracle-velocity" in str(excinfo.value)  # the valid names are listed


def test_a_failing_controller_row_records_its_error(monkeypatch, tmp_path):
    from isstrack_pin.control.baselines import FilteredQuantityController

    def broken(self, *args, **kwargs):
        raise SimulationError("provoked baseline failure")

    monkeypatch.setattr(FilteredQuantityController, "law", broken)
    res = run_sweep(
        FAST, grid={"controller": ["filtered-17", "iss"]}, workers=1, out=tmp_path, progress=False
    )
    assert res.rows[0]["error"] == "SimulationError: provoked baseline failure"
    assert res.rows[1]["error"] == "" and math.isfinite(res.rows[1]["final_qe_norm"])
    assert read_rows(res.path)[1][0]["controller"] == "filtered-17"


def test_dask_cluster_matches_the_local_backend_on_a_controller_grid(
    dask_cluster, controller_sweep, tmp_path
):
    res = run_sweep(
        FAST, grid=CGRID, scheduler=dask_cluster.scheduler_address, out=tmp_path, progress=False
    )
    assert without_wall_time(res.rows) == without_wall_time(controller_sweep.rows)
    pool = run_sweep(FAST, grid=CGRID, workers=2, progress=False)
    assert without_wall_time(pool.rows) == without_wall_time(controller_sweep.rows)


# ---- issue 17: resuming with a smaller design keeps the rows of the earlier points -----------
def test_resuming_with_a_smaller_design_keeps_the_earlier_rows(counted, tmp_path):
    calls, _ = counted
    full = run_sweep(FAST, grid=GRID, workers=1, out=tmp_path, progress=False)
    _, before = read_rows(tmp_path / "sweep.csv")
    assert len(before) == 4 and len(calls) == 4
    part = run_sweep(FAST, grid={"kappa": [4.0], "kd": [10.0]}, workers=1, out=tmp_path)
    assert (part.computed, part.reused, len(part.rows)) == (0, 1, 1)
    _, after = read_rows(tmp_path / "sweep.csv")
    key = lambda r: (r["kappa"], r["kd"])  # noqa: E731
    # every row of the first sweep is still in the file, cell for cell (wall time included)
    assert sorted(after, key=key) == sorted(before, key=key)
    again = run_sweep(FAST, grid=GRID, workers=1, out=tmp_path, progress=False)
    assert (again.computed, again.reused) == (0, 4) and len(calls) == 4
    assert without_wall_time(again.rows) == without_wall_time(full.rows)
