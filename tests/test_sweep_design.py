"""Sweep designs: grids are cartesian products; random samples are log-uniform over decades,
uniform otherwise, and reproducible."""

from __future__ import annotations

import numpy as np

from isstrack_pin.studies.sweeps.design import design_points, grid_points, random_points


def test_grid_is_the_cartesian_product():
    pts = grid_points({"kappa": [1, 2], "kp": [3, 4, 5]})
    expected = [{"kappa": a, "kp": b} for a in (1.0, 2.0) for b in (3.0, 4.0, 5.0)]
    assert pts == expected
    full = design_points({"kappa": 9, "alpha": 0.1, "kp": 6, "kd": 10}, grid={"kd": [1, 2]})
    assert full == [
        {"kappa": 9.0, "alpha": 0.1, "kp": 6.0, "kd": 1.0},
        {"kappa": 9.0, "alpha": 0.1, "kp": 6.0, "kd": 2.0},
    ]


def test_random_design_log_uniform_over_decades_uniform_otherwise():
    pts = random_points(4000, {"kp": (0.1, 100.0), "alpha": (0.2, 0.5)}, seed=3)
    kp = np.array([p["kp"] for p in pts])
    alpha = np.array([p["alpha"] for p in pts])
    assert kp.min() >= 0.1 and kp.max() <= 100.0
    assert alpha.min() >= 0.2 and alpha.max() <= 0.5
    # log-uniform: log10(kp) uniform on [-1, 2] (mean 0.5, var 9/12); a quarter below 10^-0.25
    logs = np.log10(kp)
    assert abs(logs.mean() - 0.5) < 0.05 and abs(logs.var() - 0.75) < 0.05
    assert abs(np.mean(kp < 10**-0.25) - 0.25) < 0.03
    # uniform: mean 0.35, var 0.09/12
    assert abs(alpha.mean() - 0.35) < 0.005 and abs(alpha.var() - 0.0075) < 0.0005
    # deterministic, and a larger N with the same seed extends the same sample
    again = random_points(10, {"kp": (0.1, 100.0), "alpha": (0.2, 0.5)}, seed=3)
    assert again == pts[:10]
    assert random_points(10, {"kp": (0.1, 100.0), "alpha": (0.2, 0.5)}, seed=4) != again


def test_a_controller_grid_multiplies_and_only_a_named_controller_is_a_column():
    base = {"kappa": 1, "alpha": 0.1, "kp": 6, "kd": 10}
    pts = design_points(base, grid={"controller": ["iss", "oracle-velocity"], "kd": [1, 2]})
    assert [(p["controller"], p["kd"]) for p in pts] == [
        ("iss", 1.0), ("iss", 2.0), ("oracle-velocity", 1.0), ("oracle-velocity", 2.0)
    ]  # fmt: skip
    assert all("controller" not in p for p in design_points(base, grid={"kd": [1, 2]}))
    fixed = design_points(dict(base, controller="finite-time-18"), grid={"kd": [1]})
    assert fixed == [{"controller": "finite-time-18", "kappa": 1.0, "alpha": 0.1, "kp": 6.0,
                      "kd": 1.0}]  # fmt: skip
    assert grid_points({"controller": "iss"}) == [{"controller": "iss"}]  # one name, not letters
