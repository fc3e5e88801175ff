"""The public face: ``import isstrack_pin`` gives what a user reaches for, resolved on first
use (so the import itself stays light), and names that moved still resolve with a warning."""

from __future__ import annotations

import importlib
import subprocess
import sys
import warnings

import pytest

import isstrack_pin
from isstrack_pin import exceptions


def test_all_lists_exactly_the_public_names():
    assert len(isstrack_pin.__all__) == len(set(isstrack_pin.__all__))
    expected = {"IsstrackError", "IsstrackWarning", "__version__", *isstrack_pin._PUBLIC}
    assert set(isstrack_pin.__all__) == expected
    assert dir(isstrack_pin) == sorted(expected)


@pytest.mark.parametrize("name", sorted(isstrack_pin._PUBLIC))
def test_each_public_name_is_the_object_of_its_home_module(name):
    home = importlib.import_module(f"isstrack_pin.{isstrack_pin._PUBLIC[name]}")
    assert getattr(isstrack_pin, name) is getattr(home, name)


def test_the_names_the_issue_asks_for_are_public():
    wanted = {
        "load_robot", "ISSTrackingController", "TrackingGains", "PaperTrajectory",
        "SinusoidTrajectory", "simulate", "simulate_sampled", "ModelPlant", "MujocoPlant",
        "PyBulletPlant", "paper_model", "run_paper", "run_comparison", "check_model",
        "momentum_geometry", "IsstrackError", "IsstrackWarning",
    }  # fmt: skip
    assert wanted <= set(isstrack_pin.__all__)
    assert isstrack_pin.IsstrackError is exceptions.IsstrackError


def test_the_import_is_light_and_engines_load_only_when_a_plant_is_built():
    code = (
        "import sys, isstrack_pin\n"
        "heavy = ('pinocchio', 'scipy', 'numba', 'mujoco', 'pybullet', 'matplotlib')\n"
        "print(sorted(m for m in heavy if m in sys.modules))\n"
        "isstrack_pin.MujocoPlant, isstrack_pin.PyBulletPlant\n"
        "print(sorted(m for m in ('mujoco', 'pybullet') if m in sys.modules))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout.split("\n")
    assert out[0] == "[]"
    assert out[1] == "[]"


@pytest.mark.parametrize("name", sorted(isstrack_pin._MOVED))
def test_a_moved_name_still_resolves_with_a_deprecation_warning(name):
    home = importlib.import_module(f"isstrack_pin.{isstrack_pin._MOVED[name]}")
    with pytest.warns(DeprecationWarning, match=f"isstrack_pin.{isstrack_pin._MOVED[name]}"):
        value = getattr(isstrack_pin, name)
    assert value is getattr(home, name)


def test_every_error_and_warning_class_lives_in_exceptions():
    for name in isstrack_pin._MOVED:
        if name.endswith(("Error", "Warning", "Interrupted")):
            assert getattr(exceptions, name).__module__ == "isstrack_pin.exceptions"


def test_an_unknown_name_is_an_attribute_error():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(AttributeError, match="no attribute 'simulate_everything'"):
            isstrack_pin.simulate_everything  # noqa: B018


def test_the_layers_are_attributes_after_a_bare_import():
    code = "import isstrack_pin\nprint(isstrack_pin.plots.__name__, isstrack_pin.models.PAPER_P)"
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    assert out.split()[0] == "isstrack_pin.plots"
