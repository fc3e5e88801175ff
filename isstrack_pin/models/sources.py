"""Where a robot source lives: a URDF file, a folder given by mistake, XML text or a robot name."""

from __future__ import annotations

import os
from pathlib import Path

from ..exceptions import ConfigurationError, URDFError
from .robots import known_robots, robot_urdf_path

__all__ = ["check_package_dirs", "resolve_source"]


def resolve_source(source: str | os.PathLike) -> tuple[str, str | None, list[str], str]:
    """(xml text, file path or None, package dirs, robot name or '')."""
    if isinstance(source, os.PathLike) or (
        isinstance(source, str) and "<robot" not in source and not source.lstrip().startswith("<")
    ):
        text = os.fspath(source)
        path = Path(text).expanduser()
        looks_like_path = (
            path.suffix.lower() in {".urdf", ".xml"} or os.sep in text or path.exists()
        )
        if path.is_dir() and os.sep not in text and text in known_robots():
            looks_like_path = False  # a folder named like a robot in the working directory
        if looks_like_path:
            if path.is_dir():
                inside = sorted(p.name for p in path.glob("*.urdf"))[:5]
                hint = f" It holds {', '.join(inside)}." if inside else ""
                raise URDFError(
                    f"{path} is a directory, not a URDF file: pass the .urdf file itself.{hint}"
                )
            if not path.is_file():
                raise URDFError(
                    f"URDF file not found: {path}. Check the path, or pass a robot name."
                )
            try:
                xml = path.read_text(encoding="utf-8")
            except (OSError, UnicodeDecodeError) as exc:
                raise URDFError(f"cannot read URDF file {path}: {exc}") from exc
            return xml, str(path.resolve()), [str(path.resolve().parent)], ""
        urdf_path, package_dirs = robot_urdf_path(text)
        return urdf_path.read_text(encoding="utf-8"), str(urdf_path), package_dirs, text
    if isinstance(source, str):
        return source, None, [], ""
    raise URDFError(
        f"source must be a URDF path, URDF XML string or robot name, got {type(source).__name__}"
    )


def check_package_dirs(dirs) -> list[str]:
    """``dirs`` (None, one path or several) as absolute folder paths; each must exist."""
    if dirs is None:
        return []
    if isinstance(dirs, (str, os.PathLike)):
        dirs = [dirs]
    out = []
    for d in dirs:
        path = Path(d).expanduser()
        if not path.is_dir():
            raise ConfigurationError(f"package dir {os.fspath(d)} is not a directory")
        out.append(str(path.resolve()))
    return out
