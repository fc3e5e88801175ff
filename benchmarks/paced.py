"""A control step paced at 1 kHz by sleeping until each deadline, against the same step in a
tight loop (issue 20).

A robot loop sleeps between its samples; when it wakes, the step's code and data may have
left the caches (another process ran, the kernel handled interrupts). The paced figure is the
median time of the step itself (the sleep excluded) when each call starts at the next 1 ms
deadline; the tight figure the median when the calls run back to back. Both come from the
same function, in alternating blocks, so that drift in the machine's load hits both alike.
Each tight block starts after ``settle`` seconds of calls that are not recorded: the first
calls after a paced block's sleeps run on a slower host (on the 2-core AMD host of
docs/speed.md a tight block right after a paced one gave 53–80 µs a Panda step against
44–48 µs once settled), and the tight figure is meant to be the sustained loop's. That host
also has slow phases of its own, seconds long, in which a tight loop's step takes 1.6 × as
long; a run that meets one gives a tight figure above the sustained loop's (the benchmark
prints both).
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable

__all__ = ["paced_against_tight"]


def _tight(func: Callable[[], object], count: int) -> list[float]:
    times = []
    for _ in range(count):
        t = time.perf_counter()
        func()
        times.append(time.perf_counter() - t)
    return times


def _settle(func: Callable[[], object], duration: float) -> None:
    end = time.perf_counter() + duration
    while time.perf_counter() < end:
        func()


def _paced(func: Callable[[], object], count: int, period: float) -> list[float]:
    times = []
    deadline = time.perf_counter()
    for _ in range(count):
        deadline += period
        wait = deadline - time.perf_counter()
        if wait > 0:
            time.sleep(wait)
        t = time.perf_counter()
        func()
        times.append(time.perf_counter() - t)
    return times


def paced_against_tight(
    funcs: dict[str, Callable[[], object]],
    blocks: int,
    block: int = 50,
    period: float = 1e-3,
    settle: float = 0.02,
) -> dict[str, dict[str, float]]:
    """For each function: the median call time in µs paced at ``period`` (sleeping until each
    deadline) and in a tight loop, and their ratio; ``blocks`` alternating blocks of
    ``block`` calls each (a paced block of 50 calls takes 0.05 s), each tight block after
    ``settle`` seconds of unrecorded calls (module docstring)."""
    paced: dict[str, list[float]] = {k: [] for k in funcs}
    tight: dict[str, list[float]] = {k: [] for k in funcs}
    for _ in range(blocks):
        for k, f in funcs.items():
            _settle(f, settle)
            tight[k] += _tight(f, block)
            paced[k] += _paced(f, block, period)
    out = {}
    for k in funcs:
        p, t = statistics.median(paced[k]) * 1e6, statistics.median(tight[k]) * 1e6
        out[k] = {"paced_us": p, "tight_us": t, "ratio": p / t, "calls": len(paced[k])}
    return out
