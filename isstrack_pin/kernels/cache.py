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
"""

from __future__ import annotations

import functools
import hashlib
import os
import tempfile
from collections.abc import Callable
from pathlib import Path

__all__ = ["cache_directory", "cache_key", "cache_root", "jit", "kernel_source_files"]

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


def jit(**options) -> Callable:
    """``numba.njit(cache=True, **options)`` with the cache in :func:`cache_directory`."""
    import numba
    from numba.core import config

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
