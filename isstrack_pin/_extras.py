"""The optional extras: import a package an extra brings, or say which extra to install."""

from __future__ import annotations

import importlib
from types import ModuleType

from .exceptions import MissingExtraError

__all__ = ["require"]


def require(module: str, extra: str, purpose: str | None = None) -> ModuleType:
    """Import ``module`` or raise :class:`MissingExtraError` naming the pip extra to install;
    ``purpose`` says what needs it (default: the ``extra`` plant)."""
    message = (
        f"{purpose or f'the {extra} plant'} needs the {module!r} package: "
        f'pip install "isstrack_pin[{extra}]"'
    )
    try:
        mod = importlib.import_module(module)
    except ImportError as exc:
        raise MissingExtraError(message) from exc
    if mod is None:  # sys.modules[name] = None also means "not installed"
        raise MissingExtraError(message)
    return mod
