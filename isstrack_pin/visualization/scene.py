"""The tracking scene on a meshcat viewer: robot, translucent reference ghost, end-effector
paths and markers at the observer's jump instants."""

from __future__ import annotations

import contextlib
import warnings
from collections.abc import Callable
from typing import Any

with warnings.catch_warnings():  # meshcat 0.3.2 imports the deprecated zmq.eventloop.ioloop
    warnings.simplefilter("ignore", DeprecationWarning)
    import meshcat
    import meshcat.geometry as mg
import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike
from pinocchio.visualize import MeshcatVisualizer

from ..exceptions import ConfigurationError, ModelError
from ..models import PaperArm, PinocchioModel, ReparametrizedModel, RobotModel
from ..simulation.result import SimulationResult
from . import visual_model
from .meshes import compact_mesh
from .page import JUMP_COLOR, ROBOT_PATH_COLOR, page_extra

__all__ = ["TrackingScene", "frame_times", "resample", "robot_model_of"]

_REFERENCE_COLOR = (0.17, 0.63, 0.17)


def robot_model_of(model: RobotModel) -> tuple[PinocchioModel, Callable[[ArrayLike], np.ndarray]]:
    """The Pinocchio robot behind ``model`` and the map from ``model``'s coordinates to its joints.

    A :class:`ReparametrizedModel` (e.g. the paper's absolute angles θ) is unwrapped, ``to_joint``
    being its ``to_base`` (composed for nested ones); a :class:`PinocchioModel` maps identically.
    ``to_joint`` accepts (n,) or (N, n) arrays.

    Raises:
        ModelError: ``model`` has no URDF geometry (e.g. :class:`PaperArm`).
    """
    maps: list[Callable[[ArrayLike], np.ndarray]] = []
    while isinstance(model, ReparametrizedModel):
        maps.append(model.to_base)
        model = model.base
    if isinstance(model, PaperArm):
        raise ModelError(
            "PaperArm is a closed-form model without geometry to display: visualize the same arm "
            "as reparametrize(load_robot('two_link_vertical', gravity=9.8), PAPER_P) instead"
        )
    if not isinstance(model, PinocchioModel):
        raise ModelError(
            f"cannot display a {type(model).__name__}: only URDF robots (load_robot) and their "
            "reparametrizations have geometry"
        )

    def to_joint(q: ArrayLike) -> np.ndarray:
        q = np.asarray(q, dtype=np.float64)
        for f in maps:
            q = f(q)
        return q

    return model, to_joint


def _times(result: SimulationResult) -> np.ndarray:
    t = np.asarray(result.t, dtype=np.float64)
    if t.ndim != 1 or t.size == 0 or not np.all(np.isfinite(t)) or np.any(np.diff(t) < 0):
        raise ConfigurationError("result.t must be a non-empty, finite, non-decreasing 1-D array")
    return t


def frame_times(result: SimulationResult, fps: float = 30.0) -> np.ndarray:
    """The display instants t0, t0 + 1/fps, ... ≤ t_end of ``result`` (at least one)."""
    if not (np.isfinite(fps) and fps > 0):
        raise ConfigurationError(f"fps must be a positive number, got {fps!r}")
    t = _times(result)
    count = int(np.floor((t[-1] - t[0]) * fps + 1e-9)) + 1
    return t[0] + np.arange(count, dtype=np.float64) / fps


def resample(result: SimulationResult, attr: str, times: np.ndarray, n: int) -> np.ndarray:
    x = np.asarray(getattr(result, attr), dtype=np.float64)
    if x.shape != (len(result.t), n) or not np.all(np.isfinite(x)):
        raise ConfigurationError(f"result.{attr} must be a finite ({len(result.t)}, {n}) array")
    return np.column_stack([np.interp(times, result.t, x[:, j]) for j in range(n)])


def _translation(p: ArrayLike) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = np.asarray(p, dtype=np.float64)
    return T


class _CompactVisualizer(MeshcatVisualizer):
    """Sends mesh files as :class:`~.meshes.CompactMeshGeometry` (quantized binary, a fraction of
    the file's text) with the file's colours; the ghost variant (``as_geometry``) returns the bare
    geometry so that Pinocchio applies its colour/opacity override. A file trimesh cannot read
    goes through Pinocchio's own loader."""

    as_geometry = False

    def loadMeshFromFile(self, geometry_object: pin.GeometryObject) -> Any:
        try:
            geometry = compact_mesh(geometry_object.meshPath)
        except Exception:  # not readable by trimesh: Pinocchio sends the file as it is
            return super().loadMeshFromFile(geometry_object)
        if self.as_geometry or geometry.color is None or geometry_object.overrideMaterial:
            return geometry  # Pinocchio wraps it in a material of the URDF's (or ghost) colour
        return mg.Mesh(geometry, mg.MeshPhongMaterial(vertexColors=True))


class _GhostVisualizer(_CompactVisualizer):
    as_geometry = True


class TrackingScene:
    """The robot, its reference ghost, end-effector paths and jump markers on a meshcat viewer.

    Args:
        vis: the viewer; everything goes under ``vis[root]``.
        model: a URDF robot or a reparametrization of one (configurations are in its coordinates).
        frame: end-effector frame (default ``end_effector_frame()`` of the URDF robot).
        ghost_color, ghost_opacity: RGB (0–1) and opacity of the reference ghost.
        share_ghost_geometry: do not send the ghost's meshes; the script of :meth:`page_extra`
            (on the exported page and the live viewer's) gives the ghost the robot's in the browser.
    """

    def __init__(
        self,
        vis: meshcat.Visualizer,
        model: RobotModel,
        *,
        frame: str | None = None,
        ghost_color: tuple[float, float, float] = _REFERENCE_COLOR,
        ghost_opacity: float = 0.35,
        share_ghost_geometry: bool = False,
        root: str = "isstrack",
    ) -> None:
        self.robot, self.to_joint = robot_model_of(model)
        self.model = model
        self.vis = vis
        self.root = root
        self.frame = frame or self.robot.end_effector_frame()
        if not self.robot.model.existFrame(self.frame):
            raise ModelError(f"no frame {self.frame!r} in {self.robot.info.source}")
        self.ghost_color = tuple(float(c) for c in ghost_color)
        self.ghost_opacity = float(ghost_opacity)
        self.geometry = visual_model.build_visual_model(self.robot)
        self._gdata = self.geometry.createData()
        self._data = self.robot.model.createData()
        self._moving = [g.parentJoint != 0 for g in self.geometry.geometryObjects]
        self._scale = [np.diag([*g.meshScale, 1.0]) for g in self.geometry.geometryObjects]
        self._trail: list[tuple[float, np.ndarray]] = []
        self._trail_ref: list[tuple[float, np.ndarray]] = []
        self._jumps: list[np.ndarray] = []
        # background and camera first: a browser draws them before the meshes have arrived
        vis["/Background"].set_property("top_color", [0.97, 0.97, 0.98])
        vis["/Background"].set_property("bottom_color", [0.75, 0.78, 0.82])
        q0 = np.zeros(self.robot.nv)
        self.set_camera(self._joint_points([q0, *self._random_configurations(12)]))
        self.share_ghost_geometry = bool(share_ghost_geometry)
        with warnings.catch_warnings(), contextlib.redirect_stdout(None):
            warnings.simplefilter("ignore")  # Pinocchio warns about meshcat lacking get_image
            viz = _CompactVisualizer(self.robot.model, None, self.geometry)
            viz.initViewer(viewer=vis[root])
            viz.loadViewerModel(rootNodeName="robot")
            if not share_ghost_geometry:
                ghost = _GhostVisualizer(self.robot.model, None, self.geometry)
                ghost.initViewer(viewer=vis[root])
                ghost.loadViewerModel(
                    rootNodeName="ghost", visual_color=[*self.ghost_color, self.ghost_opacity]
                )
        self.display(q0, q0, joint=True)

    default_ghost_opacity = 0.35

    @staticmethod
    def default_ghost_hex() -> int:
        """The default ghost colour as RGB hex."""
        r, g, b = (round(255 * c) for c in _REFERENCE_COLOR)
        return (r << 16) | (g << 8) | b

    def node(self, which: str, index: int) -> str:
        """Viewer path of geometry ``index`` of ``which`` ("robot" or "ghost")."""
        return f"{self.root}/{which}/visuals/{self.geometry.geometryObjects[index].name}"

    def _poses(self, q_joint: np.ndarray) -> list[np.ndarray]:
        """Unscaled world poses (4×4) of the visual geometries at joint angles ``q_joint``."""
        pin.forwardKinematics(self.robot.model, self._data, q_joint)
        pin.updateGeometryPlacements(self.robot.model, self._data, self.geometry, self._gdata)
        return [np.array(M.homogeneous, dtype=np.float64) for M in self._gdata.oMg]

    def _ee(self, q_joint: np.ndarray) -> np.ndarray:
        return self.robot.frame_position(q_joint, self.frame)

    def _random_configurations(self, count: int) -> list[np.ndarray]:
        """Joint configurations drawn within the limits (±π where unbounded), seeded."""
        lo, hi = self.robot.position_limits
        lo, hi = np.maximum(lo, -np.pi), np.minimum(hi, np.pi)
        rng = np.random.default_rng(0)
        return [rng.uniform(lo, hi) for _ in range(count)]

    def _joint_points(self, qs: list[np.ndarray]) -> np.ndarray:
        pts = []
        for q in qs:
            pin.forwardKinematics(self.robot.model, self._data, q)
            pts += [M.translation.copy() for M in self._data.oMi] + [self._ee(q)]
        return np.array(pts)

    def display(self, q: ArrayLike, q_d: ArrayLike | None = None, *, joint: bool = False) -> None:
        """Place the robot at ``q``, the ghost at ``q_d`` (model coordinates unless ``joint``)."""
        for which, x in (("robot", q), ("ghost", q_d)):
            if x is None:
                continue
            x = np.asarray(x, dtype=np.float64) if joint else self.to_joint(x)
            for i, T in enumerate(self._poses(x)):
                self.vis[self.node(which, i)].set_transform(T @ self._scale[i])

    def set_paths(self, ee: np.ndarray, ee_ref: np.ndarray) -> None:
        """Draw the end-effector path ``ee`` and the reference path ``ee_ref`` ((N, 3) arrays)."""
        for name, pts, color in (
            ("path", ee, ROBOT_PATH_COLOR),
            ("reference_path", ee_ref, self._ghost_hex),
        ):
            pts = np.asarray(pts, dtype=np.float32).reshape(-1, 3)
            if len(pts) < 2:
                self.vis[f"{self.root}/{name}"].delete()
                continue
            line = mg.Line(
                mg.PointsGeometry(pts.T.copy()), mg.LineBasicMaterial(color=color, linewidth=2)
            )
            self.vis[f"{self.root}/{name}"].set_object(line)

    def set_jump_markers(self, points: np.ndarray, radius: float | None = None) -> None:
        """Small spheres at ``points`` ((K, 3)), replacing any earlier markers."""
        self.vis[f"{self.root}/jumps"].delete()
        radius = radius or max(0.008, 0.015 * self._radius)
        for k, p in enumerate(np.asarray(points, dtype=np.float64).reshape(-1, 3)):
            node = self.vis[f"{self.root}/jumps/{k}"]
            node.set_object(mg.Sphere(radius), mg.MeshLambertMaterial(color=JUMP_COLOR))
            node.set_transform(_translation(p))

    @property
    def _ghost_hex(self) -> int:
        r, g, b = (round(255 * min(max(c, 0.0), 1.0)) for c in self.ghost_color)
        return (r << 16) | (g << 8) | b

    def set_camera(self, points: np.ndarray) -> None:
        """Frame ``points`` ((K, 3) world positions): the scene is shifted so their centre is at the
        origin (meshcat's orbit controls always look at the origin), the camera set back to fit."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        center = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
        self._radius = max(0.25, float(np.linalg.norm(pts - center, axis=1).max()))
        _, s, vt = np.linalg.svd(pts - pts.mean(axis=0), full_matrices=False)
        if len(s) == 3 and s[2] < 0.05 * s[0]:  # planar motion: look along the plane's normal
            normal = vt[2] if vt[2] @ np.array([0.2, -1.0, 0.1]) >= 0 else -vt[2]
            view = normal + np.array([0.0, 0.0, 0.25])
        else:
            view = np.array([1.0, -0.9, 0.6])
        offset = view / np.linalg.norm(view) * 1.15 * self._radius / np.sin(np.radians(37.5))
        for node in (self.root, "/Grid", "/Axes"):
            self.vis[node].set_transform(_translation(-center))
        self.vis["/Cameras/default"].set_transform(np.eye(4))
        # the camera's parent is rotated: world (x, y, z) is (x, -z, y) in its frame
        position = [float(offset[0]), float(offset[2]), float(-offset[1])]
        self.vis["/Cameras/default/rotated/<object>"].set_property("position", position)

    def show_result(self, result: SimulationResult, max_path_points: int = 2000) -> None:
        """Paths, jump markers, camera and the first pose of ``result`` (no animation)."""
        n = self.robot.nv
        t = _times(result)
        times = np.linspace(t[0], t[-1], max(2, min(len(t), max_path_points)))
        q = self.to_joint(resample(result, "q", times, n))
        q_d = self.to_joint(resample(result, "q_d", times, n))
        ee, ee_ref = np.array([self._ee(x) for x in q]), np.array([self._ee(x) for x in q_d])
        sample = np.linspace(0, len(times) - 1, min(len(times), 25)).astype(int)
        self.set_camera(np.vstack([ee, ee_ref, self._joint_points([q[i] for i in sample])]))
        self.set_paths(ee, ee_ref)
        jumps = np.asarray(result.jump_times, dtype=np.float64).reshape(-1)
        if jumps.size:
            self.set_jump_markers(
                np.array([self._ee(x) for x in self.to_joint(resample(result, "q", jumps, n))])
            )
        self.display(q[0], q_d[0], joint=True)

    def update(
        self, t: float, q: ArrayLike, q_d: ArrayLike | None = None, *, jump: bool = False
    ) -> None:
        """Stream one pose: robot at ``q``, ghost at ``q_d``; extends the paths (last 2000 points)
        and adds a jump marker if ``jump``."""
        if self._trail and t < self._trail[-1][0]:  # a new run: start new paths and markers
            self._trail, self._trail_ref, self._jumps = [], [], []
            self.vis[f"{self.root}/jumps"].delete()
        qj = self.to_joint(q)
        qdj = None if q_d is None else self.to_joint(q_d)
        self.display(qj, qdj, joint=True)
        self._trail = [*self._trail[-1999:], (t, self._ee(qj))]
        if qdj is not None:
            self._trail_ref = [*self._trail_ref[-1999:], (t, self._ee(qdj))]
        if jump:
            self._jumps.append(self._ee(qj))
            self.set_jump_markers(np.array(self._jumps))
        self.set_paths(
            np.array([p for _, p in self._trail]), np.array([p for _, p in self._trail_ref])
        )

    def page_extra(self) -> str:
        """HTML for the page showing this scene: the legend of paths and jump markers, and the
        script giving ghost nodes without meshes the robot's (shared geometry buffers)."""
        return page_extra(self._ghost_hex, self.ghost_opacity, self.root)
