"""The URDF rewrite cache (isstrack_pin.models.rewrite_cache): a file loaded before loads again
without yourdfpy into the same model; a broken file is refused every time; a damaged entry
is rewritten; a changed file is a new entry."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from isstrack_pin import load_robot
from isstrack_pin.exceptions import UnsupportedJointError
from isstrack_pin.models import rewrite_cache

ARM = """<robot name="arm">
  <link name="base"/>
  <link name="l1"><inertial><mass value="1.2"/><origin xyz="0 0 0.1"/>
    <inertia ixx="0.02" iyy="0.02" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l2"><inertial><mass value="0.8"/><origin xyz="0.1 0 0"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.005" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="finger"><inertial><mass value="0.05"/>
    <inertia ixx="1e-5" iyy="1e-5" izz="1e-5" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j1" type="continuous"><parent link="base"/><child link="l1"/>
    <axis xyz="0 0 1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0 0 0.2"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="10" velocity="2"/></joint>
  <joint name="finger_joint" type="prismatic"><parent link="l2"/><child link="finger"/>
    <origin xyz="0.2 0 0"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="0.04" effort="10" velocity="0.1"/></joint>
</robot>
"""


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.delenv("ISSTRACK_NO_CACHE", raising=False)
    monkeypatch.setenv("ISSTRACK_CACHE_DIR", str(tmp_path / "cache"))
    return tmp_path / "cache" / "urdf"


def _summary(model):
    q = np.linspace(0.1, 0.3, model.nv)
    M, grad_V = model.mass_matrix(q), model.potential_gradient(q)
    return model.joint_names, M, grad_V, model.info.locked_joints


def _load(path):
    with pytest.warns(Warning):  # the default lock of the gripper-like joint is announced
        return load_robot(path)


def test_a_second_load_uses_the_entry_without_yourdfpy(cache, tmp_path, monkeypatch):
    path = tmp_path / "arm.urdf"
    path.write_text(ARM)
    first = _summary(_load(path))
    entries = list(cache.glob("*.json"))
    assert len(entries) == 1
    monkeypatch.setitem(sys.modules, "yourdfpy", None)  # importing it now fails
    second = _summary(_load(path))  # the warning still comes: it is not part of the entry
    assert first[0] == second[0] and first[3] == second[3] == ("finger_joint",)
    np.testing.assert_array_equal(first[1], second[1])
    np.testing.assert_array_equal(first[2], second[2])


def test_without_the_cache_yourdfpy_is_needed(cache, tmp_path, monkeypatch):
    """The test above bites: with the cache off the same load needs yourdfpy."""
    monkeypatch.setenv("ISSTRACK_NO_CACHE", "1")
    path = tmp_path / "arm.urdf"
    path.write_text(ARM)
    monkeypatch.setitem(sys.modules, "yourdfpy", None)
    with pytest.raises(ImportError):
        load_robot(path)
    assert not cache.exists()


def test_a_fresh_process_does_not_import_yourdfpy(cache, tmp_path):
    path = tmp_path / "arm.urdf"
    path.write_text(ARM)
    _load(path)
    script = (
        "import sys, warnings\nwarnings.simplefilter('ignore')\n"
        f"from isstrack_pin import load_robot\nm = load_robot({str(path)!r})\n"
        "print(m.nv, 'yourdfpy' in sys.modules, 'trimesh' in sys.modules)\n"
    )
    env = {**__import__("os").environ, "ISSTRACK_CACHE_DIR": str(cache.parent)}
    env.pop("ISSTRACK_NO_CACHE", None)
    out = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, check=True, env=env,
        timeout=120,
    ).stdout.split()  # fmt: skip
    assert out == ["2", "False", "False"], out


def test_broken_files_are_refused_every_time_and_never_stored(cache, tmp_path):
    path = tmp_path / "bad.urdf"
    path.write_text(ARM.replace('type="prismatic"', 'type="floating"'))
    for _ in range(2):
        with pytest.raises(UnsupportedJointError, match="floating"):
            load_robot(path)
    assert not cache.exists() or not list(cache.glob("*.json"))


def test_a_damaged_entry_is_written_again(cache, tmp_path):
    path = tmp_path / "arm.urdf"
    path.write_text(ARM)
    want = _summary(_load(path))
    (entry,) = cache.glob("*.json")
    entry.write_text("{not json")
    got = _summary(_load(path))
    np.testing.assert_array_equal(got[1], want[1])
    assert entry.read_text().startswith("{") and "xml" in entry.read_text()


def test_a_changed_file_is_a_new_entry(cache, tmp_path):
    path = tmp_path / "arm.urdf"
    path.write_text(ARM)
    light = _summary(_load(path))
    path.write_text(ARM.replace('<mass value="0.8"/>', '<mass value="1.6"/>'))
    heavy = _summary(_load(path))
    assert len(list(cache.glob("*.json"))) == 2
    assert heavy[1][1, 1] > light[1][1, 1]  # the cached rewrite is not the old file's


def test_the_directory_follows_the_environment(monkeypatch, tmp_path):
    monkeypatch.delenv("ISSTRACK_NO_CACHE", raising=False)
    monkeypatch.delenv("ISSTRACK_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert rewrite_cache.cache_directory() == Path(tmp_path) / "isstrack_pin" / "urdf"
    monkeypatch.setenv("ISSTRACK_NO_CACHE", "1")
    assert rewrite_cache.cache_directory() is None


def test_an_entry_is_keyed_on_the_installed_yourdfpy(cache, tmp_path, monkeypatch):
    """The parser's identity names each module of the installed yourdfpy by size and
    modification time, so an upgrade (here: a module of a stand-in package rewritten) keys a
    new entry and the old one is not used; without yourdfpy the identity is "none"."""
    import importlib.machinery
    import os

    import yourdfpy

    real = rewrite_cache.parser_identity()
    assert "urdf.py:" in real and real == rewrite_cache.parser_identity()
    assert str(Path(yourdfpy.__file__).stat().st_size) in real
    fake = tmp_path / "site" / "yourdfpy"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text("")
    (fake / "urdf.py").write_text("VERSION = 1\n")
    spec = importlib.machinery.ModuleSpec("yourdfpy", None, origin=str(fake / "__init__.py"))
    finder = rewrite_cache.importlib.machinery.PathFinder
    found = finder.find_spec

    def stand_in(name, *args, **kwargs):  # (every other import still finds its module)
        return spec if name == "yourdfpy" else found(name, *args, **kwargs)

    monkeypatch.setattr(finder, "find_spec", stand_in)
    before = rewrite_cache.parser_identity()
    key_before = rewrite_cache._key(ARM, True)
    (fake / "urdf.py").write_text("VERSION = 22\n")  # the upgrade: another size
    os.utime(fake / "urdf.py", ns=(1, 1))
    assert rewrite_cache.parser_identity() != before
    assert rewrite_cache._key(ARM, True) != key_before
    spec = None  # (stand_in reads it): yourdfpy not installed
    assert rewrite_cache.parser_identity() == "none"
