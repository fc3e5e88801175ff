"""``isstrack check-model`` and ``isstrack run --plant``."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
from cli_support import assert_one_line_error, read_csv

from isstrack_pin.cli import main

pytest.importorskip("mujoco")
pytest.importorskip("pybullet")

TWO_LINK_MJCF = Path(__file__).parent / "data" / "two_link_vertical.xml"


def test_check_model_passes_and_fails_on_the_threshold(capsys):
    assert main(["check-model", "ur5", "--engine", "mujoco"]) == 0
    out = capsys.readouterr().out
    assert "mass_matrix" in out and "gravity" in out and "damping" in out and "agree" in out
    # the same numbers judged against an impossible threshold: exit code 1
    assert main(["check-model", "ur5", "--threshold", "1e-30"]) == 1
    assert "DO NOT agree" in capsys.readouterr().out


def test_check_model_json_is_clean_even_when_pybullet_complains(capsys):
    """allegro_left_hand has inertias PyBullet zeroes (with b3Warning lines on stdout): the
    JSON stays parseable and the mismatch gives exit code 1."""
    argv = ["check-model", "allegro_left_hand", "--no-inertial-check"]  # loaded as written
    assert main([*argv, "--engine", "pybullet", "--json"]) == 1
    report = json.loads(capsys.readouterr().out)
    assert report["passed"] is False and report["errors"]["mass_matrix"] > 1e-2
    assert main(["check-model", str(TWO_LINK_MJCF), "--json", "--random", "2"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["n_configurations"] == 3 and report["passed"] is True


def test_check_model_bad_input(capsys, monkeypatch):
    assert main(["check-model", "no_such_robot"]) == 2
    assert_one_line_error(capsys.readouterr().err, "check-model")
    assert main(["check-model", "allegro_left_hand", "--no-inertial-check"]) == 2  # MuJoCo
    assert "inertia" in assert_one_line_error(capsys.readouterr().err, "check-model")
    monkeypatch.setitem(sys.modules, "mujoco", None)
    assert main(["check-model", "panda"]) == 2
    assert "isstrack_pin[mujoco]" in assert_one_line_error(capsys.readouterr().err, "check-model")


def run(tmp_path: Path, name: str, *extra: str) -> tuple[list[str], np.ndarray]:
    out = tmp_path / name
    argv = ["run", "ur5", "--t-end", "0.2", "--no-plots", "--no-html", "-q", "--out", str(out)]
    assert main([*argv, *extra]) == 0
    assert (out / "summary.json").is_file()
    return read_csv(out / "trajectory.csv")


def test_run_through_mujoco_writes_the_same_outputs(tmp_path):
    head_mj, mj = run(tmp_path, "mj", "--plant", "mujoco", "--control-rate", "1000")
    head_pin, pin = run(tmp_path, "pin", "--plant", "pinocchio", "--control-rate", "1000")
    head_pb, pb = run(tmp_path, "pb", "--plant", "pybullet", "--control-rate", "1000")
    assert head_mj == head_pin == head_pb
    assert mj.shape == pin.shape == (201, len(head_pin))
    q = [i for i, h in enumerate(head_pin) if h.startswith("q_")]
    assert np.abs(pin[-1, q] - pin[0, q]).max() > 1e-3  # it moved
    np.testing.assert_allclose(mj[:, q], pin[:, q], atol=1e-9)  # RK4 vs RK4
    np.testing.assert_allclose(pb[:, q], pin[:, q], atol=1e-3)  # semi-implicit Euler
    assert np.abs(pb[:, q] - pin[:, q]).max() > 1e-9


def test_run_plant_errors(tmp_path, capsys, monkeypatch):
    argv = ["run", "ur5", "--t-end", "0.1", "-q", "--out", str(tmp_path)]
    assert main([*argv, "--plant", "mujoco"]) == 2  # no --control-rate
    assert "--control-rate" in assert_one_line_error(capsys.readouterr().err, "run")
    rate = ["--control-rate", "1000"]
    assert main([*argv, *rate, "--plant", "mujoco", "--plant-integrator", "rk45"]) == 2
    assert "integrator" in assert_one_line_error(capsys.readouterr().err, "run")
    monkeypatch.setitem(sys.modules, "mujoco", None)
    assert main([*argv, *rate, "--plant", "mujoco"]) == 2
    assert "isstrack_pin[mujoco]" in assert_one_line_error(capsys.readouterr().err, "run")


def test_everything_else_works_without_the_engines(tmp_path):
    """A fresh interpreter in which mujoco and pybullet cannot be imported: the library, the
    CLI and a default run work; only the engine plant asks for its extra."""
    import subprocess

    code = f"""
import sys
sys.modules["mujoco"] = None
sys.modules["pybullet"] = None
import isstrack_pin, isstrack_pin.plants.model_check, isstrack_pin.plants.mujoco_plant
from isstrack_pin.cli import main
out = {str(tmp_path)!r}
assert main(["run", "ur5", "--t-end", "0.05", "-q", "--no-plots", "--no-html", "--out", out]) == 0
assert main(["run", "ur5", "--t-end", "0.05", "-q", "--no-plots", "--no-html", "--out", out,
             "--control-rate", "1000"]) == 0
assert main(["run", "ur5", "--t-end", "0.05", "-q", "--out", out, "--control-rate", "1000",
             "--plant", "pybullet"]) == 2
"""
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "isstrack_pin[pybullet]" in proc.stderr
