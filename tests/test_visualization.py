"""meshcat scenes of tracking runs: static HTML export opened in real headless Chromium, the
live viewer's server, frame sampling and model unwrapping."""

from __future__ import annotations

import os
import re
import shutil
import socket
import time
import urllib.error
import urllib.request
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import umsgpack

import isstrack_pin as ip
import isstrack_pin.visualization.visual_model
from isstrack_pin import visualization as viz
from isstrack_pin.simulation.result import SimulationResult
from isstrack_pin.visualization.visual_model import build_visual_model

try:  # tests/ as a package or as a plain directory on sys.path
    from . import browser
except ImportError:
    import browser

DOCS = Path(__file__).resolve().parents[1] / "docs"
DURATION, SAMPLES, FPS = 4.0, 401, 30.0
JUMPS = (1.0, 2.5)


def make_result(n: int, duration: float = DURATION, samples: int = SAMPLES) -> SimulationResult:
    """Smooth sinusoids q(t), q_d = q + 0.05, two jumps; other fields zero."""
    t = np.linspace(0.0, duration, samples)
    q = 0.6 * np.sin(1.5 * t[:, None] + np.arange(n)[None, :])
    zeros, scalar = np.zeros((samples, n)), np.zeros(samples)
    return SimulationResult(
        t=t,
        q=q,
        q_d=q + 0.05,
        p=zeros,
        p_hat=zeros,
        phi=scalar,
        u=zeros,
        H_o=scalar,
        H_e=scalar,
        W=scalar,
        qdot=zeros,
        u_o=zeros,
        u_d=zeros,
        jump_times=np.array(JUMPS),
    )


def paper_arm() -> ip.models.ReparametrizedModel:
    return ip.reparametrize(ip.load_robot("two_link_vertical", gravity=9.8), ip.PAPER_P)


@pytest.fixture(scope="module")
def exported(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The 2-link paper scenario, Panda and an empty meshcat scene as static HTML."""
    out = tmp_path_factory.mktemp("html")
    files = {}
    for name, model in (("two_link", paper_arm()), ("panda", ip.load_robot("panda"))):
        start = time.perf_counter()
        files[name] = viz.export_html(make_result(model.nv), model, out / f"{name}.html")
        print(
            f"{name}: {files[name].stat().st_size / 1e6:.2f} MB HTML "
            f"in {time.perf_counter() - start:.1f} s"
        )
    with viz.local_meshcat() as vis:
        (out / "empty.html").write_text(vis.static_html(), encoding="utf-8")
    files["empty"] = out / "empty.html"
    return files


@pytest.fixture(scope="module")
def rendered(exported: dict[str, Path]) -> dict[str, browser.Run]:
    """Each export opened in Chromium (instrumented copy), the same page with the tracking scene
    hidden (same camera) and the empty scene; all runs in parallel."""
    if browser.CHROMIUM is None:
        pytest.skip("chromium is not installed (shutil.which('chromium') is None)")
    pages = {}
    for name, page in exported.items():
        text = page.read_text(encoding="utf-8")
        variants = {name: browser.instrument(text)}
        if name != "empty":
            variants[f"{name}_hidden"] = browser.instrument(text, hide_scene=True)
        for key, content in variants.items():
            pages[key] = page.with_name(f"{key}_check.html")
            pages[key].write_text(content, encoding="utf-8")

    def run(key: str) -> browser.Run:
        return browser.start(pages[key], pages[key].with_name(f"{key}.png")).finish()

    start = time.perf_counter()
    with ThreadPoolExecutor(max_workers=2) as pool:  # two cores: more only adds contention
        done = dict(zip(pages, pool.map(run, pages), strict=True))
    print(f"{len(done)} Chromium runs in {time.perf_counter() - start:.1f} s")
    for page in pages.values():  # large copies; the screenshots stay
        page.unlink()
    return done


@pytest.mark.parametrize("name", ["two_link", "panda"])
def test_export_renders_in_headless_chromium(name: str, rendered: dict[str, browser.Run]) -> None:
    run, hidden, empty = rendered[name], rendered[f"{name}_hidden"], rendered["empty"]
    assert run.proc.returncode == 0, run.log[-2000:]
    assert browser.console_errors(run.log) == []
    check = run.check
    assert check, f"the checker wrote nothing; DOM starts {run.dom[:300]!r}"
    assert check["errors"] == []
    ngeoms = {"two_link": 3, "panda": 11}[name]
    assert check["robot"] == ngeoms
    assert check["ghost"] == ngeoms
    assert check["shared"] == ngeoms  # ghost meshes reuse the robot's geometry buffers
    assert check["translucent"] == ngeoms
    assert check["lines"] == 2
    assert check["jumps"] == len(JUMPS)
    assert check["actions"] > 0
    assert check["duration"] == pytest.approx(DURATION, abs=1.5 / FPS)

    image = browser.read_png(run.png)
    assert image.shape == (600, 800, 3)
    vs_empty = browser.changed_fraction(image, browser.read_png(empty.png))
    vs_hidden = browser.changed_fraction(image, browser.read_png(hidden.png))
    print(
        f"{name}: {vs_empty:.1%} of pixels differ from the empty scene, "
        f"{vs_hidden:.1%} from the same view without the tracking scene"
    )
    assert vs_empty > 0.05
    assert vs_hidden > 0.005  # the robot, ghost and paths themselves cover part of the view
    if os.environ.get("ISSTRACK_SAVE_SCREENSHOTS") == "1":
        DOCS.mkdir(exist_ok=True)
        shutil.copyfile(run.png, DOCS / f"screenshot_{name}.png")


def test_export_is_self_contained_and_small(exported: dict[str, Path]) -> None:
    for name in ("two_link", "panda"):
        page = exported[name].read_text(encoding="utf-8")
        assert not re.search(r"<script[^>]*\bsrc\s*=", page)
        assert not re.search(r"""<link[^>]*href\s*=\s*["']?https?:""", page)
        assert not re.search(r"""(src|href)\s*=\s*["']https?://""", page)
    sizes = {name: path.stat().st_size / 1e6 for name, path in exported.items()}
    print("HTML sizes (MB):", {k: round(v, 2) for k, v in sizes.items()})
    assert sizes["two_link"] < sizes["empty"] + 0.5  # scene + 121 frames: a few hundred kB
    # 10.5 MB of Collada text (15.3 MB of HTML before) is 2.5 MB as quantized binary meshes
    assert sizes["panda"] < 6.0


def _animation_keys(page: str) -> tuple[list[list[dict]], list[dict]]:
    cmds = browser.commands(page)
    [anim] = [c for c in cmds if c["type"] == "set_animation"]
    return [t["keys"] for a in anim["animations"] for t in a["clip"]["tracks"]], anim["animations"]


def test_export_frames_are_sampled_at_fps(exported: dict[str, Path], tmp_path: Path) -> None:
    tracks, animations = _animation_keys(exported["two_link"].read_text(encoding="utf-8"))
    expected = int(DURATION * FPS) + 1
    assert {len(k) for k in tracks} == {expected}  # not the 401 solver samples
    assert all(a["clip"]["fps"] == FPS for a in animations)
    # 2 moving links x (robot, ghost); the base cylinder is fixed and not animated
    assert len(animations) == 4
    model = paper_arm()
    result = make_result(2)
    path = viz.export_html(result, model, tmp_path / "slow.html", fps=10)
    tracks, _ = _animation_keys(path.read_text(encoding="utf-8"))
    assert {len(k) for k in tracks} == {int(DURATION * 10) + 1}
    np.testing.assert_allclose(viz.frame_times(result, 10)[[0, -1]], [0.0, DURATION])


def test_export_poses_follow_result_in_paper_coordinates(exported: dict[str, Path]) -> None:
    """The last frame places link 2 (absolute angle θ2) at the joint angles r = Pθ."""
    result = make_result(2)
    _, animations = _animation_keys(exported["two_link"].read_text(encoding="utf-8"))
    link2 = next(a for a in animations if a["path"].endswith("robot/visuals/link2_0"))
    quat = next(t for t in link2["clip"]["tracks"] if t["name"] == ".quaternion")["keys"][-1]
    x, y, z, w = quat["value"]
    theta = np.interp(int(DURATION * FPS) / FPS, result.t, result.q[:, 1])
    # rotation about -y by the absolute angle θ2, composed with the cylinder's visual pitch π/2
    expected = np.array(
        [0.0, np.sin((np.pi / 2 - theta) / 2), 0.0, np.cos((np.pi / 2 - theta) / 2)]
    )
    assert np.allclose([x, y, z, w], expected, atol=1e-5) or np.allclose(
        [x, y, z, w], -expected, atol=1e-5
    )


@pytest.fixture
def live() -> viz.LiveViewer:
    viewer = viz.LiveViewer(paper_arm(), verbose=True)
    with viewer:
        yield viewer
    assert viewer.server_process is None


def test_live_viewer_serves_on_localhost_and_stops(
    capsys: pytest.CaptureFixture[str], live: viz.LiveViewer
) -> None:
    assert live.url.startswith("http://127.0.0.1:")
    assert "127.0.0.1" in capsys.readouterr().out
    with urllib.request.urlopen(live.url, timeout=5) as response:
        assert response.status == 200
        assert b"meshcat" in response.read().lower()
    port = int(live.url.split(":")[2].split("/")[0])
    try:
        other = socket.gethostbyname(socket.gethostname())
    except OSError:
        other = "127.0.0.1"
    if not other.startswith("127."):  # bound to loopback only: not reachable on the LAN address
        with pytest.raises(OSError):
            socket.create_connection((other, port), timeout=2).close()

    result = make_result(2)
    live.show(result)
    drawn = [
        live.update(t, q, qd, jump=bool(np.isclose(JUMPS, t).any()))
        for t, q, qd in zip(result.t, result.q, result.q_d, strict=True)
    ]
    assert 0 < sum(drawn) <= DURATION * FPS + 3  # throttled to the display rate
    cmds = browser.commands(live.vis.static_html())
    ghost = [c for c in cmds if c["type"] == "set_object" and "/isstrack/ghost/" in c["path"]]
    assert ghost == []  # the page's script gives the ghost the robot's meshes (sent once)
    with urllib.request.urlopen(live.url, timeout=5) as response:
        page = response.read().decode("utf-8")
    assert 'id="isstrack-legend"' in page and "isstrack_shared" in page
    # streaming replaced the replayed animation (which would override the streamed poses)
    assert [c["animations"] for c in cmds if c["type"] == "set_animation"] == [[]]
    assert live.update(0.0, result.q[0], result.q_d[0])  # a new run restarts the paths
    assert live.scene is not None and len(live.scene._trail) == 1
    proc = live.server_process
    live.close()
    assert proc.poll() is not None
    with pytest.raises(urllib.error.URLError):
        urllib.request.urlopen(f"http://127.0.0.1:{port}/static/", timeout=2)
    with pytest.raises(ip.IsstrackError, match="not running"):
        live.update(0.0, result.q[0])


@pytest.mark.parametrize("name", ["ur5", "xarm7", "kinova"])
def test_scene_builds_for_example_robots(name: str) -> None:
    model = ip.load_robot(name)
    result = make_result(model.nv, duration=1.0, samples=50)
    with viz.local_meshcat() as vis:
        scene = viz.TrackingScene(vis, model)
        scene.show_result(result)
        anim = viz.animation(scene, result, fps=20)
        page = vis.static_html()
        proc = vis.window.server_proc
    assert proc.poll() is not None
    cmds = browser.commands(page)
    paths = {c["path"] for c in cmds if c["type"] == "set_object"}
    ngeoms = scene.geometry.ngeoms
    assert sum("/isstrack/robot/visuals/" in p for p in paths) == ngeoms
    assert sum("/isstrack/ghost/visuals/" in p for p in paths) == ngeoms
    assert all(len(t.frames) == 21 for clip in anim.clips.values() for t in clip.tracks.values())
    print(f"{name}: live scene {len(page) / 1e6:.1f} MB (robot and ghost meshes)")


def test_robot_model_of_unwraps_and_rejects_paper_arm() -> None:
    base = ip.load_robot("two_link_vertical", gravity=9.8)
    robot, to_joint = viz.robot_model_of(base)
    assert robot is base
    np.testing.assert_array_equal(to_joint(np.array([0.1, 0.2])), [0.1, 0.2])
    arm = paper_arm()
    robot, to_joint = viz.robot_model_of(arm)
    assert robot is arm.base
    theta = np.array([[0.3, 0.5], [0.1, -0.2]])
    np.testing.assert_allclose(to_joint(theta), arm.to_base(theta))
    np.testing.assert_allclose(to_joint(theta[0]), [0.3, 0.2])
    with pytest.raises(ip.exceptions.ModelError, match="two_link_vertical"):
        viz.robot_model_of(ip.models.PaperArm())


def test_bad_inputs_raise_clear_errors(tmp_path: Path) -> None:
    arm = paper_arm()
    result = make_result(3)
    with pytest.raises(ip.exceptions.ConfigurationError, match=r"result\.q must be"):
        viz.export_html(result, arm, tmp_path / "x.html")
    with pytest.raises(ip.exceptions.ConfigurationError, match="fps"):
        viz.frame_times(make_result(2), fps=0)
    with pytest.raises(ip.exceptions.ModelError, match="PaperArm"):
        viz.export_html(make_result(2), ip.models.PaperArm(), tmp_path / "y.html")
    assert not (tmp_path / "x.html").exists()


def _requested_urls(page: Path, tmp_path: Path) -> tuple[list[str], str]:
    """Every URL headless Chromium requested while opening ``page`` (its net log), and the DOM
    after the virtual time budget."""
    import json
    import subprocess
    import tempfile

    log = tmp_path / f"{page.stem}_netlog.json"
    with tempfile.TemporaryDirectory(prefix="isstrack-chromium-") as profile:
        proc = subprocess.run(
            [
                browser.CHROMIUM,
                *browser.FLAGS,
                f"--user-data-dir={profile}",
                "--virtual-time-budget=4000",
                f"--log-net-log={log}",
                "--dump-dom",
                page.resolve().as_uri(),
            ],
            capture_output=True,
            timeout=120,
            check=False,
        )
    text = log.read_text(encoding="utf-8").rstrip().rstrip(",")
    if not text.endswith("}"):  # a log cut short at exit: close the events list
        text = text.rstrip(",\n") + "]}"
    netlog = json.loads(text)
    start_job = netlog["constants"]["logEventTypes"]["URL_REQUEST_START_JOB"]
    # requests the page made (its initiator is the page's origin, "null" for file:); Chromium's
    # own background traffic (time, updates, accounts) has initiator "not an origin"
    urls = [
        e["params"]["url"]
        for e in netlog.get("events", [])
        if e.get("type") == start_job
        and "url" in e.get("params", {})
        and e["params"].get("initiator") != "not an origin"
    ]
    return urls, proc.stdout.decode("utf-8", "replace")


def test_exported_html_makes_no_network_request(exported: dict[str, Path], tmp_path: Path) -> None:
    """Opened in headless Chromium, the export requests only file:, data:, blob: or about:."""
    if browser.CHROMIUM is None:
        pytest.skip("chromium is not installed (shutil.which('chromium') is None)")
    allowed = ("file:", "data:", "blob:", "about:")
    # the recorder sees a network request when there is one (the network is closed here, but
    # the attempt is logged)
    probe = tmp_path / "probe.html"
    probe.write_text(
        '<html><body><img src="http://127.0.0.1:9/x.png"></body></html>', encoding="utf-8"
    )
    seen, _ = _requested_urls(probe, tmp_path)
    assert any(u.startswith("http://127.0.0.1:9/") for u in seen)
    urls, dom = _requested_urls(exported["two_link"], tmp_path)
    assert "<canvas" in dom  # the page ran: meshcat drew its WebGL canvas
    assert [u for u in urls if not u.startswith(allowed)] == []


# -- the live page in a real browser ------------------------------------------------------------
READY_JS = (  # % number of geometries: every mesh, its ghost, both paths, markers, animation
    f"(function () {{ var s = {browser.SCENE_STATE_JS}; "
    "return s.robot == %(n)d && s.shared == %(n)d && s.lines == 2 && s.jumps == 2 "
    "&& s.actions > 0; })()"
)
PAUSE_JS = "viewer.animator.pause(), viewer.animator.seek(0), true"
HIDE_ROBOT_JS = (
    "['robot', 'ghost'].forEach(function (w) { viewer.scene_tree.find(['meshcat', 'isstrack', w])"
    ".object.visible = false; }), viewer.set_dirty(), true"
)


@pytest.mark.parametrize("name", ["ur5"])
def test_live_page_matches_the_export_for_a_late_browser(name: str, tmp_path: Path) -> None:
    """A browser opening the live URL after the replay started gets the whole scene: the same
    camera, background, ghost, paths, legend and pixels as the exported file; the robot fills
    part of the view (compared with the same page with robot and ghost hidden)."""
    if browser.CHROMIUM is None:
        pytest.skip("chromium is not installed (shutil.which('chromium') is None)")
    model = ip.load_robot(name)
    result = make_result(model.nv)
    exported = viz.export_html(result, model, tmp_path / "export.html")
    ngeoms = build_visual_model(model).ngeoms
    ready = READY_JS % {"n": ngeoms}
    with browser.DevTools() as page:
        with viz.LiveViewer(model, verbose=False) as live:
            live.show(result)
            time.sleep(0.5)  # the browser connects after everything was sent
            page.open(live.url)
            seconds = page.wait_for(ready, timeout=60)
            live_state = page.evaluate(browser.SCENE_STATE_JS)
            page.evaluate(PAUSE_JS)
            time.sleep(0.5)
            live_png = page.screenshot(tmp_path / "live.png")
            page.evaluate(HIDE_ROBOT_JS)
            time.sleep(0.5)
            hidden_png = page.screenshot(tmp_path / "live_hidden.png")
            proc = live.server_process
        assert proc.poll() is not None
        page.open(exported.resolve().as_uri())
        page.wait_for(ready, timeout=60)
        export_state = page.evaluate(browser.SCENE_STATE_JS)
        page.evaluate(PAUSE_JS)
        time.sleep(0.5)
        export_png = page.screenshot(tmp_path / "export.png")
    print(f"{name}: live scene complete {seconds:.2f} s after opening the page; {live_state}")
    assert live_state["robot"] == live_state["ghost"] == live_state["shared"] == ngeoms
    assert live_state["jumps"] == len(JUMPS)
    assert "end-effector path" in live_state["legend"] and "jumps" in live_state["legend"]
    np.testing.assert_allclose(live_state["camera"], export_state["camera"], rtol=1e-9)
    assert live_state["top_color"] == export_state["top_color"] != [135, 206, 250]
    assert {k: v for k, v in live_state.items() if k != "camera"} == {
        k: v for k, v in export_state.items() if k != "camera"
    }
    same = browser.changed_fraction(live_png, export_png)
    h, w, _ = live_png.shape
    centre = (slice(h // 8, 7 * h // 8), slice(w // 8, 7 * w // 8))
    robot = browser.changed_fraction(live_png[centre], hidden_png[centre])
    print(f"{name}: {same:.2%} of pixels differ live vs export, robot covers {robot:.1%}")
    assert same < 0.002
    assert robot > 0.02  # the robot and ghost are in view, not a speck or off screen


# -- missing meshes: collision geometry or link frames -----------------------------------------
_INERTIA = '<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/>'


def _urdf_missing_meshes(collision: bool) -> str:
    coll = (
        '<collision><origin xyz="0 0 0.2"/><geometry><cylinder radius="0.03" length="0.4"/>'
        "</geometry></collision>"
        if collision
        else ""
    )
    return f"""<robot name="lost">
  <link name="base"><inertial><mass value="1"/>{_INERTIA}</inertial>
    <visual><geometry><mesh filename="package://nowhere/base.stl"/></geometry></visual></link>
  <link name="l1"><inertial><origin xyz="0 0 0.2"/><mass value="1"/>{_INERTIA}</inertial>
    <visual><geometry><mesh filename="meshes/l1.stl"/></geometry></visual>{coll}</link>
  <link name="l2"><inertial><origin xyz="0 0 0.15"/><mass value="1"/>{_INERTIA}</inertial>
    <visual><geometry><mesh filename="meshes/l2.stl"/></geometry></visual></link>
  <link name="tool"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="10" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.4"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="10" velocity="1"/></joint>
  <joint name="jt" type="fixed"><parent link="l2"/><child link="tool"/><origin xyz="0 0 0.3"/>
  </joint>
</robot>"""


@pytest.mark.parametrize("collision", [True, False])
def test_missing_meshes_fall_back_with_a_warning(collision: bool, tmp_path: Path) -> None:
    (tmp_path / "arm.urdf").write_text(_urdf_missing_meshes(collision), encoding="utf-8")
    model = ip.load_robot(tmp_path / "arm.urdf")
    expected = "collision geometry" if collision else "spheres and cylinders"
    with pytest.warns(ip.exceptions.IsstrackWarning, match=expected) as record:
        path = viz.export_html(make_result(2, duration=1.0, samples=11), model, tmp_path / "a.html")
    [warning] = [w for w in record if issubclass(w.category, ip.exceptions.IsstrackWarning)]
    assert "--package-dir" in str(warning.message)
    cmds = browser.commands(path.read_text(encoding="utf-8"))
    robot = [c for c in cmds if c["type"] == "set_object" and "/isstrack/robot/" in c["path"]]
    kinds = sorted(c["object"]["geometries"][0]["type"] for c in robot)
    if collision:  # the one collision cylinder of l1
        assert kinds == ["CylinderGeometry"]
        return
    # spheres at base, j1, j2; cylinders j1 -> j2 (0.4 m) and j2 -> tool (0.3 m)
    assert kinds == ["CylinderGeometry"] * 2 + ["SphereGeometry"] * 3
    heights = sorted(c["object"]["geometries"][0]["height"] for c in robot if "Cyl" in str(c))
    np.testing.assert_allclose(heights, [0.3, 0.4])
    geometry = viz.visual_model.link_frame_model(model)
    data, gdata = model.model.createData(), geometry.createData()
    q = np.array([0.7, -0.4])
    pin.forwardKinematics(model.model, data, q)
    pin.updateGeometryPlacements(model.model, data, geometry, gdata)
    at = {o.name: gdata.oMg[i] for i, o in enumerate(geometry.geometryObjects)}
    # closed form: rotations about y; joint 2 at 0.4 (sin q1, 0, cos q1)
    np.testing.assert_allclose(
        at["frame_j2"].translation, 0.4 * np.array([np.sin(0.7), 0, np.cos(0.7)]), atol=1e-12
    )
    tip = at["frame_j2"].translation + 0.3 * np.array([np.sin(0.3), 0, np.cos(0.3)])
    mid = at["link_j2_jt"]  # the cylinder j2 -> tool: centred half-way, axis along the link
    np.testing.assert_allclose(
        mid.translation, 0.5 * (at["frame_j2"].translation + tip), atol=1e-12
    )
    np.testing.assert_allclose(
        mid.rotation[:, 2], np.array([np.sin(0.3), 0, np.cos(0.3)]), atol=1e-12
    )


# -- compact meshes -----------------------------------------------------------------------------
def test_compact_mesh_quantizes_merges_and_encodes() -> None:
    """A cube as a triangle soup (36 vertices, flat normals): merged to 4 vertices per face
    (24), positions within half-extent / 32767, triangles unchanged as point sets."""
    from isstrack_pin.visualization.meshes import CompactMeshGeometry

    corners = np.array([[x, y, z] for x in (0, 2) for y in (0, 1) for z in (0, 0.5)], float)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    tris = np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))])
    soup = corners[tris].reshape(-1, 3) + np.array([0.1, -0.2, 0.3])
    normals = np.repeat(np.cross(soup[1::3] - soup[0::3], soup[2::3] - soup[0::3]), 3, axis=0)
    mesh = CompactMeshGeometry(soup, np.arange(36).reshape(-1, 3), normals)
    assert len(mesh.position) == 24 and len(mesh.faces) == 12
    step = mesh.half_extent / 32767
    np.testing.assert_allclose(mesh.half_extent, [1.0, 0.5, 0.25])
    got = {tuple(sorted(map(tuple, np.round(mesh.vertices[f], 6)))) for f in mesh.faces}
    want = {tuple(sorted(map(tuple, np.round(soup[3 * k : 3 * k + 3], 6)))) for k in range(12)}
    assert got == want
    assert np.abs(mesh.vertices - np.round(mesh.vertices / step) * step).max() <= step.max()
    lowered = mesh.lower({})["data"]
    pos = lowered["attributes"]["position"]
    assert (pos["type"], pos["normalized"]) == ("Int16Array", True)
    decoded = np.frombuffer(pos["array"].data, dtype=np.int16).reshape(-1, 3)
    T = mesh.intrinsic_transform().T  # three.js reads the flattened matrix column-major
    np.testing.assert_allclose(decoded / 32767 @ T[:3, :3].T + T[:3, 3], mesh.vertices, atol=1e-12)
    assert lowered["index"]["type"] == "Uint16Array"


def test_compact_mesh_matches_the_assimp_loader() -> None:
    """trimesh reads Panda's Collada meshes as coal/assimp does (bounding boxes), with the
    files' two colours, in a quarter of the text's bytes."""
    import umsgpack
    from pinocchio.visualize.meshcat_visualizer import loadMesh

    from isstrack_pin.visualization.meshes import compact_mesh

    geometry = build_visual_model(ip.load_robot("panda"))
    text = packed = 0
    colours = set()
    for g in geometry.geometryObjects:
        mesh = compact_mesh(g.meshPath)
        ref = loadMesh(g.geometry).vertices / np.asarray(g.meshScale)
        np.testing.assert_allclose(
            mesh.vertices.min(0), ref.min(0), atol=2 * mesh.half_extent.max() / 32767
        )
        np.testing.assert_allclose(
            mesh.vertices.max(0), ref.max(0), atol=2 * mesh.half_extent.max() / 32767
        )
        colours |= {tuple(c) for c in mesh.color}
        text += Path(g.meshPath).stat().st_size
        packed += len(umsgpack.packb(mesh.lower({})))
    print(f"panda meshes: {text / 1e6:.1f} MB of files, {packed / 1e6:.2f} MB compact")
    assert {(230, 235, 237), (64, 64, 64)} <= colours
    assert packed < 0.25 * text


def test_server_replays_camera_and_background_before_meshes() -> None:
    with viz.local_meshcat() as vis:
        scene = viz.TrackingScene(vis, ip.load_robot("ur5"))
        scene.show_result(make_result(6, duration=1.0, samples=11))
        vis["isstrack/late"].set_property("visible", True)  # set after the meshes
        cmds = browser.commands(vis.static_html())
    kinds = [(c["type"], c["path"]) for c in cmds]
    first_mesh = next(i for i, (t, p) in enumerate(kinds) if t == "set_object")
    camera = kinds.index(("set_property", "/Cameras/default/rotated/<object>"))
    background = max(i for i, (t, p) in enumerate(kinds) if p == "/Background")
    assert camera < first_mesh and background < first_mesh
    assert kinds.index(("set_property", "/meshcat/isstrack/late")) < first_mesh
    sizes = [len(umsgpack.packb(c)) for c in cmds if c["type"] == "set_object"]
    assert sizes == sorted(sizes)  # smallest first: the lines and markers before the meshes
