"""Checks the command line makes before simulating, so that nothing fails after the work:
argument ranges, the output folder, the meshes of the HTML animation."""

from __future__ import annotations

import argparse
import math
import re
import tempfile
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

import numpy as np

from ..exceptions import CLIError, IsstrackWarning, URDFError

__all__ = [
    "NUMBER_LIST",
    "check_out_dir",
    "comma_items",
    "in_range",
    "non_negative",
    "non_negative_int",
    "parsed",
    "positive_floats",
    "positive_int",
    "preflight_html",
]

#: A number or comma-separated numbers, possibly negative (``-1``, ``-1,2``, ``-1e-3``): argparse
#: must take such a token as an option's value, not as an unknown option.
NUMBER_LIST = re.compile(
    r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?(,\s*-?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?)*,?$"
)


def comma_items(text: str) -> list[str]:
    """The non-empty, stripped items of a comma-separated list (``"a, b,,c"`` → a, b, c)."""
    return [x.strip() for x in text.split(",") if x.strip()]


#: The numbers :func:`parsed` converts to.
N = TypeVar("N", int, float)


def parsed(text: str, convert: Callable[[str], N], ok: Callable[[N], bool], expected: str) -> N:
    """``convert(text)`` if it converts, is finite and satisfies ``ok``; else argparse's error
    "expected {expected}, got {text!r}" (the core of the number types below)."""
    try:
        val = convert(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}") from None
    if (isinstance(val, float) and not math.isfinite(val)) or not ok(val):
        raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}")
    return val


def in_range(low: float, high: float) -> Callable[[str], float]:
    """argparse type: a number in (low, high]."""

    def parse(text: str) -> float:
        return parsed(text, float, lambda v: low < v <= high, f"a number in ({low:g}, {high:g}]")

    return parse


def non_negative(text: str) -> float:
    """argparse type: a number ≥ 0."""
    return parsed(text, float, lambda v: v >= 0, "a number ≥ 0")


def non_negative_int(text: str) -> int:
    """argparse type: an integer ≥ 0."""
    return parsed(text, int, lambda v: v >= 0, "a whole number ≥ 0")


def floats(text: str) -> list[float]:
    """Parse ``"1,2.5,-3"`` (argparse type)."""
    try:
        vals = [float(x) for x in comma_items(text)]
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from exc
    if not vals or not all(np.isfinite(vals)):
        raise argparse.ArgumentTypeError(f"expected finite comma-separated numbers, got {text!r}")
    return vals


def positive(text: str) -> float:
    """argparse type: a number > 0."""
    return parsed(text, float, lambda v: v > 0, "a positive number")


def positive_int(text: str) -> int:
    """argparse type: an integer ≥ 1."""
    return parsed(text, int, lambda v: v >= 1, "a positive integer")


def positive_floats(symbol: str) -> Callable[[str], list[float]]:
    """argparse type: comma-separated positive numbers, e.g. ``positive_floats("κ")``."""

    def parse(text: str) -> list[float]:
        vals = floats(text)
        bad = [v for v in vals if v <= 0]
        if bad:
            raise argparse.ArgumentTypeError(
                f"{symbol} must be positive, got {bad[0]:g} in {text!r}"
            )
        return vals

    return parse


def check_out_dir(path: Path, option: str = "--out") -> None:
    """Fail now, with one line, if ``path`` cannot become a writable output folder.

    The folder (and missing parents) is created to try a write, then removed again, so a run
    that fails later leaves nothing behind.
    """
    if path.exists() and not path.is_dir():
        raise CLIError(f"{option} {path} is an existing file, not a folder; pass a folder")
    created = []
    probe = path
    while not probe.exists():
        created.append(probe)
        probe = probe.parent
    if not probe.is_dir():
        raise CLIError(f"{option} {path}: {probe} is a file, not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as exc:
        raise CLIError(
            f"{option} {path} is not a writable folder ({exc.strerror or exc}); pass another"
        ) from exc
    finally:
        for folder in created:  # deepest first
            try:
                folder.rmdir()
            except OSError:
                break


def preflight_html(args: argparse.Namespace, display_model) -> None:
    """Before simulating: warn (one line) if the HTML animation cannot find the robot's meshes;
    the same warning from the export after the run is then silenced (it is said once).

    The run goes on; the animation falls back to simpler geometry, ``--package-dir`` helps
    find ``package://`` meshes and ``--no-html`` skips the animation.
    """
    if getattr(args, "no_html", True) or display_model is None:
        return
    from ..models import PinocchioModel, ReparametrizedModel
    from ..visualization import visual_model

    base = display_model
    while isinstance(base, ReparametrizedModel):
        base = base.base
    if not isinstance(base, PinocchioModel):
        return
    with warnings.catch_warnings(record=True) as caught:  # the fallback geometry's notice
        warnings.simplefilter("always", UserWarning)
        try:
            visual_model.build_visual_model(base)
        except URDFError as exc:
            reason = str(exc).splitlines()[0].split(" (package_dirs=")[0].rstrip(".")
            warnings.warn(
                f"{reason}; the animation will show the collision geometry or the link frames "
                "instead (--package-dir DIR adds a folder for package:// meshes)",
                IsstrackWarning,
                stacklevel=2,
            )
    for w in caught:
        if issubclass(w.category, UserWarning):
            warnings.warn(
                f"{w.message}; --no-html skips the animation", IsstrackWarning, stacklevel=2
            )
            # this notice stands for the one the animation's export would repeat (the
            # filter ends with the command: main() runs it inside catch_warnings)
            warnings.filterwarnings(
                "ignore", message=re.escape(str(w.message)) + r"\Z", category=w.category
            )
        else:
            warnings.showwarning(w.message, w.category, w.filename, w.lineno)
