"""A disk cache of the URDF rewrite, so that a process loading a file it has loaded before does
not import yourdfpy (which brings trimesh and scipy.spatial: about 1 s of the first torque).

:func:`cached_rewrite` keys an entry on the library's version, the installed yourdfpy (the
size and modification time of each of its modules, found without importing it or
``importlib.metadata``, which alone costs 35 ms of a fresh process), the inertial-check
setting and the file's whole text (SHA-256), and keeps what
:func:`~isstrack_pin.models.loading._rewrite` returns: the rewritten XML, the continuous joints
it converted and the default locks. Only successful rewrites are stored (a broken file is
parsed, and refused, every time); the checks that run before yourdfpy (well-formed XML, the
links' inertials) run every time too. An entry that cannot be read or does not parse is
ignored and written again. The cache lives in ``$ISSTRACK_CACHE_DIR/urdf`` when that variable
is set, else ``$XDG_CACHE_HOME/isstrack_pin/urdf`` (``~/.cache/isstrack_pin/urdf``); where it
cannot be written, nothing is cached. ``ISSTRACK_NO_CACHE=1`` turns it off.
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path

from .default_locks import DefaultLocks

__all__ = ["cache_directory", "cached_rewrite", "parser_identity"]

Rewrite = tuple[str, tuple[str, ...], DefaultLocks]


def cache_directory() -> Path | None:
    """Where entries are kept (module docstring), or ``None`` when caching is off."""
    if os.environ.get("ISSTRACK_NO_CACHE"):
        return None
    root = os.environ.get("ISSTRACK_CACHE_DIR")
    if root:
        return Path(root) / "urdf"
    xdg = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(xdg) / "isstrack_pin" / "urdf"


def parser_identity() -> str:
    """The installed yourdfpy, as the name, size and modification time of each of its modules
    ("none" when it is not installed): an upgrade or reinstall changes it."""
    spec = importlib.machinery.PathFinder.find_spec("yourdfpy")  # on sys.path, not imported
    if spec is None or spec.origin is None:
        return "none"
    parts = []
    for path in sorted(Path(spec.origin).parent.glob("*.py")):
        st = path.stat()
        parts.append(f"{path.name}:{st.st_size}:{st.st_mtime_ns}")
    return "|".join(parts)


def _key(xml: str, check_inertials: bool) -> str:
    from .._version import __version__

    parser = parser_identity()
    digest = hashlib.sha256(f"{__version__}\0{parser}\0{int(check_inertials)}\0".encode())
    digest.update(xml.encode("utf-8"))
    return digest.hexdigest()


def _read(path: Path) -> Rewrite | None:
    try:
        entry = json.loads(path.read_text(encoding="utf-8"))
        locks = DefaultLocks(**{k: tuple(v) for k, v in entry["defaults"].items()})
        return str(entry["xml"]), tuple(str(j) for j in entry["converted"]), locks
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _write(path: Path, value: Rewrite) -> None:
    xml, converted, locks = value
    entry = {
        "xml": xml,
        "converted": list(converted),
        "defaults": {
            "gripper": list(locks.gripper),
            "mimic": list(locks.mimic),
            "movable": list(locks.movable),
            "coupled": list(locks.coupled),
        },
    }
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(
            "w", encoding="utf-8", dir=path.parent, delete=False, suffix=".tmp"
        ) as f:
            json.dump(entry, f)
        os.replace(f.name, path)  # atomic: a concurrent reader sees the old entry or the new
    except OSError:
        return  # not writable: nothing is cached


def cached_rewrite(xml: str, check_inertials: bool, rewrite: Callable[[], Rewrite]) -> Rewrite:
    """``rewrite()``'s result for this file text, from the cache when an entry is there (else
    computed and stored)."""
    directory = cache_directory()
    if directory is None:
        return rewrite()
    path = directory / f"{_key(xml, check_inertials)}.json"
    if path.is_file():
        hit = _read(path)
        if hit is not None:
            return hit
    value = rewrite()
    _write(path, value)
    return value
