"""The plant-engine registry: the three engines as the library brings them (integrators and
the model check read from their classes, engines imported only when a plant is built), and a
toy engine registered here that appears in ``run --plant`` and ``check-model --engine``,
closes the sampled loop and is checked by ``check_model``."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from cli_support import read_csv

from isstrack_pin.cli import main
from isstrack_pin.exceptions import ConfigurationError
from isstrack_pin.plants import ModelPlant
from isstrack_pin.plants.model_check import check_model
from isstrack_pin.plants.model_plant import INTEGRATORS
from isstrack_pin.plants.mujoco_plant import MUJOCO_INTEGRATORS, MujocoPlant
from isstrack_pin.plants.pybullet_plant import PyBulletPlant
from isstrack_pin.plants.registry import (
    engine_entries,
    engine_entry,
    engine_names,
    register_engine,
    unregister_engine,
)

EPS = 1e-6  # the toy engine's relative error in M(q)


def test_the_engines_the_library_brings():
    assert engine_names() == ("pinocchio", "mujoco", "pybullet")
    assert [(e.cls, e.extra) for e in engine_entries()] == [
        (ModelPlant, None),
        (MujocoPlant, "mujoco"),
        (PyBulletPlant, "pybullet"),
    ]
    assert engine_entry("pinocchio").integrators == INTEGRATORS
    assert engine_entry("mujoco").integrators == tuple(MUJOCO_INTEGRATORS)
    assert engine_entry("mujoco").integrators[0] == "RK4"
    assert engine_entry("pybullet").integrators == ()
    assert engine_names(checks_model=True) == ("mujoco", "pybullet")
    assert engine_names(checks_model=False) == ("pinocchio",)


def test_build_and_lookup_errors(get_model):
    model = get_model("two_link_vertical")
    plant = engine_entry("pinocchio").build(model, substeps=3)
    assert isinstance(plant, ModelPlant) and plant.integrator == "rk4" and plant.substeps == 3
    assert engine_entry("pinocchio").build(model, integrator="euler").integrator == "euler"
    with pytest.raises(ConfigurationError, match="PyBullet has one integrator of its own"):
        engine_entry("pybullet").build(model, integrator="Euler")
    with pytest.raises(ConfigurationError, match=r"unknown engine 'ode'.*pybullet"):
        check_model(model, "ode")
    with pytest.raises(ConfigurationError, match=r"no model of its own.*mujoco, pybullet"):
        check_model(model, "pinocchio")
    with pytest.raises(ConfigurationError, match="registered already"):
        register_engine("mujoco", MujocoPlant)
    with pytest.raises(ConfigurationError, match="not a Plant class"):
        register_engine("dict", dict)


def test_no_engine_is_imported_until_a_plant_is_built():
    code = """
import sys
from isstrack_pin.cli import build_parser
import isstrack_pin.plants.registry, isstrack_pin.plants.model_check
build_parser()
print(sorted(m for m in ("mujoco", "pybullet") if m in sys.modules))
"""
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"


class ToyEnginePlant(ModelPlant):
    """The library's own dynamics as an "engine" whose mass matrix is (1 + EPS) M(q); it
    counts the periods it is stepped over."""

    steps = 0

    def __init__(self, model, integrator="rk4", substeps=4, check=True):
        super().__init__(model, integrator, substeps)

    def step(self, u, dt, disturbance=None):
        type(self).steps += 1
        super().step(u, dt, disturbance)

    def engine_mass_matrix(self, q):
        return (1.0 + EPS) * self.model.mass_matrix(q)

    def engine_gravity(self, q):
        return self.model.potential_gradient(q)

    def engine_damping(self, q):
        return self.model.damping_matrix(q)


@pytest.fixture
def toy_engine():
    entry = register_engine("toy-engine", ToyEnginePlant, label="Toy", summary="a toy engine")
    try:
        yield entry
    finally:
        unregister_engine("toy-engine")
    assert "toy-engine" not in engine_names()


def test_check_model_runs_on_a_registered_engine(toy_engine, get_model):
    model = get_model("two_link_vertical")
    report = check_model(model, "toy-engine", n_random=3, seed=1)
    assert report.engine == "toy-engine" and report.n_configurations == 4
    # ‖εM‖ / max(‖M‖, ‖(1 + ε)M‖) = ε / (1 + ε) at every configuration
    assert report.errors["mass_matrix"] == pytest.approx(EPS / (1 + EPS), rel=1e-8)
    assert report.errors["gravity"] == 0.0 and report.errors["damping"] == 0.0
    assert "applied_force" not in report.errors


def test_a_registered_engine_is_in_the_cli_and_closes_the_loop(
    toy_engine, tmp_path, capsys, monkeypatch
):
    monkeypatch.setenv("COLUMNS", "1000")  # argparse wraps help at hyphens otherwise
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    text = capsys.readouterr().out
    assert "{pinocchio,mujoco,pybullet,toy-engine}" in text
    assert "toy-engine (a toy engine)" in text
    assert "toy-engine: rk4 (default), dop853, semi-implicit-euler, euler" in text
    with pytest.raises(SystemExit):
        main(["check-model", "--help"])
    assert "{mujoco,pybullet,toy-engine}" in capsys.readouterr().out

    argv = ["check-model", "two_link_vertical", "--engine", "toy-engine", "--json"]
    assert main(argv) == 1  # 1e-6 > the default threshold 1e-8
    assert json.loads(capsys.readouterr().out)["engine"] == "toy-engine"
    assert main([*argv, "--threshold", "1e-5"]) == 0
    capsys.readouterr()

    run = ["run", "two_link_vertical", "--t-end", "0.1", "--control-rate", "1000", "-q"]
    run += ["--no-plots", "--no-html", "--plant-integrator", "euler"]
    ToyEnginePlant.steps = 0
    assert main([*run, "--plant", "toy-engine", "--out", str(tmp_path / "toy")]) == 0
    assert ToyEnginePlant.steps == 100  # 0.1 s at 1 kHz: the toy engine closed the loop
    assert main([*run, "--plant", "pinocchio", "--out", str(tmp_path / "pin")]) == 0
    head_toy, toy = read_csv(tmp_path / "toy" / "trajectory.csv")
    head_pin, pin = read_csv(tmp_path / "pin" / "trajectory.csv")
    assert head_toy == head_pin and toy.shape == (101, len(head_pin))
    np.testing.assert_array_equal(toy, pin)  # the same dynamics and integrator, bit for bit
    summary = json.loads((tmp_path / "toy" / "summary.json").read_text())
    assert summary["plant"] == "toy-engine (euler)"
