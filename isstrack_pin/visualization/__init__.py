"""3-D replay of tracking runs in meshcat: the robot, a translucent ghost at q_d(t), both
end-effector paths and markers at the observer's jump instants.

* :func:`export_html` writes one self-contained HTML file (no server, no network needed to view).
* :class:`LiveViewer` serves the scene on 127.0.0.1, replays results and streams poses.
* :class:`TrackingScene` and :func:`animation` are the building blocks of both.
"""

from .playback import LiveViewer, animation, export_html
from .scene import TrackingScene, frame_times, robot_model_of
from .server import local_meshcat
from .visual_model import build_visual_model

__all__ = [
    "LiveViewer",
    "TrackingScene",
    "animation",
    "build_visual_model",
    "export_html",
    "frame_times",
    "local_meshcat",
    "robot_model_of",
]
