"""Sweep designs: grids are cartesian products; random samples are log-uniform over decades,
uniform otherwise, and reproducible."""

from __future__ import annotations

import numpy as np

from isstrack_pin.sweep_design import design_points, grid_points, random_points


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
