"""Helpers of the command-line tests (test_cli, test_engine_commands, test_sweep_commands)."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np


def read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    """The header and the numeric rows of a CSV file the CLI wrote."""
    with path.open(newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array(rows[1:], dtype=float)


def assert_one_line_error(err: str, command: str | None = None) -> str:
    """The library-error contract: exactly one stderr line, naming an error, no traceback."""
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "error" in lines[0]
    if command is not None:
        assert lines[0].startswith(f"isstrack {command}: error: ")
    return lines[0]
