"""The ``isstrack`` command line, mostly in-process through ``isstrack_pin.cli.main``."""

from __future__ import annotations

import argparse
import csv
import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from isstrack_pin import __version__
from isstrack_pin.cli import build_parser, main

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
SUBCOMMANDS = ("paper", "run", "figure", "inspect", "view")


def read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    with path.open(newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array(rows[1:], dtype=float)


def assert_one_line_error(err: str, command: str | None = None) -> str:
    """The library-error contract: exactly one stderr line, naming an error, no traceback."""
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "error" in lines[0]
    if command is not None:
        assert lines[0].startswith(f"isstrack {command}: error: ")
    return lines[0]


def assert_argparse_error(excinfo, err: str, fragment: str) -> None:
    """argparse: exit code 2, usage then one ``error:`` line, no traceback."""
    assert excinfo.value.code == 2
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert [ln for ln in lines if "error" in ln] == [lines[-1]]
    assert "error: " in lines[-1] and fragment in lines[-1]


# ---- successful runs (each scenario simulated once per module) -----------------------------
@pytest.fixture(scope="module")
def paper_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("paper")
    assert (
        main(["paper", "--kappa", "5", "--t-end", "2", "--out", str(out), "--no-html", "-q"]) == 0
    )
    return out


@pytest.fixture(scope="module")
def panda_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("panda")
    argv = ["run", "panda", "--t-end", "0.5", "--no-html", "--no-plots", "-q", "--out", str(out)]
    assert main(argv) == 0
    return out


def test_paper_writes_csv_json_png(paper_dir):
    assert sorted(p.name for p in paper_dir.iterdir()) == [
        "summary.json",
        "tracking.png",
        "trajectory.csv",
    ]
    assert (paper_dir / "tracking.png").read_bytes()[:8] == PNG_SIGNATURE
    assert (paper_dir / "tracking.png").stat().st_size > 10_000
    header, body = read_csv(paper_dir / "trajectory.csv")
    assert header[:4] == ["t", "q_1", "q_2", "qd_1"]
    summary = json.loads((paper_dir / "summary.json").read_text())
    # ≥ 100 samples per simulated second, plus one row per jump
    assert body.shape[0] >= 100 * 2.0 + 1 + summary["n_jumps"]
    t = body[:, header.index("t")]
    assert t[0] == 0.0 and t[-1] == pytest.approx(2.0)
    assert np.max(np.diff(t)) <= 0.01 + 1e-9
    assert summary["gains"] == {"alpha": 0.1, "K_p": 6.0, "K_d": 10.0, "kappa": 5.0}
    assert summary["phi_initial"] == 15.0
    assert summary["disturbance"] == [0.0, 0.0]
    assert summary["W_final"] < summary["W_initial"]
    W = body[:, header.index("W")]
    assert W[0] == pytest.approx(summary["W_initial"], rel=1e-15)
    assert np.all(np.diff(W) < 0)


def test_paper_summary_records_the_robot_for_view(paper_dir):
    """``isstrack view`` rebuilds the model from summary.json (robot_source, reparametrize,
    gravity); ``paper`` puts them in result.meta, so they must reach the file."""
    summary = json.loads((paper_dir / "summary.json").read_text())
    assert summary.get("robot_source") == "two_link_vertical"
    assert summary.get("reparametrize") == [[1.0, 0.0], [-1.0, 1.0]]
    assert summary.get("gravity") == 9.8
    assert "two_link_vertical" in summary["robot"]


def test_paper_messages(tmp_path, capsys):
    argv = ["paper", "--t-end", "0.2", "--no-html", "--no-plots", "--out", str(tmp_path)]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "κ = 1" in out and "trajectory.csv" in out and "summary.json" in out
    assert "final ‖q_e‖" in out
    assert main([*argv, "-q"]) == 0
    assert capsys.readouterr().out == ""


def test_paper_with_disturbance(tmp_path):
    argv = ["paper", "--disturbance", "1,1", "--t-end", "1", "--no-html", "--no-plots", "-q"]
    assert main([*argv, "--out", str(tmp_path)]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.json", "trajectory.csv"]
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["disturbance"] == [1.0, 1.0]
    assert summary["gains"]["kappa"] == 1.0
    assert summary["t_span"] == [0.0, 1.0]
    _, body = read_csv(tmp_path / "trajectory.csv")
    assert body.shape[0] >= 101


def test_paper_single_disturbance_value_and_closed_form(tmp_path):
    argv = ["paper", "--disturbance", "-0.5", "--t-end", "0.2", "--model", "closed_form"]
    assert main([*argv, "--no-html", "--no-plots", "-q", "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["disturbance"] == [-0.5, -0.5]


def test_run_panda(panda_dir):
    summary = json.loads((panda_dir / "summary.json").read_text())
    assert summary["gains"] == {"alpha": 0.1, "K_p": 6.0, "K_d": 10.0, "kappa": 5.0}
    assert summary["disturbance"] == [0.0] * 7
    assert "panda" in summary["robot"]
    header, body = read_csv(panda_dir / "trajectory.csv")
    for prefix in ("q", "qd", "p", "p_hat", "u"):
        assert [h for h in header if h.rsplit("_", 1)[0] == prefix and h[-1].isdigit()] == [
            f"{prefix}_{i}" for i in range(1, 8)
        ]
    assert "u_8" not in header
    assert body.shape[0] >= 51
    assert sorted(p.name for p in panda_dir.iterdir()) == ["summary.json", "trajectory.csv"]
    # q(0) = q_d(0) + 0.1 (the default --q0-offset)
    q0 = body[0, [header.index(f"q_{i}") for i in range(1, 8)]]
    qd0 = body[0, [header.index(f"qd_{i}") for i in range(1, 8)]]
    np.testing.assert_allclose(q0 - qd0, 0.1, atol=1e-12)


def test_run_summary_records_the_robot_for_view(panda_dir):
    """What ``isstrack view`` needs to rebuild the 7-DOF Panda (fingers locked)."""
    summary = json.loads((panda_dir / "summary.json").read_text())
    assert summary.get("robot_source") == "panda"
    assert summary.get("locked_joints") == ["panda_finger_joint1", "panda_finger_joint2"]


def test_inspect_kinova_json(capsys):
    assert main(["inspect", "kinova", "--json", "--samples", "50"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["dof"] == 6
    assert len(info["joints"]) == 6
    assert len(info["continuous_joints_converted"]) == 3
    assert info["mass_matrix_eigenvalues"]["samples"] == 50
    assert 0 < info["mass_matrix_eigenvalues"]["min"] < info["mass_matrix_eigenvalues"]["max"]
    assert info["gravity"] == pytest.approx(9.81)


def test_inspect_json_is_strict_json(capsys):
    """``--json`` output must parse with a strict parser: unbounded (continuous) joints have
    infinite limits, and Python's json writes them as the non-standard ``Infinity``."""
    assert main(["inspect", "kinova", "--json", "--samples", "5"]) == 0
    out = capsys.readouterr().out

    def reject(name):
        raise ValueError(f"non-standard JSON constant {name}")

    info = json.loads(out, parse_constant=reject)
    assert info["dof"] == 6


def test_inspect_panda_text(capsys):
    assert main(["inspect", "panda", "--samples", "20"]) == 0
    out = capsys.readouterr().out
    assert "7 DOF" in out
    locked = next(line for line in out.splitlines() if "locked:" in line)
    assert "panda_finger_joint1" in locked and "panda_finger_joint2" in locked
    for i in range(1, 8):
        assert f"panda_joint{i}" in out


def test_figure_1(tmp_path, capsys):
    assert main(["figure", "1", "--out", str(tmp_path), "-q"]) == 0
    assert capsys.readouterr().out == ""
    png = tmp_path / "figure1.png"
    assert png.read_bytes()[:8] == PNG_SIGNATURE
    assert main(["figure", "1", "--out", str(tmp_path)]) == 0
    assert "0.7294" in capsys.readouterr().out


def test_figure_5_short(tmp_path):
    argv = ["figure", "5", "--kappas", "1,5", "--t-end", "0.3", "--out", str(tmp_path), "-q"]
    assert main(argv) == 0
    assert (tmp_path / "figure5.png").read_bytes()[:8] == PNG_SIGNATURE


# ---- bad inputs: exit code 2, one line on stderr --------------------------------------------
@pytest.mark.parametrize("command", ["inspect", "run"])
def test_unknown_robot(command, capsys):
    assert main([command, "not_a_robot_xyz"]) == 2
    line = assert_one_line_error(capsys.readouterr().err, command)
    assert "not_a_robot_xyz" in line


@pytest.mark.parametrize("command", ["inspect", "run"])
def test_missing_urdf(command, tmp_path, capsys):
    missing = tmp_path / "nowhere" / "arm.urdf"
    assert main([command, str(missing)]) == 2
    line = assert_one_line_error(capsys.readouterr().err, command)
    assert "not found" in line and "arm.urdf" in line


@pytest.mark.parametrize("command", ["inspect", "run"])
def test_malformed_urdf(command, tmp_path, capsys):
    bad = tmp_path / "bad.urdf"
    bad.write_text('<robot name="x"><link name="a">\n<joint name="j" type="revolute">\n</robot')
    assert main([command, str(bad)]) == 2
    line = assert_one_line_error(capsys.readouterr().err, command)
    assert "malformed" in line.lower() or "urdf" in line.lower()


@pytest.mark.parametrize(
    "argv, fragment",
    [
        (["paper", "--kappa", "-1"], "--kappa"),
        (["paper", "--kappa", "abc"], "--kappa"),
        (["paper", "--kappa", "0"], "--kappa"),
        (["paper", "--t-end", "nan"], "--t-end"),
        (["paper", "--disturbance", "1,x"], "--disturbance"),
        (["run", "panda", "--alpha", "-0.1"], "--alpha"),
        (["figure", "2"], "invalid choice"),
        (["paper", "--model", "mujoco"], "invalid choice"),
        (["frobnicate"], "invalid choice"),
        ([], "required"),
    ],
)
def test_argparse_errors(argv, fragment, capsys):
    with pytest.raises(SystemExit) as excinfo:
        main(argv)
    assert_argparse_error(excinfo, capsys.readouterr().err, fragment)


@pytest.mark.parametrize(
    "extra, fragment",
    [
        (["--gravity", "nan"], "gravity"),
        (["--amplitude", "nan"], "amplitude"),
        (["--noise", "-1"], "--noise"),
        (["--locked-joint", "nope"], "nope"),
        (["--locked-joint", "joint1", "--locked-joint", "joint2"], "no movable joint"),
    ],
)
def test_run_library_errors(extra, fragment, tmp_path, capsys):
    out = tmp_path / "never"
    argv = ["run", "two_link_vertical", *extra, "-q", "--no-html", "--no-plots", "--out", str(out)]
    assert main(argv) == 2
    assert fragment in assert_one_line_error(capsys.readouterr().err, "run")
    assert not out.exists()


def test_paper_disturbance_of_wrong_length(tmp_path, capsys):
    out = tmp_path / "never"
    argv = ["paper", "--disturbance", "1,2,3", "--no-html", "--no-plots", "-q", "--out", str(out)]
    assert main(argv) == 2
    line = assert_one_line_error(capsys.readouterr().err, "paper")
    assert "--disturbance" in line and "3" in line
    assert not out.exists()


def test_run_center_of_wrong_length(tmp_path, capsys):
    argv = [
        "run",
        "panda",
        "--center",
        "0,0",
        "-q",
        "--no-html",
        "--no-plots",
        "--out",
        str(tmp_path),
    ]
    assert main(argv) == 2
    assert "--center" in assert_one_line_error(capsys.readouterr().err, "run")


def test_inspect_bad_samples(capsys):
    assert main(["inspect", "two_link_vertical", "--samples", "0"]) == 2
    assert "--samples" in assert_one_line_error(capsys.readouterr().err, "inspect")


def test_view_empty_folder(tmp_path, capsys):
    assert main(["view", str(tmp_path)]) == 2
    line = assert_one_line_error(capsys.readouterr().err, "view")
    assert "summary.json" in line


def test_view_folder_with_broken_summary(tmp_path, capsys):
    (tmp_path / "summary.json").write_text("{not json")
    (tmp_path / "trajectory.csv").write_text("t\n0\n")
    assert main(["view", str(tmp_path)]) == 2
    assert "JSON" in assert_one_line_error(capsys.readouterr().err, "view")


# ---- help ----------------------------------------------------------------------------------
def subparser(name: str) -> argparse.ArgumentParser:
    parser = build_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return sub.choices[name]


@pytest.mark.parametrize("name", SUBCOMMANDS)
def test_help_documents_every_option(name, capsys):
    with pytest.raises(SystemExit) as excinfo:
        main([name, "--help"])
    assert excinfo.value.code == 0
    text = capsys.readouterr().out
    assert text.startswith(f"usage: isstrack {name}")
    actions = subparser(name)._actions
    assert len(actions) >= 3
    for action in actions:
        assert action.help and action.help != argparse.SUPPRESS and action.help.strip(), action.dest
        if action.option_strings:
            for opt in action.option_strings:
                assert opt in text, f"{opt} missing from `isstrack {name} --help`"
        else:
            shown = action.metavar or action.dest
            if action.choices and not action.metavar:
                shown = "{" + ",".join(map(str, action.choices)) + "}"
            assert shown in text, f"{shown} missing from `isstrack {name} --help`"


def test_top_level_help_and_version(capsys):
    with pytest.raises(SystemExit) as excinfo:
        main(["--help"])
    assert excinfo.value.code == 0
    text = capsys.readouterr().out
    for name in SUBCOMMANDS:
        assert name in text
    with pytest.raises(SystemExit) as excinfo:
        main(["--version"])
    assert excinfo.value.code == 0
    assert capsys.readouterr().out.strip() == f"isstrack {__version__}"


def test_defaults_match_the_paper():
    args = build_parser().parse_args(["paper"])
    assert (args.kappa, args.alpha, args.kp, args.kd) == (1.0, 0.1, 6.0, 10.0)
    assert args.t_end == 20.0 and args.rtol == 1e-6 and args.sample_rate == 100.0
    assert args.disturbance is None and args.model == "urdf"
    run = build_parser().parse_args(["run", "ur5", "--disturbance", "1,-2.5", "-q"])
    assert run.kappa == 5.0 and run.disturbance == [1.0, -2.5] and run.quiet
    assert math.isclose(run.t_end, 10.0)


# ---- the installed console script ------------------------------------------------------------
@pytest.fixture(scope="module")
def console_script() -> str:
    exe = shutil.which("isstrack", path=str(Path(sys.executable).parent))
    assert exe is not None, f"no isstrack script next to {sys.executable}"
    return exe


def test_console_script(console_script):
    res = subprocess.run([console_script, "--version"], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == f"isstrack {__version__}"
    res = subprocess.run(
        [console_script, "inspect", "two_link_vertical", "--samples", "20"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 0, res.stderr
    assert "2 DOF" in res.stdout and "joint1" in res.stdout and "joint2" in res.stdout
    assert "total mass 6.000 kg" in res.stdout


def test_console_script_view_error_is_one_line(console_script, tmp_path):
    """Out of pytest's warning capture: the error must still be the only stderr line
    (importing meshcat for `view` must not print DeprecationWarnings first)."""
    res = subprocess.run(
        [console_script, "view", str(tmp_path)], capture_output=True, text=True, timeout=120
    )
    assert res.returncode == 2
    assert_one_line_error(res.stderr, "view")


@pytest.mark.parametrize(
    "argv",
    [["paper", "--kappa", "-1"], ["bogus"], ["run"], ["paper", "--disturbance", "a,b"]],
)
def test_argument_errors_are_one_line(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "error:" in err[0] and "--help" in err[0]


def test_view_replays_a_saved_run_on_localhost(tmp_path, capsys):
    """`view` rebuilds the model from summary.json, serves it on 127.0.0.1 and exits."""
    out = tmp_path / "run"
    assert (
        main(["paper", "--t-end", "0.5", "--no-html", "--no-plots", "-q", "--out", str(out)]) == 0
    )
    capsys.readouterr()
    assert main(["view", str(out), "--seconds", "0.5"]) == 0
    printed = capsys.readouterr().out
    assert "http://127.0.0.1:" in printed


def test_view_finds_a_urdf_run_from_another_directory(tmp_path, monkeypatch, capsys):
    """`run` on a relative URDF path records the absolute path, so `view` works elsewhere."""
    from isstrack_pin.models.robots import packaged_urdf_dir

    work = tmp_path / "work"
    work.mkdir()
    (work / "arm.urdf").write_text((packaged_urdf_dir() / "two_link_vertical.urdf").read_text())
    monkeypatch.chdir(work)
    argv = ["run", "arm.urdf", "--t-end", "0.2", "--no-html", "--no-plots", "-q", "--out", "res"]
    assert main(argv) == 0
    summary = json.loads((work / "res" / "summary.json").read_text())
    assert summary["robot_source"] == str((work / "arm.urdf").resolve())
    monkeypatch.chdir(tmp_path)
    capsys.readouterr()
    assert main(["view", str(work / "res"), "--seconds", "0.2"]) == 0
    assert "http://127.0.0.1:" in capsys.readouterr().out


@pytest.mark.parametrize("command", [["paper"], ["run", "ur5"]])
def test_live_streams_while_running_then_replays(command, tmp_path, capsys, monkeypatch):
    """--live: a viewer on 127.0.0.1 receives the poses during the run, then the replay."""
    from isstrack_pin.visualization import LiveViewer

    drawn = []
    original = LiveViewer.update

    def spy(self, t, q, q_d=None, *, jump=False):
        drawn.append(t)
        return original(self, t, q, q_d, jump=jump)

    monkeypatch.setattr(LiveViewer, "update", spy)
    argv = [*command, "--t-end", "0.5", "--no-html", "--no-plots", "--out", str(tmp_path)]
    assert main([*argv, "--live", "--live-seconds", "0.1"]) == 0
    out = capsys.readouterr().out
    assert "meshcat (live): http://127.0.0.1:" in out and "replaying in" in out
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert len(drawn) >= 50 and drawn == sorted(drawn)  # streamed during the run, in order
    assert drawn[-1] == pytest.approx(0.5)
    assert summary["n_jumps"] >= 0


def test_saved_run_reloads_with_its_joint_names(tmp_path):
    from isstrack_pin.result import SimulationResult

    assert (
        main(
            [
                "run",
                "ur5",
                "--t-end",
                "0.1",
                "--no-html",
                "--no-plots",
                "-q",
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )
    summary = json.loads((tmp_path / "summary.json").read_text())
    back = SimulationResult.from_csv(tmp_path / "trajectory.csv", meta=summary)
    assert back.joint_names[0] == "shoulder_pan_joint" and len(back.joint_names) == 6
