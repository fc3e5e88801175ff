"""The files of a sweep folder: ``sweep.csv`` (one row per run, appended as runs finish) and
``sweep.json`` (the scenario and the columns, checked when a sweep resumes).

Rows are matched by their exact gain values (floats are written with ``repr``, which reads
back bit for bit) and, in a sweep with a ``controller`` column, their controller. A sweep
that names no controller has no such column, so its files are those of the sweeps written
before the column existed, and resume them. Metric cells of a failed run are empty; a line
cut short by an interruption is dropped when the folder is opened again.
"""

from __future__ import annotations

import csv
import json
import math
import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from ...exceptions import ConfigurationError, IsstrackError
from .scenario import DEFAULT_CONTROLLER, GAIN_NAMES, SweepScenario

__all__ = ["WORKER_ERROR", "Appender", "as_float", "open_store", "point_key", "rewrite"]

#: Prefix of the ``error`` of a run whose worker was lost rather than a run that raised:
#: such rows are not "done" and a resumed sweep simulates them again.
WORKER_ERROR = "WorkerError"


#: The column of the controller's name (present only in a sweep that names a controller).
_CONTROLLER = "controller"


def point_key(row: Mapping[str, Any]) -> tuple[Any, ...]:
    """The controller (default ``"iss"``) and the gains of a row or point (order of
    GAIN_NAMES) as a hashable tuple."""
    return (str(row.get(_CONTROLLER, DEFAULT_CONTROLLER)), *(float(row[k]) for k in GAIN_NAMES))


def as_float(x: Any) -> float:
    """A cell as a float: empty or None is NaN."""
    return math.nan if x is None or x == "" else float(x)


def _plain(obj: Any) -> Any:
    return json.loads(json.dumps(obj))


def open_store(
    path: Path, scenario: SweepScenario, columns: tuple[str, ...]
) -> dict[tuple[Any, ...], dict[str, Any]]:
    """Check ``sweep.json`` against the scenario and return the rows already in the CSV."""
    path.parent.mkdir(parents=True, exist_ok=True)
    meta_path = path.with_suffix(".json")
    meta = {"scenario": scenario.describe(), "columns": list(columns)}
    if meta_path.exists():
        try:
            old = json.loads(meta_path.read_text())
        except (OSError, ValueError) as exc:
            raise IsstrackError(f"cannot read {meta_path}: {exc}") from exc
        if old != _plain(meta):
            raise ConfigurationError(
                f"{path.parent} holds a sweep of another scenario or other columns "
                f"(see {meta_path.name}); use another output folder"
            )
    elif path.exists():
        raise ConfigurationError(f"{path} exists without {meta_path.name}; use another folder")
    meta_path.write_text(json.dumps(meta, indent=2) + "\n")
    done: dict[tuple[Any, ...], dict[str, Any]] = {}
    if not path.exists():
        return done
    try:
        with path.open(newline="") as fh:
            reader = csv.DictReader(fh)
            if tuple(reader.fieldnames or ()) != columns:
                raise ConfigurationError(f"{path} has other columns than {', '.join(columns)}")
            for rec in reader:
                row = _parse(rec, columns)
                # a line cut by an interruption, or a lost worker's row, is simulated again
                if row is not None and not row["error"].startswith(WORKER_ERROR):
                    done[point_key(row)] = row
    except (OSError, csv.Error) as exc:
        raise IsstrackError(f"cannot read {path}: {exc}") from exc
    return done


def _parse(rec: dict[str, str | None], columns: tuple[str, ...]) -> dict[str, Any] | None:
    try:
        row: dict[str, Any] = {}
        for c in columns:
            text = rec[c]
            if text is None:
                return None
            if c in ("error", _CONTROLLER):
                row[c] = text
            elif c == "jumps":
                row[c] = int(text) if text else math.nan
            else:
                row[c] = as_float(text)
        return row
    except (KeyError, ValueError):
        return None


def _format(row: Mapping[str, Any], columns: tuple[str, ...]) -> list[str]:
    failed = bool(row["error"])
    out = []
    for c in columns:
        v = row[c]
        if c in ("error", _CONTROLLER):
            out.append(v)
        elif failed and c not in GAIN_NAMES and c != "wall_time_s":
            out.append("")
        elif isinstance(v, (int, np.integer)) and not isinstance(v, bool):
            out.append(str(int(v)))
        else:
            out.append(repr(float(v)))
    return out


class Appender:
    """Append rows to the CSV as they come (header first if the file is new)."""

    def __init__(self, path: Path | None, columns: tuple[str, ...]) -> None:
        self.path, self.columns = path, columns
        self.fh: TextIO | None = None

    def __enter__(self) -> Callable[[Mapping[str, Any]], None]:
        if self.path is not None:
            new = not self.path.exists() or self.path.stat().st_size == 0
            self.fh = self.path.open("a", newline="")
            self.writer = csv.writer(self.fh)
            if new:
                self.writer.writerow(self.columns)
        return self.append

    def append(self, row: Mapping[str, Any]) -> None:
        if self.fh is not None:
            self.writer.writerow(_format(row, self.columns))
            self.fh.flush()

    def __exit__(self, *exc: object) -> None:
        if self.fh is not None:
            self.fh.close()


def rewrite(path: Path, columns: tuple[str, ...], rows: list[dict[str, Any]]) -> None:
    tmp = path.with_suffix(".csv.tmp")
    with tmp.open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(columns)
        writer.writerows(_format(r, columns) for r in rows)
    os.replace(tmp, path)
