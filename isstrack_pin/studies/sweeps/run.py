"""Parameter sweeps: many simulations of one
:class:`~isstrack_pin.studies.sweeps.scenario.SweepScenario` in
parallel, on all local cores or on a Dask cluster, resumable, one CSV row per run.

Each run varies the gains κ, α, K_p = kp·I, K_d = kd·I (eqs 19, 32) and, optionally, the
``controller`` closing the loop: ``"iss"`` (the proposed controller with those gains, the
default) or a controller of the comparison study of section 5.4 (the names of
:mod:`isstrack_pin.control.registry`, see
:func:`~isstrack_pin.studies.sweeps.scenario.sweep_controllers`).
Those run with the study's tuning (:func:`isstrack_pin.studies.comparison.build_controller`: the
paper's gains on ``"paper"``, the inertia-scaled defaults on robots) and ignore κ, α, kp, kd,
whose values the row still records. The ``controller`` column is written only when the
sweep names a controller (in ``grid``, ``base`` or ``points``), so a sweep that does not is
the same, file and all, as before the column existed. It records

* ``final_qe_norm``: ‖q_e(t_end)‖ in rad (25);
* ``final_W``: W(t_end) (40); NaN for the baselines (they have no observer, so no W: the
  simulators record NaN);
* ``jumps``: the number of observer jumps (0 for the baselines);
* ``peak_u``: max over the output samples and joints of |u_i| (N·m);
* ``wall_time_s``: the simulation's wall time in the worker;
* ``error``: empty, or ``"ErrorType: message"`` when the run raised (the metrics are then
  empty in the CSV and NaN in Python) — the sweep goes on. ``"WorkerError: ..."`` when the
  worker itself was lost (killed, out of memory); such rows are simulated again on resume.

Points that differ only in gains their controller ignores are simulated once and share the
row's metrics and ``wall_time_s``.

``DIR/sweep.csv`` gains a row as soon as a run finishes; a sweep started again with the same
``out`` skips every parameter set already in the file (matched by its exact values, errors
included: simulations are deterministic; lost workers excepted) and at the end rewrites the
file in design order.
``DIR/sweep.json`` records the scenario; resuming with another scenario is an error.

Designs (grids, log-uniform random samples) are built by :mod:`isstrack_pin.studies.sweeps.design`,
the folder is kept by :mod:`isstrack_pin.studies.sweeps.store`.
"""

from __future__ import annotations

import contextlib
import math
import os
import signal
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..._extras import require
from ...exceptions import ConfigurationError, IsstrackError
from ...interrupts import is_interrupt
from ...simulation.result import SimulationResult
from .design import CONTROLLER, Point, complete_point, design_points, grid_points, random_points
from .scenario import DEFAULT_CONTROLLER, GAIN_NAMES, SweepScenario, gains_used
from .store import WORKER_ERROR, Appender, as_float, open_store, point_key, rewrite

__all__ = [
    "DEFAULT_METRICS",
    "METRICS",
    "SweepResult",
    "design_points",
    "grid_points",
    "random_points",
    "run_sweep",
    "steady_qe_norm",
]


def steady_qe_norm(result: SimulationResult, fraction: float = 0.2) -> float:
    """max ‖q_e(t)‖ over the last ``fraction`` of the run (t ≥ t_end − fraction·span), rad."""
    t = result.t
    tail = t >= t[-1] - fraction * (t[-1] - t[0])
    return float(np.max(result.qe_norm[tail]))


#: The metrics a sweep can record, by column name: functions of a SimulationResult.
METRICS: dict[str, Callable[[SimulationResult], float]] = {
    "final_qe_norm": lambda r: float(r.qe_norm[-1]),
    "final_W": lambda r: float(r.W[-1]),
    "jumps": lambda r: int(r.n_jumps),
    "peak_u": lambda r: float(np.max(np.abs(r.u))),
    "steady_qe_norm": steady_qe_norm,
}
#: The columns of ``sweep.csv`` after the gains (then ``wall_time_s, error``).
DEFAULT_METRICS: tuple[str, ...] = ("final_qe_norm", "final_W", "jumps", "peak_u")


@dataclass
class SweepResult:
    """The rows of a sweep (one dict per run, keys :attr:`columns`) in design order.

    ``computed`` runs were simulated now, ``reused`` were found in an earlier ``sweep.csv``.
    """

    rows: list[dict[str, Any]]
    columns: tuple[str, ...]
    computed: int
    reused: int
    path: Path | None

    def column(self, name: str) -> np.ndarray:
        """One column as a float array (NaN where a run failed)."""
        return np.array([as_float(row[name]) for row in self.rows], dtype=float)

    @property
    def failed(self) -> list[dict[str, Any]]:
        """Rows whose run raised (or whose worker was lost)."""
        return [row for row in self.rows if row["error"]]

    @property
    def lost(self) -> list[dict[str, Any]]:
        """Rows whose worker was lost: a resumed sweep simulates them again."""
        return [row for row in self.rows if row["error"].startswith(WORKER_ERROR)]


# -- one run ---------------------------------------------------------------------------
def _evaluate(scenario: SweepScenario, point: Point, metrics: tuple[str, ...]) -> dict[str, Any]:
    """Simulate one point and summarise it; an exception becomes the row's ``error``."""
    row: dict[str, Any] = dict(point)
    wall = time.perf_counter()
    try:
        controller = point.get(CONTROLLER, DEFAULT_CONTROLLER)
        result = scenario.simulate(*(point[k] for k in GAIN_NAMES), controller=controller)
        row.update({m: METRICS[m](result) for m in metrics})
        row["error"] = ""
    except Exception as exc:
        if is_interrupt(exc):  # a Ctrl-C stops the sweep; it is not the point's result
            raise KeyboardInterrupt from exc
        row.update(_failed(metrics, exc))
    row["wall_time_s"] = time.perf_counter() - wall
    return row


def _failed(metrics: tuple[str, ...], exc: BaseException) -> dict[str, Any]:
    msg = str(exc).splitlines()[0] if str(exc) else ""
    return {**{m: math.nan for m in metrics}, "error": f"{type(exc).__name__}: {msg}".strip()}


# -- pool workers: Ctrl-C stops the run in progress, quietly --------------------------------
_WORKER = {"busy": False, "interrupted": False}


def _init_worker() -> None:
    """In each pool process: on SIGINT (Ctrl-C reaches the whole process group) the run in
    progress raises KeyboardInterrupt and no queued run starts; an idle worker just waits
    for the pool to shut down instead of printing a traceback."""
    signal.signal(signal.SIGINT, _on_sigint)


def _on_sigint(signum: int, frame: Any) -> None:
    _WORKER["interrupted"] = True
    if _WORKER["busy"]:
        raise KeyboardInterrupt


def _pool_evaluate(scenario: SweepScenario, point: Point, metrics: tuple[str, ...]) -> dict:
    if _WORKER["interrupted"]:
        raise KeyboardInterrupt
    _WORKER["busy"] = True
    try:
        return _evaluate(scenario, point, metrics)
    finally:
        _WORKER["busy"] = False


# -- backends: each yields (index, row) as runs finish -----------------------------------
def _local(
    scenario: SweepScenario, todo: list[tuple[int, Point]], metrics: tuple[str, ...], workers: int
) -> Iterator[tuple[int, dict[str, Any]]]:
    if workers == 1:
        for i, p in todo:
            yield i, _evaluate(scenario, p, metrics)
        return
    pool = ProcessPoolExecutor(max_workers=workers, initializer=_init_worker)
    try:
        futures = {pool.submit(_pool_evaluate, scenario, p, metrics): (i, p) for i, p in todo}
        for fut in as_completed(futures):
            i, p = futures[fut]
            yield i, _result_or_error(fut, p, metrics)
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


#: Seconds to wait for a Dask scheduler given by address before the sweep gives up.
CONNECT_TIMEOUT = 10.0


@contextlib.contextmanager
def _connection(scheduler: Any) -> Iterator[Any]:
    """The ``distributed.Client`` of ``scheduler`` (None: no cluster). An address is
    connected here, before the sweep touches its folder (a dead address leaves no files),
    and closed on leaving; a client passed in is the caller's to close."""
    if scheduler is None:
        yield None
        return
    Client = require("distributed", "dask", "a Dask scheduler").Client
    if not isinstance(scheduler, str):
        yield scheduler
        return
    try:
        client = Client(scheduler, timeout=CONNECT_TIMEOUT)
    except (OSError, TimeoutError, ValueError) as exc:
        raise IsstrackError(f"cannot connect to the Dask scheduler {scheduler!r}: {exc}") from exc
    try:
        yield client
    finally:
        client.close()


def _dask(
    scenario: SweepScenario, todo: list[tuple[int, Point]], metrics: tuple[str, ...], client: Any
) -> Iterator[tuple[int, dict[str, Any]]]:
    from distributed import as_completed as dask_completed

    futures = {client.submit(_evaluate, scenario, p, metrics, pure=False): (i, p) for i, p in todo}
    for fut in dask_completed(list(futures)):
        i, p = futures[fut]
        yield i, _result_or_error(fut, p, metrics)


def _result_or_error(fut: Any, point: Point, metrics: tuple[str, ...]) -> dict[str, Any]:
    """A finished future's row. A worker that died or could not unpickle the task gives a
    row with error ``"WorkerError: ..."``, which a resumed sweep simulates again."""
    try:
        return fut.result()
    except Exception as exc:
        row = dict(point)
        row.update(_failed(metrics, exc))
        row["error"] = f"{WORKER_ERROR}: {row['error']}"
        row["wall_time_s"] = math.nan
        return row


# -- the sweep -------------------------------------------------------------------------
def run_sweep(
    scenario: SweepScenario | str,
    *,
    points: Sequence[Mapping[str, Any]] | None = None,
    grid: Mapping[str, Sequence[Any]] | None = None,
    random: int | None = None,
    ranges: Mapping[str, tuple[float, float]] | None = None,
    base: Mapping[str, Any] | None = None,
    seed: int = 0,
    t_end: float | None = None,
    workers: int | None = None,
    scheduler: Any = None,
    out: str | os.PathLike | None = None,
    metrics: Sequence[str] = DEFAULT_METRICS,
    progress: bool = True,
) -> SweepResult:
    """Simulate ``scenario`` for every point of a grid and/or random design, in parallel.

    Args:
        scenario: a :class:`SweepScenario`, or a robot name / ``"paper"`` for its defaults.
        points: explicit points (name → value; missing names from ``base``), instead of or
            in addition to (appended after) the grid × random design.
        grid: name → values, a cartesian product (names from ``controller, kappa, alpha,
            kp, kd``; ``controller`` values from
            :func:`~isstrack_pin.studies.sweeps.scenario.sweep_controllers`).
        random, ranges, seed: ``random`` points drawn from ``ranges`` (name → (lo, hi)),
            log-uniform where hi/lo ≥ 10, uniform otherwise (gains only: a ``controller``
            range is a ConfigurationError).
        base: the fixed gains (default the scenario's: tuning 1 for ``paper``) and
            optionally a fixed ``controller`` (default ``"iss"``).
        t_end: overrides the scenario's final time (s).
        workers: local processes (default all cores; 1 runs in this process).
        scheduler: a Dask scheduler address (``"tcp://host:8786"``) or a
            ``distributed.Client``; the runs then go to that cluster (extra ``[dask]``).
        out: folder for ``sweep.csv`` and ``sweep.json`` (resumed if present); None: no files.
        metrics: the result columns (keys of :data:`METRICS`).
        progress: a tqdm bar over the runs.

    Returns:
        A :class:`SweepResult` with one row per point, in design order.
    """
    if isinstance(scenario, str):
        scenario = SweepScenario(scenario)
    if t_end is not None:
        from dataclasses import replace

        scenario = replace(scenario, t_end=t_end)
    metrics = tuple(metrics)
    for m in metrics:
        if m not in METRICS:
            raise ConfigurationError(f"unknown metric {m!r}; choose from {', '.join(METRICS)}")
    defaults = dict(scenario.default_gains(), **(base or {}))
    named = CONTROLLER in (grid or {}) or CONTROLLER in defaults
    named = named or any(CONTROLLER in p for p in points or ())
    design: list[Point] = []
    if grid or random or points is None:
        design = [
            complete_point(p, defaults, named)
            for p in design_points(defaults, grid, random, ranges, seed)
        ]
    for p in points or ():
        design.append(complete_point(p, defaults, named))
    n_workers = _workers(workers) if scheduler is None else 0
    params = (CONTROLLER, *GAIN_NAMES) if named else GAIN_NAMES
    columns = (*params, *metrics, "wall_time_s", "error")
    path = None if out is None else Path(out) / "sweep.csv"
    with _connection(scheduler) as client:  # first: a dead scheduler leaves no files
        return _run_design(scenario, design, columns, metrics, path, client, n_workers, progress)


def _run_design(
    scenario: SweepScenario,
    design: list[Point],
    columns: tuple[str, ...],
    metrics: tuple[str, ...],
    path: Path | None,
    client: Any,
    n_workers: int,
    progress: bool,
) -> SweepResult:
    """Simulate the points of ``design`` not yet in ``path`` (locally, or through the Dask
    ``client``), appending rows as they finish; then rewrite the file in design order."""
    done = open_store(path, scenario, columns) if path is not None else {}
    if path is not None and path.exists():  # drop a line cut short by an interruption
        rewrite(path, columns, list(done.values()))

    rows: dict[int, dict[str, Any]] = {}
    todo: list[tuple[int, Point]] = []
    seen: dict[tuple[Any, ...], int] = {}
    for i, p in enumerate(design):
        key, run = point_key(p), _run_key(p)
        if key in done:
            rows[i] = done[key]
            seen.setdefault(run, i)
        elif run in seen:  # the same simulation as an earlier point: run it once
            continue
        else:
            seen[run] = i
            todo.append((i, p))
    reused = len(rows)
    if client is not None:
        runs = _dask(scenario, todo, metrics, client)
    else:
        runs = _local(scenario, todo, metrics, min(n_workers, max(1, len(todo))))
    from tqdm import tqdm

    bar = tqdm(total=len(todo), unit="run", disable=not progress or not todo, delay=0.5)
    try:
        with Appender(path, columns) as append:
            for i, row in runs:
                rows[i] = row
                append(row)
                bar.update(1)
    finally:
        bar.close()
    for i, p in enumerate(design):  # duplicates share their first occurrence's row
        if i not in rows:
            rows[i] = {**rows[seen[_run_key(p)]], **p}
    ordered = [{c: rows[i][c] for c in columns} for i in range(len(design))]
    if path is not None:
        keys = {point_key(r) for r in ordered}
        others = [r for k, r in done.items() if k not in keys]
        rewrite(path, columns, others + _unique(ordered))
    return SweepResult(ordered, columns, len(todo), reused, path)


def _workers(workers: int | None) -> int:
    if workers is None:
        try:
            return max(1, len(os.sched_getaffinity(0)))
        except AttributeError:  # not on Linux
            return max(1, os.cpu_count() or 1)
    if int(workers) != workers or workers < 1:
        raise ConfigurationError(f"workers must be a positive integer, got {workers!r}")
    return int(workers)


def _run_key(point: Mapping[str, Any]) -> tuple[Any, ...]:
    """What a point's simulation depends on: the controller and the gains it uses (a
    comparison controller ignores them, so its points differing only in gains are one run)."""
    controller = point.get(CONTROLLER, DEFAULT_CONTROLLER)
    used = gains_used(controller)
    return (controller, *(float(point[k]) if k in used else None for k in GAIN_NAMES))


def _unique(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    seen: set[tuple[Any, ...]] = set()
    out = []
    for r in rows:
        if point_key(r) not in seen:
            seen.add(point_key(r))
            out.append(r)
    return out
