"""The ``isstrack`` command line, mostly in-process through ``isstrack_pin.cli.main``."""

from __future__ import annotations

import argparse
import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from cli_support import assert_one_line_error, read_csv

import isstrack_pin.studies.paper  # noqa: F401  (bound to the real simulate before any test patches it)
from isstrack_pin import __version__
from isstrack_pin.cli import build_parser, main

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
SUBCOMMANDS = ("paper", "run", "figure", "inspect", "view")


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
    size = (tmp_path / "trajectory.csv").stat().st_size
    assert f"trajectory.csv ({size / 1e3:.1f} kB)" in out  # each file's size is printed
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


def test_damping_option_replaces_the_urdf_damping(capsys):
    assert main(["inspect", "panda", "--json", "--samples", "5", "--damping", "0.25"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert [j["damping"] for j in info["joints"]] == [0.25] * 7
    per_joint = ",".join(str(0.1 * (i + 1)) for i in range(7))
    assert main(["inspect", "panda", "--json", "--samples", "5", "--damping", per_joint]) == 0
    info = json.loads(capsys.readouterr().out)
    assert [j["damping"] for j in info["joints"]] == pytest.approx(
        [0.1 * (i + 1) for i in range(7)]
    )
    assert main(["inspect", "panda", "--samples", "5", "--damping", "1,2"]) == 2
    assert "damping" in capsys.readouterr().err


def test_inspect_names_a_damping_too_stiff_for_the_rate(capsys):
    argv = ["inspect", "panda", "--samples", "5", "--damping", "40", "--control-rate", "1000"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "largest safe κ ≈ 0 " in out and "the joint damping alone needs more than" in out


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
    from isstrack_pin.simulation.result import SimulationResult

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


# ---- issue 7: Ctrl-C ---------------------------------------------------------------------------
def fake_interrupted_simulate(t_stop: float = 0.2):
    """A ``simulate`` that runs the real one up to ``t_stop`` and then raises
    SimulationInterrupted with that run as ``partial`` (what simulate does on Ctrl-C)."""
    from isstrack_pin.exceptions import SimulationInterrupted
    from isstrack_pin.simulation import continuous as sim

    real = sim.simulate

    def fake(controller, **kwargs):
        kwargs["t_span"] = (kwargs.get("t_span", (0.0, 1.0))[0], t_stop)
        kwargs["progress"] = False
        partial = real(controller, **kwargs)
        partial.meta["partial"] = True
        raise SimulationInterrupted("interrupted", partial=partial)

    return fake


def test_ctrl_c_in_run_saves_the_partial_run_and_exits_130(tmp_path, capsys, monkeypatch):
    from isstrack_pin.simulation import continuous as sim

    monkeypatch.setattr(sim, "simulate", fake_interrupted_simulate(0.2))
    out = tmp_path / "run"
    argv = ["run", "two_link_vertical", "--t-end", "5", "--no-html", "--no-plots", "-q"]
    assert main([*argv, "--out", str(out)]) == 130
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert err.strip().splitlines() == [
        f"isstrack run: interrupted; the partial run is in {out} (summary.json: partial = true)"
    ]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["partial"] is True and summary["robot_source"] == "two_link_vertical"
    header, body = read_csv(out / "trajectory.csv")
    assert body[-1, header.index("t")] == pytest.approx(0.2)


def test_ctrl_c_in_paper_saves_the_partial_run(tmp_path, capsys, monkeypatch):
    import isstrack_pin.studies.paper as paper

    monkeypatch.setattr(paper, "simulate", fake_interrupted_simulate(0.1))
    argv = ["paper", "--no-html", "--no-plots", "-q", "--out", str(tmp_path)]
    assert main(argv) == 130
    assert "isstrack paper: interrupted" in assert_single_line(capsys.readouterr().err)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["partial"] is True and summary["reparametrize"] == [[1.0, 0.0], [-1.0, 1.0]]
    assert summary["gains"]["kappa"] == 1.0 and "two_link_vertical" in summary["robot"]


@pytest.mark.parametrize(
    "argv",
    [
        ["run", "two_link_vertical", "--t-end", "5"],
        ["run", "two_link_vertical", "--t-end", "5", "--control-rate", "200"],
        ["paper", "--t-end", "5"],
    ],
    ids=["run", "run-sampled", "paper"],
)
def test_partial_summary_records_where_the_run_stopped(argv, tmp_path, capsys, monkeypatch):
    """A real Ctrl-C inside the simulators (from the per-sample callback at t ≥ 0.3 s): the
    summary's t_span ends at the last sample written, not at the requested 5 s."""
    import contextlib

    import isstrack_pin.cli.simulate_commands as commands

    @contextlib.contextmanager
    def interrupting_stream(args, model, trajectory, **options):  # frame= for task paths
        def stream(t, q, jumped):
            if t >= 0.3:
                raise KeyboardInterrupt

        yield stream

    monkeypatch.setattr(commands, "live_stream", interrupting_stream)
    out = tmp_path / "o"
    assert main([*argv, "--no-html", "--no-plots", "-q", "--out", str(out)]) == 130
    assert "interrupted; the partial run is in" in assert_single_line(capsys.readouterr().err)
    summary = json.loads((out / "summary.json").read_text())
    header, body = read_csv(out / "trajectory.csv")
    t_last = body[-1, header.index("t")]
    assert summary["partial"] is True and 0.29 < t_last < 0.35
    assert summary["t_span"] == [0.0, pytest.approx(t_last, abs=1e-12)]


def test_ctrl_c_before_any_sample_saves_nothing(tmp_path, capsys, monkeypatch):
    from types import SimpleNamespace

    from isstrack_pin.exceptions import SimulationInterrupted
    from isstrack_pin.simulation import continuous as sim

    def interrupted(*args, **kwargs):
        empty = SimpleNamespace(t=np.zeros(0), meta={"partial": True})
        raise SimulationInterrupted("interrupted", partial=empty)

    monkeypatch.setattr(sim, "simulate", interrupted)
    out = tmp_path / "o"
    assert main(["run", "two_link_vertical", "-q", "--no-html", "--out", str(out)]) == 130
    assert assert_single_line(capsys.readouterr().err) == "isstrack run: interrupted"
    assert not out.exists()


def assert_single_line(err: str) -> str:
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


@pytest.mark.parametrize("where", ["simulate", "run_paper", "numba"])
def test_bare_keyboard_interrupt_is_one_line_and_130(where, tmp_path, capsys, monkeypatch):
    """Ctrl-C outside simulate's own handling (or before it gives a partial run), also when a
    C extension reports it as a SystemError (numba's dispatcher, seen while kernels load)."""
    import isstrack_pin.studies.paper as paper
    from isstrack_pin.exceptions import SimulationInterrupted

    def interrupt(*args, **kwargs):
        if where == "simulate":
            raise SimulationInterrupted("interrupted", partial=None)
        if where == "numba":
            try:
                raise KeyboardInterrupt
            except KeyboardInterrupt as exc:
                raise SystemError("returned a result with an exception set") from exc
        raise KeyboardInterrupt

    monkeypatch.setattr(paper, "run_paper" if where == "numba" else where, interrupt)
    argv = ["figure", "5", "--t-end", "0.1", "--out", str(tmp_path), "-q"]
    assert main(argv) == 130
    assert assert_single_line(capsys.readouterr().err) == "isstrack figure: interrupted"
    assert not (tmp_path / "figure5.png").exists()


def test_sigint_stops_a_real_run_with_130_and_no_traceback(console_script, tmp_path):
    import os
    import signal
    import time

    env = dict(os.environ, PYTHONUNBUFFERED="1")
    argv = [console_script, "run", "two_link_vertical", "--t-end", "10000", "--no-html"]
    proc = subprocess.Popen(
        [*argv, "--no-plots", "--out", str(tmp_path / "out")],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        line = proc.stdout.readline()  # "simulating ...": the simulation has started
        assert line.startswith("simulating"), line
        time.sleep(1.0)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err
    assert "Exception ignored" not in err  # a Ctrl-C swallowed inside numba's callbacks
    last = err.strip().splitlines()[-1]
    assert last.startswith("isstrack run: interrupted")
    if "partial run is in" in last:  # samples existed when the Ctrl-C came: they are kept
        summary = json.loads((tmp_path / "out" / "summary.json").read_text())
        assert summary["partial"] is True and (tmp_path / "out" / "trajectory.csv").exists()


def test_an_error_after_a_ctrl_c_swallowed_by_numba_is_the_interrupt(tmp_path, monkeypatch, capsys):
    """numba fails with "no compiled object yet" after its callback swallowed the
    KeyboardInterrupt: the command still ends as interrupted (130, one line)."""
    import ctypes

    from isstrack_pin.simulation import continuous as simulation

    def raise_interrupt():
        raise KeyboardInterrupt

    def compile_cut_short(*args, **kwargs):
        ctypes.CFUNCTYPE(ctypes.c_int)(raise_interrupt)()  # swallowed, as in numba's hooks
        raise RuntimeError("no compiled object yet for <Library 'law_kernel'>")

    monkeypatch.setattr(simulation, "simulate", compile_cut_short)
    argv = ["run", "two_link_vertical", "-q", "--no-html", "--no-plots", "--out", str(tmp_path)]
    assert main(argv) == 130
    err = capsys.readouterr().err
    assert err.strip().splitlines() == ["isstrack run: interrupted"], err


# ---- issue 7: warnings as one line ---------------------------------------------------------
def test_trajectory_limit_warning_is_one_clean_line(tmp_path, capsys):
    argv = ["run", "two_link_vertical", "--center", "3.1,3.1", "--t-end", "0.3", "-q"]
    assert main([*argv, "--no-html", "--no-plots", "--out", str(tmp_path)]) == 0
    err = capsys.readouterr().err
    assert err.strip().splitlines() == [
        "isstrack: warning: the reference leaves the position limits of joint 'joint1' "
        "at t = 0.089 s"
    ]


class _ThirdPartyWarning(UserWarning):
    """A warning class neither the library nor Python defines (like MJCF's or a parser's)."""


@pytest.mark.parametrize("category", [UserWarning, _ThirdPartyWarning])
def test_any_user_warning_is_one_clean_line(category, capsys, monkeypatch):
    """Not only the library's IsstrackWarning: any UserWarning raised while a command runs
    prints as one `isstrack: warning:` line, without a file path or source line."""
    import warnings

    import isstrack_pin.models as models

    real = models.load_robot

    def noisy(*args, **kwargs):
        warnings.warn("a parser says:\n  something   odd", category, stacklevel=2)
        return real(*args, **kwargs)

    monkeypatch.setattr(models, "load_robot", noisy)
    assert main(["inspect", "two_link_vertical", "--samples", "3"]) == 0
    assert capsys.readouterr().err.splitlines() == [
        "isstrack: warning: a parser says: something odd"
    ]


def test_a_parser_warning_while_building_the_animation_is_said_once(tmp_path, capsys, monkeypatch):
    """A plain UserWarning from the visual model (a mesh parser's, say) is announced by the
    check before simulating and not repeated by the export after it."""
    import warnings

    import isstrack_pin.visualization.visual_model as visual_model

    real = visual_model.build_visual_model

    def noisy(robot):
        warnings.warn("mesh parser: odd normals", UserWarning, stacklevel=2)
        return real(robot)

    monkeypatch.setattr(visual_model, "build_visual_model", noisy)
    argv = ["run", "two_link_vertical", "--t-end", "0.1", "--no-plots", "-q"]
    assert main([*argv, "--out", str(tmp_path)]) == 0
    assert capsys.readouterr().err.splitlines() == [
        "isstrack: warning: mesh parser: odd normals; --no-html skips the animation"
    ]
    assert (tmp_path / "animation.html").is_file()


# ---- issue 7: checks before the work ------------------------------------------------------------
@pytest.fixture
def no_simulation(monkeypatch):
    """Fail the test if a simulation starts."""
    import isstrack_pin.studies.paper as paper
    from isstrack_pin.simulation import continuous as sim

    def forbidden(*args, **kwargs):
        raise AssertionError("simulated although the arguments were bad")

    monkeypatch.setattr(sim, "simulate", forbidden)
    monkeypatch.setattr(paper, "simulate", forbidden)
    monkeypatch.setattr(paper, "run_paper", forbidden)


@pytest.mark.parametrize("command", [["run", "two_link_vertical"], ["paper"], ["figure", "5"]])
@pytest.mark.parametrize("where", ["existing_file", "/proc/x", "file_parent"])
def test_bad_out_fails_before_simulating(command, where, tmp_path, capsys, no_simulation):
    (tmp_path / "existing_file").write_text("x")
    out = {
        "existing_file": tmp_path / "existing_file",
        "/proc/x": Path("/proc/x"),
        "file_parent": tmp_path / "existing_file" / "sub",
    }[where]
    assert main([*command, "-q", "--out", str(out)]) == 2
    line = assert_one_line_error(capsys.readouterr().err, command[0])
    assert "--out" in line and str(out) in line


def test_out_check_leaves_nothing_behind(tmp_path, monkeypatch):
    from isstrack_pin.exceptions import SimulationError
    from isstrack_pin.simulation import continuous as sim

    def fail(*args, **kwargs):
        raise SimulationError("solver failed")

    monkeypatch.setattr(sim, "simulate", fail)
    out = tmp_path / "a" / "b"
    assert main(["run", "two_link_vertical", "-q", "--no-html", "--out", str(out)]) == 2
    assert not (tmp_path / "a").exists()


MISSING_MESH_URDF = """<?xml version="1.0"?><robot name="meshy">
<link name="base"/>
<link name="a"><visual><geometry><mesh filename="package://meshy_pkg/meshes/tri.stl"/></geometry>
</visual><inertial><origin xyz="0.5 0 0"/><mass value="1"/>
<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
<joint name="j1" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 1 0"/>
<limit lower="-3" upper="3" effort="10" velocity="10"/></joint>
</robot>"""

TRIANGLE_STL = "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 0.1 0 0\n" + (
    "vertex 0 0.1 0\nendloop\nendfacet\nendsolid t\n"
)


def test_missing_meshes_are_reported_before_simulating(tmp_path, capsys, monkeypatch):
    from isstrack_pin import IsstrackError
    from isstrack_pin.simulation import continuous as sim

    urdf = tmp_path / "meshy.urdf"
    urdf.write_text(MISSING_MESH_URDF)
    seen = []

    def stop(*args, **kwargs):
        seen.append(capsys.readouterr().err)  # what was printed before simulating
        raise IsstrackError("stop here")

    monkeypatch.setattr(sim, "simulate", stop)
    assert main(["run", str(urdf), "-q", "--no-plots", "--out", str(tmp_path / "o")]) == 2
    (before,) = seen
    (line,) = before.strip().splitlines()
    assert line.startswith("isstrack: warning: the visual meshes of")
    assert "--package-dir DIR" in line and "--no-html" in line and "package_dirs" not in line
    # --package-dir finds them: no warning; --no-html: no check at all
    pkg = tmp_path / "pkgs" / "meshy_pkg" / "meshes"
    pkg.mkdir(parents=True)
    (pkg / "tri.stl").write_text(TRIANGLE_STL)
    capsys.readouterr()
    seen.clear()
    argv = ["run", str(urdf), "-q", "--package-dir", str(tmp_path / "pkgs")]
    assert main([*argv, "--out", str(tmp_path / "o")]) == 2
    assert seen == [""]
    capsys.readouterr()
    seen.clear()
    assert main(["run", str(urdf), "-q", "--no-html", "--out", str(tmp_path / "o")]) == 2
    assert seen == [""]


def test_package_dir_must_be_a_folder(tmp_path, capsys):
    argv = ["inspect", "two_link_vertical", "--package-dir", str(tmp_path / "nope")]
    assert main(argv) == 2
    assert "is not a directory" in assert_one_line_error(capsys.readouterr().err, "inspect")


def test_run_with_missing_meshes_still_succeeds(tmp_path, capsys):
    """The data are written whatever happens to the animation; no traceback, exit 0."""
    urdf = tmp_path / "meshy.urdf"
    urdf.write_text(MISSING_MESH_URDF)
    out = tmp_path / "o"
    assert main(["run", str(urdf), "--t-end", "0.2", "-q", "--no-plots", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "Traceback" not in err
    # said once: before simulating, not again when the animation is written
    (line,) = err.strip().splitlines()
    assert line.startswith("isstrack: warning: the visual meshes of") and "--no-html" in line
    assert (out / "trajectory.csv").is_file() and (out / "summary.json").is_file()
    assert (out / "animation.html").is_file()


def test_paper_closed_form_writes_its_animation(tmp_path, capsys):
    """`--model closed_form` displays the equivalent URDF arm instead of failing at the HTML."""
    argv = ["paper", "--model", "closed_form", "--t-end", "0.2", "--no-plots", "-q"]
    assert main([*argv, "--out", str(tmp_path)]) == 0
    assert capsys.readouterr().err == ""
    html = (tmp_path / "animation.html").read_text()
    assert "<html" in html.lower() and len(html) > 10_000
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert "PaperArm" in summary["robot"]


# ---- issue 7: third-party URDFs ---------------------------------------------------------------
def small_urdf(tmp_path: Path, tip: str, name: str = "arm.urdf") -> Path:
    """A 2-link arm (joints j1, j2) with ``tip`` (links and joints) hanging off link b."""
    inertial = (
        '<inertial><origin xyz="0.5 0 0"/><mass value="1"/>'
        '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>'
    )
    limit = '<limit lower="-3" upper="3" effort="10" velocity="10"/>'
    body = (
        f'<link name="base"/><link name="a">{inertial}</link><link name="b">{inertial}</link>'
        '<joint name="j1" type="revolute"><parent link="base"/><child link="a"/>'
        f'<axis xyz="0 1 0"/>{limit}</joint>'
        '<joint name="j2" type="revolute"><parent link="a"/><child link="b"/>'
        f'<origin xyz="1 0 0"/><axis xyz="0 1 0"/>{limit}</joint>'
    )
    path = tmp_path / name
    path.write_text(f'<?xml version="1.0"?><robot name="arm">{body}{tip}</robot>')
    return path


def _tip(ixx: str = "0.01", mass: str = "1") -> str:
    """A third link c on joint j3 below b, with the given ixx and mass."""
    return (
        f'<link name="c"><inertial><mass value="{mass}"/><inertia ixx="{ixx}" ixy="0" '
        'ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>'
        '<joint name="j3" type="revolute"><parent link="b"/><child link="c"/>'
        '<axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="10" velocity="10"/></joint>'
    )


def test_impossible_inertia_is_one_error_line_and_the_option_loads_it(tmp_path, capsys):
    urdf = small_urdf(tmp_path, _tip(ixx="0.3"))
    assert main(["inspect", str(urdf), "--json", "--samples", "5"]) == 2
    line = assert_one_line_error(capsys.readouterr().err, "inspect")
    assert "link 'c'" in line and "triangle inequality" in line and "0.1 + 0.1 < 0.3" in line
    assert "pass --no-inertial-check" in line and "check_inertials" not in line
    argv = ["inspect", str(urdf), "--json", "--samples", "5", "--no-inertial-check"]
    assert main(argv) == 0
    assert json.loads(capsys.readouterr().out)["dof"] == 3


def test_nan_mass_is_refused_before_urdfdom_sees_it(tmp_path, capfd):
    """One line from the library, not urdfdom's C++ errors and a robot without link c."""
    urdf = small_urdf(tmp_path, _tip(mass="nan"))
    argv = ["run", str(urdf), "--t-end", "0.1", "-q", "--no-html", "--no-plots"]
    assert main([*argv, "--out", str(tmp_path / "o"), "--no-inertial-check"]) == 2
    line = assert_one_line_error(capfd.readouterr().err, "run")
    assert "link 'c'" in line and '<mass value="nan"> is not a finite number' in line
    assert not (tmp_path / "o").exists()


FINGER = (
    '<link name="pad"><inertial><mass value="0.05"/>'
    '<inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial></link>'
    '<joint name="finger_joint" type="prismatic"><parent link="b"/><child link="pad"/>'
    '<axis xyz="1 0 0"/><limit lower="0" upper="0.04" effort="10" velocity="1"/></joint>'
)


def test_gripper_of_an_unknown_urdf_is_locked_with_a_notice(tmp_path, capsys):
    urdf = small_urdf(tmp_path, FINGER)
    assert main(["inspect", str(urdf), "--json", "--samples", "5"]) == 0
    captured = capsys.readouterr()
    info = json.loads(captured.out)
    assert info["dof"] == 2 and info["locked_joints"] == ["finger_joint"]
    assert info["default_locked_joints"] == ["finger_joint"]
    (line,) = captured.err.strip().splitlines()
    assert line.startswith("isstrack: warning: ") and "finger_joint" in line
    assert "--no-default-locks keeps them" in line and "default_locks=False" not in line
    # --locked-joint adds to the default locks
    assert main(["inspect", str(urdf), "--json", "--samples", "5", "--locked-joint", "j1"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["dof"] == 1 and info["locked_joints"] == ["finger_joint", "j1"]
    assert main(["inspect", str(urdf), "--json", "--samples", "5", "--no-default-locks"]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["dof"] == 3 and captured.err == ""


def test_locked_joint_adds_to_the_defaults_of_known_robots(capsys):
    argv = ["inspect", "panda", "--json", "--samples", "5", "--locked-joint", "panda_joint1"]
    assert main(argv) == 0
    assert json.loads(capsys.readouterr().out)["dof"] == 6


def test_mimic_joints_are_locked_with_a_notice(tmp_path, capsys):
    mimic = (
        '<link name="c"><inertial><origin xyz="0.5 0 0"/><mass value="1"/>'
        '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>'
        '<joint name="follower" type="revolute"><parent link="b"/><child link="c"/>'
        '<origin xyz="1 0 0"/><axis xyz="0 1 0"/>'
        '<limit lower="-3" upper="3" effort="10" velocity="10"/>'
        '<mimic joint="j2" multiplier="1" offset="0"/></joint>'
    )
    urdf = small_urdf(tmp_path, mimic)
    assert main(["inspect", str(urdf), "--json", "--samples", "5"]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["dof"] == 2
    assert "<mimic> joint(s) follower" in captured.err


def test_prismatic_joints_are_shown_in_m_and_n(tmp_path, capsys):
    urdf = small_urdf(tmp_path, FINGER)
    argv = ["inspect", str(urdf), "--no-default-locks", "--samples", "5"]
    assert main(argv) == 0
    rows = {ln.split()[0]: ln.split() for ln in capsys.readouterr().out.splitlines()[4:]}
    assert rows["finger_joint"][2] == "m" and rows["j1"][2] == "rad"
    assert main([*argv, "--json"]) == 0
    joints = {j["name"]: j for j in json.loads(capsys.readouterr().out)["joints"]}
    assert (joints["finger_joint"]["kind"], joints["finger_joint"]["force_unit"]) == (
        "prismatic",
        "N",
    )
    assert (joints["j2"]["unit"], joints["j2"]["force_unit"]) == ("rad", "N·m")


def test_run_records_joint_kinds_for_the_plots(tmp_path, capsys, monkeypatch):
    import isstrack_pin.studies.paper as paper

    written = {}
    real = paper.write_outputs

    def spy(result, out_dir):
        written.update(result.meta)
        return real(result, out_dir)

    monkeypatch.setattr(paper, "write_outputs", spy)
    urdf = small_urdf(tmp_path, FINGER)
    argv = ["run", str(urdf), "--no-default-locks", "--t-end", "0.2", "--amplitude", "0.01"]
    assert main([*argv, "--no-html", "--no-plots", "--out", str(tmp_path / "o")]) == 0
    assert written["joint_kinds"] == ["revolute", "revolute", "prismatic"]
    out = capsys.readouterr().out
    assert "(3 DOF, 1 prismatic: m and N)" in out
    assert "final ‖q_e‖ = " in out and "(rad and m mixed)" in out


# ---- issue 7: messages in CLI words -------------------------------------------------------------
def test_singular_mass_matrix_message_speaks_cli(tmp_path, capsys):
    empty = (
        '<link name="tip"/><joint name="j_empty" type="revolute"><parent link="b"/>'
        '<child link="tip"/><axis xyz="0 1 0"/>'
        '<limit lower="-3" upper="3" effort="10" velocity="10"/></joint>'
    )
    urdf = small_urdf(tmp_path, empty)
    assert main(["inspect", str(urdf)]) == 2
    line = assert_one_line_error(capsys.readouterr().err, "inspect")
    assert "--locked-joint NAME" in line and "locked_joints=" not in line
    assert main(["inspect", str(urdf), "--locked-joint", "j_empty", "--samples", "5"]) == 0


def test_spherical_joint_message_names_the_joint(tmp_path, capsys):
    ball = (
        '<link name="c"><inertial><mass value="1"/>'
        '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>'
        '<joint name="wrist_ball" type="spherical"><parent link="b"/><child link="c"/></joint>'
    )
    assert main(["inspect", str(small_urdf(tmp_path, ball))]) == 2
    line = assert_one_line_error(capsys.readouterr().err, "inspect")
    assert "'wrist_ball' is of type 'spherical'" in line and "'b' and 'c'" in line
    assert "inside the chain" in line and "root joint" not in line


def test_directory_as_robot(tmp_path, capsys):
    assert main(["run", str(tmp_path)]) == 2
    line = assert_one_line_error(capsys.readouterr().err, "run")
    assert "is a directory" in line and "not found" not in line


def test_too_many_jumps_names_the_cli_option(tmp_path, capsys, monkeypatch):
    from isstrack_pin.exceptions import TooManyJumpsError
    from isstrack_pin.simulation import continuous as sim

    seen = {}

    def jumpy(controller, **kwargs):
        seen.update(kwargs)
        raise TooManyJumpsError(
            f"more than max_jumps = {kwargs['max_jumps']} observer jumps by t = 0.1 s; "
            "raise max_jumps or check the initial estimate and gains"
        )

    monkeypatch.setattr(sim, "simulate", jumpy)
    argv = ["run", "two_link_vertical", "--max-jumps", "7", "-q", "--out", str(tmp_path)]
    assert main(argv) == 2
    line = assert_one_line_error(capsys.readouterr().err, "run")
    assert seen["max_jumps"] == 7
    assert "--max-jumps = 7" in line and "raise --max-jumps" in line and " max_jumps" not in line


def test_paper_passes_max_jumps(monkeypatch, tmp_path):
    import isstrack_pin.studies.paper as paper

    seen = {}

    def capture(controller, **kwargs):
        seen.update(kwargs)
        raise KeyboardInterrupt

    monkeypatch.setattr(paper, "simulate", capture)
    assert main(["paper", "--max-jumps", "3", "-q", "--out", str(tmp_path)]) == 130
    assert seen["max_jumps"] == 3


# ---- issue 7: argument ranges --------------------------------------------------------------
@pytest.mark.parametrize(
    "argv, fragment",
    [
        (["paper", "--rtol", "10"], "--rtol"),
        (["paper", "--rtol", "0.5"], "--rtol"),
        (["paper", "--rtol", "1e-14"], "--rtol"),
        (["run", "ur5", "--atol", "0"], "--atol"),
        (["run", "ur5", "--atol", "2"], "--atol"),
        (["paper", "--max-jumps", "-1"], "--max-jumps"),
        (["paper", "--max-jumps", "1.5"], "--max-jumps"),
        (["view", "somewhere", "--seconds", "-1"], "--seconds"),
        (["view", "somewhere", "--seconds", "0"], "--seconds"),
        (["paper", "--live", "--live-seconds", "0"], "--live-seconds"),
        (["figure", "5", "--kappas", "-1,2"], "κ must be positive, got -1"),
        (["figure", "5", "--kappas=-1,2"], "κ must be positive, got -1"),
        (["figure", "5", "--kappas", "0,2"], "κ must be positive, got 0"),
    ],
)
def test_issue7_argument_ranges(argv, fragment, capsys):
    with pytest.raises(SystemExit) as excinfo:
        main(argv)
    assert_argparse_error(excinfo, capsys.readouterr().err, fragment)


def test_negative_number_lists_are_values():
    parser = build_parser()
    assert parser.parse_args(["paper", "--disturbance", "-1,1"]).disturbance == [-1.0, 1.0]
    assert parser.parse_args(["run", "ur5", "--q0-offset", "-1e-3"]).q0_offset == -1e-3
    assert parser.parse_args(["run", "ur5", "--center", "-.5,2"]).center == [-0.5, 2.0]
    assert parser.parse_args(["paper", "--rtol", "1e-8", "--max-jumps", "0"]).max_jumps == 0


def test_kappa_defaults_are_explained_in_help(capsys):
    for name in ("paper", "run"):
        with pytest.raises(SystemExit):
            main([name, "--help"])
        text = " ".join(capsys.readouterr().out.split())
        assert "section 5.2" in text and "κ = 1" in text and "faster observer convergence" in text


def test_view_with_seconds_does_not_promise_ctrl_c(tmp_path, capsys):
    out = tmp_path / "run"
    assert (
        main(["paper", "--t-end", "0.2", "--no-html", "--no-plots", "-q", "--out", str(out)]) == 0
    )
    capsys.readouterr()
    assert main(["view", str(out), "--seconds", "0.2"]) == 0
    printed = capsys.readouterr().out
    assert "http://127.0.0.1:" in printed and "Ctrl-C" not in printed


def test_live_seconds_does_not_promise_ctrl_c(tmp_path, capsys):
    argv = ["paper", "--t-end", "0.2", "--no-html", "--no-plots", "--out", str(tmp_path)]
    assert main([*argv, "--live", "--live-seconds", "0.1"]) == 0
    out = capsys.readouterr().out
    assert "replaying in" in out and "Ctrl-C" not in out


@pytest.mark.parametrize("n, text", [(0, "0 jumps"), (1, "1 jump"), (3, "3 jumps")])
def test_report_counts_jumps_in_english(n, text, capsys):
    from types import SimpleNamespace

    from isstrack_pin.cli.options import report

    result = SimpleNamespace(
        n_jumps=n, qe_norm=np.array([1.0, 0.1]), W=np.array([2.0, 1.0]), meta={}
    )
    report(argparse.Namespace(quiet=False), result)
    line = capsys.readouterr().out.strip()
    assert line.endswith(text) and "rad" in line


def test_track_own_urdf_example_writes_to_the_robots_folder(tmp_path, monkeypatch):
    import runpy

    examples = Path(__file__).resolve().parents[1] / "examples"
    monkeypatch.syspath_prepend(str(examples))
    import _common

    names = []
    monkeypatch.setattr(_common, "track", lambda model, center, name, **kw: names.append(name))
    urdf = small_urdf(tmp_path, "", name="my_arm.urdf")
    monkeypatch.setattr(sys, "argv", ["track_own_urdf.py", str(urdf)])
    runpy.run_path(str(examples / "track_own_urdf.py"), run_name="__main__")
    assert names == ["my_arm"]
