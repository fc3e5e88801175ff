"""A meshcat server of its own, bound to 127.0.0.1 and always terminated.

meshcat 0.3.2 runs its scene server in a subprocess (even ``static_html()`` needs one) and
binds its HTTP port to every interface; :func:`local_meshcat` starts it on 127.0.0.1.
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

#: Run by ``python -c``: meshcat's server with its HTTP port bound to 127.0.0.1 (0.3.2 binds
#: HTTP to every interface and has no option for it; its ZMQ socket already uses 127.0.0.1).
_SERVER_CODE = """
import tornado.web
from meshcat.servers import zmqserver
_listen = tornado.web.Application.listen
def _listen_local(self, port, address=None, **kwargs):
    return _listen(self, port, address="127.0.0.1", **kwargs)
tornado.web.Application.listen = _listen_local
zmqserver.main()
"""


@contextlib.contextmanager
def local_meshcat() -> Iterator[meshcat.Visualizer]:
    """A ``meshcat.Visualizer`` on a new server bound to 127.0.0.1, terminated on exit."""
    proc = subprocess.Popen(
        [sys.executable, "-u", "-c", _SERVER_CODE],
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
