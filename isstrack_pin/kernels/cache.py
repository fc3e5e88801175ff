"""Where numba caches the compiled kernels: one directory per package version and kernel source.

numba's disk cache (``cache=True``) keys a kernel's machine code on a hash of the one file that
defines it. A kernel calling into another file (``step_kernel`` in
``sampled_step.py`` calls ``flow_margin_to`` of ``observer.py`` and ``law_to`` of ``law.py``;
``congruent_terms_kernel`` calls ``congruence_kernel``) would keep loading code compiled
against the old callee after an upgrade or edit that changed only the callee. So every kernel
is cached in a directory of its own key::

    <root>/isstrack_pin-<version>-<sha256 of every kernel source file, first 16 hex digits>/

``<root>`` is the user's ``NUMBA_CACHE_DIR`` when set (numba's own setting, respected as the
root), else ``__pycache__/numba`` next to this package when that is writable, else
``~/.cache/isstrack_pin/numba``. A change to any kernel file, or a new version, compiles once
into a new directory; older directories are left alone (another installed version may still
use them) and may be deleted at any time.

The kernels are decorated with :func:`jit`, which points numba's cache locator at that
directory while the decorator runs (numba fixes a function's cache directory when it is
decorated, through ``numba.config.CACHE_DIR``) and restores the setting afterwards, so
numba functions of other packages in the same process are not affected.

**The first use announces itself.** When numba finds no machine code for a kernel in that
directory (the first use after installing or upgrading, an emptied cache), it compiles, which
takes :data:`FIRST_COMPILE_SECONDS` (80–110 s) for a robot's first ``reset`` on the 2-core
benchmark machine (``benchmarks/fresh_process.py`` measures it). Before the first such
compilation in a process, one :class:`~isstrack_pin.exceptions.CompilingKernelsWarning` says
so, with that duration and the directory. The decision is numba's own cache lookup: :func:`jit`
registers a listener for numba's ``"numba:compile"`` event (:mod:`numba.core.event`), which
numba broadcasts only on a cache miss, just before compiling; :func:`announces` picks the
first event of this package's kernels. A warning rather than a ``logging`` record because it
is shown without any configuration (an INFO record is not), the command line already prints
every library warning as one ``isstrack: warning:`` line, and a user can silence exactly this
one (``warnings.filterwarnings("ignore", category=CompilingKernelsWarning)``).
"""

from __future__ import annotations

import functools
import hashlib
import os
import sys
import tempfile
import warnings
from collections.abc import Callable
from pathlib import Path
from types import FrameType

__all__ = [
    "FIRST_COMPILE_SECONDS",
    "announces",
    "cache_directory",
    "cache_key",
    "cache_root",
    "compiling_message",
    "jit",
    "kernel_source_files",
]

#: Measured wall time of the compilation on a first use (an empty cache), in s: a Panda's first
#: ``ISSTrackingController.reset``, which compiles every kernel of the step, took 84 and 85 s
#: on the 2-core benchmark machine (AMD EPYC) at load averages 0.8–1.0 with the kernels of
#: 2026-12-18 04:30, when the step's one-call kernel became the only one a reset compiles
#: (87–94 s before, with the general path's kernels for the initial state;
#: ``benchmarks/fresh_process.py``; 41–89 s with the smaller kernels of 2026-12-17, longer the
#: busier the cores).
FIRST_COMPILE_SECONDS = (80.0, 110.0)

#: This package's kernels live in modules named ``isstrack_pin.kernels.*``.
_KERNEL_PACKAGE = __name__.rsplit(".", 1)[0]
_announced = False

_HERE = Path(__file__).resolve().parent
#: Modules of this package that numba compiles nothing from.
_NOT_KERNELS = {"__init__.py", "cache.py"}


def kernel_source_files() -> list[Path]:
    """The package's kernel source files (every module of :mod:`isstrack_pin.kernels` whose
    functions numba compiles), sorted by name."""
    return sorted(p for p in _HERE.glob("*.py") if p.name not in _NOT_KERNELS)


@functools.lru_cache(maxsize=1)
def cache_key() -> str:
    """``isstrack_pin-<version>-<hash>``: the version and a SHA-256 over the name and bytes
    of every kernel source file (first 16 hex digits)."""
    from .._version import __version__

    digest = hashlib.sha256()
    for path in kernel_source_files():
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return f"isstrack_pin-{__version__}-{digest.hexdigest()[:16]}"


def cache_root() -> Path:
    """The user's ``NUMBA_CACHE_DIR`` if set, else ``__pycache__/numba`` next to the package
    if writable, else ``~/.cache/isstrack_pin/numba``."""
    user = os.environ.get("NUMBA_CACHE_DIR")
    if user:
        return Path(user)
    if os.access(_HERE, os.W_OK):
        return _HERE / "__pycache__" / "numba"
    return Path.home() / ".cache" / "isstrack_pin" / "numba"


def _writable(path: Path) -> bool:
    try:
        path.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
    except OSError:
        return False
    return True


@functools.lru_cache(maxsize=1)
def cache_directory() -> Path | None:
    """The keyed cache directory, created if needed: ``cache_root() / cache_key()``, or under
    ``~/.cache/isstrack_pin/numba`` when the root is not writable; ``None`` when neither is
    (the kernels are then compiled in every process, never loaded stale)."""
    for root in (cache_root(), Path.home() / ".cache" / "isstrack_pin" / "numba"):
        path = root / cache_key()
        if _writable(path):
            return path
    return None


def compiling_message() -> str:
    """The text of the :class:`~isstrack_pin.exceptions.CompilingKernelsWarning`."""
    low, high = FIRST_COMPILE_SECONDS
    where = cache_directory()
    later = f"later processes load them from {where}" if where else "no writable cache"
    return (
        f"compiling the numba kernels for their first use (about {low:.0f}–{high:.0f} s on a "
        f"2-core machine, once per installed version; {later}); ISSTRACK_NO_NUMBA=1 runs the "
        "numpy path instead"
    )


def announces(module: str) -> bool:
    """Whether numba's starting to compile a function of ``module`` (a cache miss) is the one
    to announce: the first in this process of a function of :mod:`isstrack_pin.kernels`."""
    return not _announced and f"{module}.".startswith(f"{_KERNEL_PACKAGE}.")


def _outside_stacklevel() -> int:
    """The ``stacklevel`` of the first caller outside numba, :mod:`contextlib` (numba's event
    is a context manager) and this package: the line of the user's code whose call compiles,
    for the warning to name it."""
    import contextlib

    import numba

    inside = (str(Path(numba.__file__).parent), contextlib.__file__, str(_HERE.parent))
    frame: FrameType | None = sys._getframe(1)
    level = 1
    while frame is not None and frame.f_code.co_filename.startswith(inside):
        frame, level = frame.f_back, level + 1
    return level


def _announce(event) -> None:
    """numba's ``"numba:compile"`` start event: warn once if it is one of the kernels."""
    global _announced
    dispatcher = event.data.get("dispatcher") if isinstance(event.data, dict) else None
    module = getattr(getattr(dispatcher, "py_func", None), "__module__", "") or ""
    if not announces(module):
        return
    _announced = True
    from ..exceptions import CompilingKernelsWarning

    warnings.warn(compiling_message(), CompilingKernelsWarning, stacklevel=_outside_stacklevel())


@functools.lru_cache(maxsize=1)
def _listen_for_compilation() -> None:
    """Register :func:`_announce` for numba's compile events (once per process)."""
    from numba.core import event

    class Announcer(event.Listener):
        def on_start(self, ev):
            _announce(ev)

        def on_end(self, ev):
            pass

    event.register("numba:compile", Announcer())


def jit(**options) -> Callable:
    """``numba.njit(cache=True, **options)`` with the cache in :func:`cache_directory`, and
    the first compilation announced (see the module docstring)."""
    import numba
    from numba.core import config

    _listen_for_compilation()

    def decorate(func: Callable) -> Callable:
        path = cache_directory()
        if path is None:
            return numba.njit(cache=False, **options)(func)
        saved = getattr(config, "CACHE_DIR", "")  # set from the environment by numba
        setattr(config, "CACHE_DIR", str(path))  # noqa: B010
        try:  # numba chooses the function's cache locator here, from config.CACHE_DIR
            return numba.njit(cache=True, **options)(func)
        finally:
            setattr(config, "CACHE_DIR", saved)  # noqa: B010

    return decorate
