"""Where robot URDFs live: the library's own arms and the example-robot-data collection."""

from __future__ import annotations

from pathlib import Path

from ..exceptions import RobotNotFoundError

__all__ = [
    "DEFAULT_LOCKED_JOINTS",
    "PACKAGED_ROBOTS",
    "known_robots",
    "packaged_urdf_dir",
    "robot_urdf_path",
]

#: URDFs shipped with the library (``urdf/`` in the source tree).
PACKAGED_ROBOTS: dict[str, str] = {"two_link_vertical": "two_link_vertical.urdf"}

#: Gripper joints locked by default so that ``load_robot(name)`` is the arm alone.
DEFAULT_LOCKED_JOINTS: dict[str, tuple[str, ...]] = {
    "panda": ("panda_finger_joint1", "panda_finger_joint2"),
    "z1": ("jointGripper",),
    "talos_arm": ("gripper_left_joint",),
    "so100": ("gripper",),
    "so101": ("gripper",),
    "ur5_gripper": (),
}

#: example-robot-data robots checked by the test suite (fixed-base arms).
TESTED_ROBOTS = (
    "ur5",
    "ur10",
    "panda",
    "xarm7",
    "z1",
    "talos_arm",
    "kinova",
    "double_pendulum",
    "so100",
)


def packaged_urdf_dir() -> Path:
    """The folder of the URDFs shipped with the library.

    An installed wheel has them in ``isstrack_pin/data`` (mapped from ``urdf/`` by
    pyproject.toml); a source checkout or editable install reads ``urdf/`` directly.
    """
    package = Path(__file__).resolve().parents[1]
    installed = package / "data"
    if (installed / PACKAGED_ROBOTS["two_link_vertical"]).is_file():
        return installed
    return package.parent / "urdf"


def _erd_loaders() -> dict:
    try:
        from example_robot_data.robots_loader import ROBOTS
    except ImportError:  # pragma: no cover - depends on the installed extras
        return {}
    return ROBOTS


def known_robots() -> list[str]:
    """Every robot name :func:`load_robot` accepts."""
    return sorted(set(PACKAGED_ROBOTS) | set(_erd_loaders()))


def robot_urdf_path(name: str) -> tuple[Path, list[str]]:
    """The URDF file of a named robot and the package directories for its meshes.

    Raises:
        RobotNotFoundError: ``name`` is neither packaged nor an example-robot-data robot.
    """
    if name in PACKAGED_ROBOTS:
        path = packaged_urdf_dir() / PACKAGED_ROBOTS[name]
        return path, [str(path.parent)]
    loaders = _erd_loaders()
    if name not in loaders:
        close = [k for k in known_robots() if name.lower() in k or k in name.lower()][:5]
        hint = f" Did you mean {', '.join(close)}?" if close else ""
        raise RobotNotFoundError(
            f"{name!r} is not a URDF file and not a known robot.{hint} "
            f"Known robots: {', '.join(known_robots())}. "
            "Pass a path to a .urdf file to load your own."
        )
    loader = loaders[name]
    if not getattr(loader, "urdf_filename", ""):
        raise RobotNotFoundError(
            f"example-robot-data describes {name!r} only as SDF; pass a URDF file instead"
        )
    from example_robot_data.robots_loader import getModelPath

    rel = Path(loader.path) / loader.urdf_subpath / loader.urdf_filename
    try:
        model_path = Path(getModelPath(str(rel)))
    except OSError as exc:  # the data files are missing
        raise RobotNotFoundError(
            f"the URDF of {name!r} is not installed (example-robot-data): {exc}"
        ) from exc
    # meshes are referenced as package://<name>_description/...: their parent is the package dir
    return (model_path / rel).resolve(), [str(model_path), str((model_path / "../..").resolve())]
