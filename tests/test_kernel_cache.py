"""The compiled kernels' disk cache is keyed on the package version and every kernel file
(isstrack_pin.kernels.cache): a caller recompiles when only its callee's file changes."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import isstrack_pin
import isstrack_pin._version
from isstrack_pin.kernels import cache as _kernel_cache

pytest.importorskip("numba")

# a kernel pair across two files, as step_kernel (kernels/sampled_step.py) calling
# flow_margin_to (kernels/observer.py); small, so that each process compiles in a second
CALLEE = "\n\n@_jit\ndef _probe_callee(x):\n    return x + {}\n"
CALLER = (
    "\n\nfrom .observer import _probe_callee  # noqa: E402\n\n\n"
    "@_jit\ndef probe_caller(x):\n    return _probe_callee(x)\n"
)
SCRIPT = """
import json, isstrack_pin
from isstrack_pin.kernels import cache as _kernel_cache
from isstrack_pin.kernels import sampled_step as k
value = k.probe_caller(1.0)
print(json.dumps({"file": isstrack_pin.__file__, "value": value,
                  "hits": sum(k.probe_caller.stats.cache_hits.values()),
                  "misses": sum(k.probe_caller.stats.cache_misses.values()),
                  "dir": str(_kernel_cache.cache_directory())}))
"""


def _run(src: Path, cache: Path) -> dict:
    env = dict(os.environ, PYTHONPATH=str(src), NUMBA_CACHE_DIR=str(cache))
    env["PYTHONDONTWRITEBYTECODE"] = "1"  # the edited module is read from its source
    out = subprocess.run(
        [sys.executable, "-c", SCRIPT],
        cwd=src,  # not the worktree, whose package would come first on sys.path
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_a_caller_recompiles_when_only_its_callee_file_changes(tmp_path):
    src, cache = tmp_path / "src", tmp_path / "cache"
    pkg = src / "isstrack_pin"
    here = Path(isstrack_pin.__file__).parent
    shutil.copytree(here, pkg, ignore=shutil.ignore_patterns("__pycache__"))
    callee, caller = pkg / "kernels" / "observer.py", pkg / "kernels" / "sampled_step.py"
    callee_source = callee.read_text()
    callee.write_text(callee_source + CALLEE.format("1.0"))
    caller.write_text(caller.read_text() + CALLER)

    first = _run(src, cache)
    assert first["file"] == str(pkg / "__init__.py")  # the copy, not the installed package
    assert first["value"] == 2.0 and first["misses"] == 1 and first["hits"] == 0
    again = _run(src, cache)  # nothing changed: loaded from the disk cache
    assert again["value"] == 2.0 and again["hits"] == 1 and again["misses"] == 0
    assert again["dir"] == first["dir"]

    callee.write_text(callee_source + CALLEE.format("20.0"))  # only the callee's file
    edited = _run(src, cache)
    assert edited["value"] == 21.0, "the caller ran its stale compiled code"
    assert edited["misses"] == 1 and edited["hits"] == 0
    # the user's NUMBA_CACHE_DIR is the root; one directory per key under it
    assert edited["dir"] != first["dir"]
    for run in (first, edited):
        assert Path(run["dir"]).parent == cache
        assert Path(run["dir"]).name.startswith(f"isstrack_pin-{isstrack_pin.__version__}-")
    assert sorted(p.name for p in cache.iterdir()) == sorted(
        Path(r["dir"]).name for r in (first, edited)
    )


def test_the_key_covers_the_version_and_every_kernel_file(monkeypatch):
    names = [p.name for p in _kernel_cache.kernel_source_files()]
    assert names == [
        "_eigen.py",
        "_linalg.py",
        "continuous.py",
        "kinematic_tree.py",
        "law.py",
        "momentum.py",
        "observer.py",
        "prediction.py",
        "reparametrize.py",
        "sampled_step.py",
        "trajectories.py",
    ]
    key = _kernel_cache.cache_key()
    _kernel_cache.cache_key.cache_clear()
    monkeypatch.setattr(isstrack_pin._version, "__version__", "9.9.9")
    try:
        other = _kernel_cache.cache_key()
    finally:
        _kernel_cache.cache_key.cache_clear()
    assert other != key and other.startswith("isstrack_pin-9.9.9-")
    assert other.split("-")[-1] == key.split("-")[-1]  # same sources, same hash


def test_the_root_is_the_users_numba_cache_dir(monkeypatch, tmp_path):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    assert _kernel_cache.cache_root() == tmp_path
    monkeypatch.delenv("NUMBA_CACHE_DIR")
    assert _kernel_cache.cache_root() != tmp_path


# two small kernels of _linalg: each process compiles (or loads) them in about a second
ANNOUNCE_SCRIPT = """
import json, numpy as np
from isstrack_pin.kernels import _linalg
_linalg.mv(np.eye(2), np.ones(2))
_linalg.mtv(np.eye(2), np.ones(2))
stats = [_linalg.mv.stats, _linalg.mtv.stats]
print(json.dumps({"hits": sum(sum(s.cache_hits.values()) for s in stats),
                  "misses": sum(sum(s.cache_misses.values()) for s in stats)}))
"""


def _run_announce(cache: Path) -> tuple[dict, str]:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
    env.pop("PYTHONWARNINGS", None)  # the default filters, as a user has them
    command = [sys.executable, "-c", ANNOUNCE_SCRIPT]
    out = subprocess.run(command, env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1]), out.stderr


def test_the_first_compilation_announces_itself_once_and_a_warm_cache_says_nothing(tmp_path):
    cold, stderr = _run_announce(tmp_path)
    assert cold == {"hits": 0, "misses": 2}  # an empty cache: both kernels compiled
    assert stderr.count("CompilingKernelsWarning") == 1, stderr  # once, for two compilations
    line = next(x for x in stderr.splitlines() if "CompilingKernelsWarning" in x)
    assert line.startswith("<string>:4: ")  # the caller's line, not numba's or the library's
    low, high = _kernel_cache.FIRST_COMPILE_SECONDS  # the measured duration
    assert f"about {low:.0f}–{high:.0f} s" in line
    assert str(tmp_path / _kernel_cache.cache_key()) in line  # where the code is cached
    warm, stderr = _run_announce(tmp_path)
    assert warm == {"hits": 2, "misses": 0}  # the same cache: loaded, nothing compiled
    assert "CompilingKernelsWarning" not in stderr and "compiling" not in stderr, stderr


def test_only_the_first_compilation_of_a_kernel_is_announced(monkeypatch):
    monkeypatch.setattr(_kernel_cache, "_announced", False)
    assert _kernel_cache.announces("isstrack_pin.kernels.sampled_step")
    assert _kernel_cache.announces("isstrack_pin.kernels._linalg")
    for other in ("numpy.linalg", "isstrack_pin.control.law", "isstrack_pin.kernelsx", ""):
        assert not _kernel_cache.announces(other), other  # numba functions of others: silent
    monkeypatch.setattr(_kernel_cache, "_announced", True)
    assert not _kernel_cache.announces("isstrack_pin.kernels.sampled_step")


def test_the_command_line_prints_the_announcement_as_one_warning_line(capsys):
    import warnings

    from isstrack_pin.cli.messages import one_line_warnings
    from isstrack_pin.exceptions import CompilingKernelsWarning, IsstrackWarning

    assert issubclass(CompilingKernelsWarning, IsstrackWarning)
    with one_line_warnings():
        warnings.warn(_kernel_cache.compiling_message(), CompilingKernelsWarning, stacklevel=1)
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("isstrack: warning: compiling the numba kernels")
