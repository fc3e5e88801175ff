"""``isstrack run --control-rate`` and ``isstrack inspect --control-rate`` (issue 10)."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from cli_support import assert_one_line_error

from isstrack_pin import load_robot
from isstrack_pin.cli import main
from isstrack_pin.control.gains import TrackingGains
from isstrack_pin.control.stiffness import max_stable_kappa, min_control_rate


def test_run_with_control_rate_uses_the_sampled_loop(tmp_path):
    out = tmp_path / "run"
    argv = ["run", "two_link_vertical", "--control-rate", "500", "--t-end", "0.4"]
    argv += ["--encoder-counts", "1048576", "--noise", "1e-4", "--delay", "1", "--compensate-delay"]
    argv += ["--torque-limits", "urdf", "--plant-integrator", "semi-implicit-euler"]
    assert main([*argv, "--out", str(out), "--no-html", "--no-plots", "-q"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    with open(out / "trajectory.csv") as f:
        rows = list(csv.DictReader(f))
    assert "u_applied_1" in rows[0] and "q_measured_1" in rows[0]
    # the controller saw quantised, noisy, delayed q: one count is 2π/2²⁰ rad
    q = np.array([[float(r["q_1"]), float(r["q_2"])] for r in rows])
    qm = np.array([[float(r["q_measured_1"]), float(r["q_measured_2"])] for r in rows])
    counts = qm / (2 * np.pi / 2**20)
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-6)
    assert np.abs(qm - q).max() > 1e-5
    assert summary["W_final"] < summary["W_initial"]
    # the summary says how the loop ran
    assert summary["control_rate"] == 500.0 and summary["delay"] == 1
    assert summary["plant"] == "pinocchio (semi-implicit-euler)"
    assert summary["plant_integrator"] == "semi-implicit-euler"
    assert summary["encoder_resolution"] == [2 * np.pi / 2**20] * 2
    assert summary["noise_std"] == [1e-4, 1e-4]
    assert summary["sampled_scheme"] == "exponential"  # the default


def test_run_sampled_scheme_selects_the_step_and_needs_a_control_rate(tmp_path, capsys):
    argv = ["run", "two_link_vertical", "--t-end", "0.2", "--no-html", "--no-plots", "-q"]
    out = tmp_path / "heun"
    rate = ["--control-rate", "200"]
    assert main([*argv, *rate, "--sampled-scheme", "heun", "--out", str(out)]) == 0
    heun = json.loads((out / "summary.json").read_text())
    assert heun["sampled_scheme"] == "heun"
    assert main([*argv, *rate, "--out", str(tmp_path / "exp")]) == 0
    exp = json.loads((tmp_path / "exp" / "summary.json").read_text())
    assert exp["sampled_scheme"] == "exponential"
    assert exp["qe_norm_final"] != heun["qe_norm_final"]  # a different step ran
    capsys.readouterr()
    assert main([*argv, "--sampled-scheme", "heun", "--out", str(tmp_path / "x")]) == 2
    assert "--sampled-scheme need --control-rate" in capsys.readouterr().err


def test_run_rejects_bad_torque_limits(tmp_path, capsys):
    argv = ["run", "two_link_vertical", "--control-rate", "500", "--t-end", "0.1"]
    assert main([*argv, "--torque-limits", "1,x", "--out", str(tmp_path), "-q"]) == 2
    assert "torque-limits" in capsys.readouterr().err


def test_inspect_prints_the_largest_safe_kappa(capsys):
    assert main(["inspect", "panda", "--control-rate", "1000", "--samples", "5", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    expected = max_stable_kappa(load_robot("panda"), 1000.0, seed=0)
    assert info["max_stable_kappa"] == pytest.approx(expected)
    panda = load_robot("panda")
    rate, term = min_control_rate(panda, TrackingGains.create(7, 0.1, 6.0, 10.0, 1.0))
    assert (
        info["min_control_rate_hz"] == pytest.approx(rate) and info["min_control_rate_term"] == term
    )
    assert info["mass_matrix_eigenvalues"]["condition"] >= 1.0
    assert main(["inspect", "panda", "--control-rate", "1000", "--samples", "5"]) == 0
    text = capsys.readouterr().out
    assert "largest safe κ" in text and "1000 Hz" in text and "cond(M)" in text
    assert "(enough): the default (exponential) step is stable for every κ" in text
    assert main(["inspect", "panda", "--control-rate", "20", "--samples", "5"]) == 0
    assert "20 Hz (too slow)" in capsys.readouterr().out


def test_a_runaway_sample_count_is_refused_before_anything_runs(tmp_path, capsys):
    """`--control-rate 1e9` asks for 10¹⁰ samples (weeks of computing): one line naming the
    product and the way past, no output folder; `--max-samples` moves the bound."""
    from cli_support import assert_one_line_error

    out = tmp_path / "o"
    base = ["run", "two_link_vertical", "--no-html", "--no-plots", "-q", "--out", str(out)]
    assert main([*base, "--control-rate", "1e9"]) == 2
    line = assert_one_line_error(capsys.readouterr().err, "run")
    assert "--control-rate × --t-end = 1e+09 Hz × 10 s = 1e+10 control samples" in line
    assert "--max-samples = 1e+07" in line and "raise --max-samples N" in line
    assert "max_samples" not in line and not out.exists()
    # the bound is on round(rate × duration) = 50 samples here: 49 refuses, 50 runs
    short = [*base, "--control-rate", "1000", "--t-end", "0.05"]
    assert main([*short, "--max-samples", "49"]) == 2
    assert "= 50 control samples, more than --max-samples = 49" in capsys.readouterr().err
    assert main([*short, "--max-samples", "50"]) == 0
    assert json.loads((out / "summary.json").read_text())["t_span"] == [0.0, 0.05]


def test_continuous_run_output_grid_is_bounded_too(tmp_path, capsys):
    """`--t-end 1e9` used to end in numpy's 745 GiB MemoryError traceback."""
    from cli_support import assert_one_line_error

    argv = ["run", "two_link_vertical", "--t-end", "1e9", "-q", "--out", str(tmp_path / "o")]
    assert main(argv) == 2
    line = assert_one_line_error(capsys.readouterr().err, "run")
    assert "--sample-rate × --t-end = 100 Hz × 1e+09 s = 1e+11 output samples" in line
    assert main(["paper", "--sample-rate", "1e8", "-q", "--out", str(tmp_path / "p")]) == 2
    assert "2e+09 output samples" in assert_one_line_error(capsys.readouterr().err, "paper")


@pytest.mark.parametrize(
    "option", [["--torque-limits", "5,2"], ["--delay", "1"], ["--encoder-counts", "4096"]]
)
def test_sampled_loop_options_need_a_control_rate(option, tmp_path, capsys):
    """Without --control-rate the continuous loop would ignore them: one error line, exit 2."""
    argv = ["run", "two_link_vertical", "--t-end", "0.1", "--no-html", "--no-plots", "-q"]
    assert main([*argv, *option, "--out", str(tmp_path / "out")]) == 2
    line = assert_one_line_error(capsys.readouterr().err, "run")
    assert option[0] in line and "--control-rate" in line
    assert not (tmp_path / "out").exists()
