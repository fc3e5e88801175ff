"""A meshcat server of its own, bound to 127.0.0.1 and always terminated.

meshcat 0.3.2 runs its scene server in a subprocess (even ``static_html()`` needs one) and
binds its HTTP port to every interface; :func:`local_meshcat` starts it on 127.0.0.1 with two
changes to the server (:data:`_SERVER_CODE`):

* **Replay order.** The server keeps the scene tree and replays it to every browser that
  connects (and into ``static_html()``), but in tree order: the robot's meshes first, the camera
  and background last, the animation on the root before any object exists. A browser that
  connects late showed meshcat's default camera and blue background until megabytes of meshes
  had been parsed. The patched server replays transforms and properties first, then the objects
  smallest first, then animations.
* **Page.** ``/static/`` serves meshcat's page with ``page_extra`` (HTML: the legend and the
  script sharing the ghost's meshes) before ``</body>``, so the live page matches the export.
"""

from __future__ import annotations

import contextlib
import subprocess
import sys
import warnings
from collections.abc import Iterator

with warnings.catch_warnings():  # meshcat 0.3.2 imports the deprecated zmq.eventloop.ioloop
    warnings.simplefilter("ignore", DeprecationWarning)
    import meshcat

from ..exceptions import IsstrackError

__all__ = ["local_meshcat"]

#: Run by ``python -c CODE PAGE_EXTRA``: meshcat's server with its HTTP port bound to 127.0.0.1
#: (0.3.2 binds HTTP to every interface and has no option for it; its ZMQ socket already uses
#: 127.0.0.1), the scene replayed small things first, and PAGE_EXTRA added to its page.
_SERVER_CODE = r"""
import os, sys
import tornado.web
from meshcat.servers import zmqserver

PAGE_EXTRA = sys.argv.pop(1) if len(sys.argv) > 1 else ""  # not for its argparse
_listen = tornado.web.Application.listen
def _listen_local(self, port, address=None, **kwargs):
    return _listen(self, port, address="127.0.0.1", **kwargs)
tornado.web.Application.listen = _listen_local

def ordered_commands(tree):
    '''Transforms and properties first, objects smallest first, animations last.'''
    first, objects, last = [], [], []
    def visit(node, owner):
        cmds = None
        if node.object is not None:
            cmds = [node.object, *node.properties]
            objects.append((len(node.object), cmds))
        elif owner is not None:
            owner.extend(node.properties)  # "<object>" properties apply to the parent's object
        else:
            first.extend(node.properties)
        if node.transform is not None:
            first.append(node.transform)
        if node.animation is not None:
            last.append(node.animation)
        for name, child in node.items():
            visit(child, cmds if name == "<object>" else None)
    visit(tree, None)
    objects.sort(key=lambda item: item[0])
    return first + [c for _, cmds in objects for c in cmds] + last

class Index(tornado.web.RequestHandler):
    def get(self):
        with open(os.path.join(zmqserver.VIEWER_ROOT, zmqserver.VIEWER_HTML)) as f:
            page = f.read()
        cut = page.rfind("</body>")
        self.set_header("Cache-Control", "no-store, no-cache, must-revalidate, max-age=0")
        self.write(page[:cut] + PAGE_EXTRA + page[cut:])

class Bridge(zmqserver.ZMQWebSocketBridge):
    def make_app(self):
        return tornado.web.Application([
            (r"/static/(?:index\.html)?", Index),
            (r"/static/(.*)", zmqserver.StaticFileHandlerNoCache,
             {"path": zmqserver.VIEWER_ROOT, "default_filename": zmqserver.VIEWER_HTML}),
            (r"/", zmqserver.WebSocketHandler, {"bridge": self}),
        ])

    def send_scene(self, websocket):
        for data in ordered_commands(self.tree):
            websocket.write_message(data, binary=True)

    def handle_zmq(self, frames):
        if frames[0] != b"get_scene":
            return super().handle_zmq(frames)
        walk = zmqserver.walk
        commands = ordered_commands(self.tree)
        class Node:  # one node per command, in order, for the inherited page builder
            def __init__(self, data):
                self.object, self.properties, self.transform, self.animation = data, [], None, None
        zmqserver.walk = lambda tree: (Node(c) for c in commands)
        try:
            return super().handle_zmq(frames)
        finally:
            zmqserver.walk = walk

zmqserver.ZMQWebSocketBridge = Bridge
zmqserver.main()
"""


@contextlib.contextmanager
def local_meshcat(page_extra: str = "") -> Iterator[meshcat.Visualizer]:
    """A ``meshcat.Visualizer`` on a new server bound to 127.0.0.1, terminated on exit.

    Args:
        page_extra: HTML inserted before ``</body>`` of the page the server serves at
            ``/static/`` (not into ``static_html()``, whose callers add their own).
    """
    proc = subprocess.Popen(
        [sys.executable, "-u", "-c", _SERVER_CODE, page_extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    vis = None
    try:
        urls: dict[str, str] = {}
        while len(urls) < 2:
            line = proc.stdout.readline().decode("utf-8").strip() if proc.stdout else ""
            if not line and proc.poll() is not None:
                raise IsstrackError(
                    f"the meshcat server exited at start-up (code {proc.returncode})"
                )
            key, _, value = line.partition("=")
            if key in ("zmq_url", "web_url"):
                urls[key] = value
        with contextlib.redirect_stdout(None):  # meshcat prints its URL; callers decide
            vis = meshcat.Visualizer(zmq_url=urls["zmq_url"])
        vis.window.web_url = urls["web_url"]
        vis.window.server_proc = proc
        yield vis
    finally:
        if vis is not None:
            vis.window.zmq_socket.close(linger=0)
        proc.terminate()
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        if proc.stdout:
            proc.stdout.close()
