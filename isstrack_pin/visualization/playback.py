"""Playing results: a meshcat animation at the display rate, a self-contained HTML export,
and a live viewer on 127.0.0.1."""

from __future__ import annotations

import contextlib
import os
import subprocess
import warnings
from pathlib import Path

with warnings.catch_warnings():  # meshcat 0.3.2 imports the deprecated zmq.eventloop.ioloop
    warnings.simplefilter("ignore", DeprecationWarning)
    import meshcat
    import meshcat.animation
import numpy as np
from numpy.typing import ArrayLike

from ..exceptions import IsstrackError
from ..models import RobotModel
from ..simulation.result import SimulationResult
from .page import page_extra
from .scene import TrackingScene, frame_times, resample
from .server import local_meshcat

__all__ = ["LiveViewer", "animation", "export_html"]


def animation(
    scene: TrackingScene,
    result: SimulationResult,
    fps: float = 30.0,
    *,
    play: bool = True,
    repetitions: int = 1,
) -> meshcat.animation.Animation:
    """Animate ``result`` on ``scene`` at the display rate: q and q_d are interpolated at
    :func:`frame_times` (not every solver sample) and sent with ``set_animation``."""
    times = frame_times(result, fps)
    n = scene.robot.nv
    anim = meshcat.animation.Animation(default_framerate=fps)
    for which in ("robot", "ghost"):
        qs = scene.to_joint(resample(result, "q" if which == "robot" else "q_d", times, n))
        for k, q in enumerate(qs):
            with anim.at_frame(scene.vis, k) as frame:
                for i, T in enumerate(scene._poses(q)):
                    if scene._moving[i]:  # geometry on the fixed base needs no track
                        frame[scene.node(which, i)].set_transform(T)
    scene.vis.set_animation(anim, play=play, repetitions=repetitions)
    return anim


def export_html(
    result: SimulationResult,
    model: RobotModel,
    path: str | os.PathLike,
    *,
    fps: float = 30.0,
    frame: str | None = None,
    play: bool = True,
    repetitions: int = 1,
    ghost_opacity: float = 0.35,
) -> Path:
    """Write ``result`` on ``model`` as one self-contained HTML animation (no server or network
    needed to open it) and return its path (``path.stat().st_size`` is its size in bytes).

    Each mesh is stored once, as quantized binary (:mod:`.meshes`); the ghost shares the robot's
    meshes in the browser; frames are sampled at ``fps``; a legend names the paths and markers.
    """
    path = Path(path)
    with local_meshcat() as vis:
        scene = TrackingScene(
            vis, model, frame=frame, ghost_opacity=ghost_opacity, share_ghost_geometry=True
        )
        scene.show_result(result)
        animation(scene, result, fps, play=play, repetitions=repetitions)
        html = vis.static_html()
    cut = html.rfind("</body>")
    html = html[:cut] + scene.page_extra() + html[cut:]
    try:
        path.write_text(html, encoding="utf-8")
    except OSError as exc:
        raise IsstrackError(f"cannot write {path}: {exc}") from exc
    return path


class LiveViewer:
    """A meshcat server on 127.0.0.1 for watching runs in a browser at :attr:`url`.

    The page at :attr:`url` shows what :func:`export_html` writes (camera, background, ghost,
    paths, legend), to a browser that connects at any time: the server replays its scene tree
    camera and background first, meshes smallest first (:mod:`.server`).

    Use as a context manager; on exit the server process is terminated and waited for::

        with LiveViewer(model) as viewer:   # prints the URL
            viewer.show(result)             # replay as an animation, or stream:
            viewer.update(t, q, q_d)
    """

    def __init__(
        self,
        model: RobotModel | None = None,
        *,
        fps: float = 30.0,
        verbose: bool = True,
        frame: str | None = None,
    ) -> None:
        self.model = model
        self.frame = frame  # whose paths are drawn (default: the end effector)
        self.fps = float(fps)
        self.verbose = verbose
        self.scene: TrackingScene | None = None
        self._stack: contextlib.ExitStack | None = None
        self._vis: meshcat.Visualizer | None = None
        self._last_t = -np.inf
        self._animated = False

    def __enter__(self) -> LiveViewer:
        self._stack = contextlib.ExitStack()
        extra = page_extra(TrackingScene.default_ghost_hex(), TrackingScene.default_ghost_opacity)
        self._vis = self._stack.enter_context(local_meshcat(page_extra=extra))
        try:
            if self.model is not None:  # a browser opened during a long run sees the robot
                self._scene(self.model)
        except BaseException:
            self.close()
            raise
        if self.verbose:
            print(f"meshcat viewer: {self.url}")
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Terminate the server (idempotent)."""
        if self._stack is not None:
            self._stack.close()
        self._stack, self._vis, self.scene = None, None, None

    @property
    def vis(self) -> meshcat.Visualizer:
        if self._vis is None:
            raise IsstrackError(
                "the LiveViewer is not running: use it as `with LiveViewer(...) as viewer:`"
            )
        return self._vis

    @property
    def url(self) -> str:
        """The viewer's web address (http://127.0.0.1:<port>/static/)."""
        return self.vis.window.web_url

    @property
    def server_process(self) -> subprocess.Popen | None:
        return self._vis.window.server_proc if self._vis is not None else None

    def _scene(self, model: RobotModel | None) -> TrackingScene:
        model = model or self.model
        if model is None:
            raise IsstrackError(
                "no robot model: pass one to LiveViewer(model) or show(result, model)"
            )
        if self.scene is None or self.scene.model is not model:
            self.vis["isstrack"].delete()
            self.scene = TrackingScene(self.vis, model, frame=self.frame, share_ghost_geometry=True)
            self.model = model
        return self.scene

    def show(
        self, result: SimulationResult, model: RobotModel | None = None, *, repetitions: int = 1
    ) -> None:
        """Replay ``result`` as an animation sampled at ``fps``."""
        scene = self._scene(model)
        scene.show_result(result)
        animation(scene, result, self.fps, play=True, repetitions=repetitions)
        self._animated = True

    def update(
        self, t: float, q: ArrayLike, q_d: ArrayLike | None = None, *, jump: bool = False
    ) -> bool:
        """Show the pose at simulation time ``t``; draws at most ``fps`` times per simulated
        second (and always on a jump). Returns whether it drew."""
        self.vis  # noqa: B018 - raises if the viewer is not running
        if not jump and self._last_t <= t < self._last_t + 1.0 / self.fps:
            return False
        scene = self._scene(None)
        if self._animated:  # a replayed animation would override the streamed poses
            self.vis.set_animation(meshcat.animation.Animation(), play=False)
            self._animated = False
        self._last_t = float(t)
        scene.update(t, q, q_d, jump=jump)
        return True
