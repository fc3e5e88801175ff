"""``isstrack check-reference`` and the reference kinds of ``isstrack run`` (waypoints,
circle, line, path, refused or slowed near a singularity): what they build is what the run
tracks, bad input is one line."""

from __future__ import annotations

import numpy as np
import pytest
from cli_support import assert_one_line_error, read_csv

from isstrack_pin.cli import main

pytest.importorskip("ruckig")

QUICK = ["-q", "--no-html", "--no-plots"]


def qd_columns(path):
    header, body = read_csv(path / "trajectory.csv")
    cols = [i for i, h in enumerate(header) if h.startswith("qd_")]
    return body[:, header.index("t")], body[:, cols]


def test_check_reference_passes_a_gentle_circle(capsys):
    argv = ["check-reference", "panda", "--trajectory", "circle", "--frame", "panda_hand"]
    assert main([*argv, "--t-end", "5", "--control-rate", "1000", "--samples", "256"]) == 0
    out = capsys.readouterr().out
    assert "circle reference on panda" in out and out.strip().endswith("it can be tracked")


def test_check_reference_lists_each_problem_and_exits_1(capsys):
    argv = ["check-reference", "panda", "--amplitude", "1.0", "--frequency", "1"]
    assert main([*argv, "--t-end", "4", "--control-rate", "10"]) == 1
    out = capsys.readouterr().out
    assert "velocity of joint 'panda_joint1' reaches" in out
    assert "the sample period 0.1 s is too long" in out
    assert "problem(s) found" in out
    # limits off: the velocity is not checked
    argv += ["--velocity-limits", "none", "--torque-limits", "none", "--t-end", "2"]
    assert main(argv) == 0


def test_run_warns_once_when_the_reference_is_too_fast(tmp_path, capsys):
    argv = ["run", "panda", "--amplitude", "1.0", "--frequency", "1", "--t-end", "0.05"]
    assert main([*argv, *QUICK, "--out", str(tmp_path)]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("isstrack: warning: the reference may not be trackable: the ")
    assert "more: isstrack check-reference lists them" in err[0]


def test_check_reference_near_singularity_slow_keeps_the_velocity_limits(capsys):
    """Panda's hand on a 10 cm circle in 0.5 s: at its own timing two joints pass their URDF
    velocity limits; slowed, none does, and the check says how much it was slowed."""
    argv = ["check-reference", "panda", "--trajectory", "circle", "--frame", "panda_hand"]
    argv += ["--period", "0.5", "--t-end", "1", "--samples", "256"]
    assert main(argv) == 1
    out = capsys.readouterr().out
    assert "velocity of joint 'panda_joint2' reaches" in out and "slowed" not in out
    assert main([*argv, "--near-singularity", "slow"]) == 0
    out = capsys.readouterr().out
    assert "velocity" not in out.replace("joint velocities stay", "") and "can be tracked" in out
    slowed = next(line for line in out.splitlines() if "the path is slowed" in line)
    speed = float(slowed.split("down to ")[1].split(" of its speed")[0])
    assert 0.5 < speed < 0.8
    assert float(slowed.split("path time ")[1].split(" s")[0]) < 1.0  # behind the clock


def test_run_near_singularity_slow_tracks_the_slowed_path(tmp_path, capsys):
    from isstrack_pin import CirclePath, TaskSpaceTrajectory, load_robot

    argv = ["run", "panda", "--trajectory", "circle", "--frame", "panda_hand", "--period"]
    argv += ["0.5", "--near-singularity", "slow", "--t-end", "0.2"]
    assert main([*argv, "--no-html", "--no-plots", "--out", str(tmp_path)]) == 0
    assert "the path is slowed to keep its joint velocities within" in capsys.readouterr().out
    t, qd = qd_columns(tmp_path)
    panda = load_robot("panda")
    p0 = panda.frame_position(panda.neutral(), "panda_hand")
    ref = TaskSpaceTrajectory(
        panda, "panda_hand", CirclePath(p0 - [0.1, 0, 0], 0.1, 0.5), (0.0, 0.7),
        q_start=panda.neutral(), near_singularity="slow",
    )  # fmt: skip
    np.testing.assert_allclose(qd, ref.positions(t), atol=1e-9)
    assert ref.path_time(0.2)[0] < 0.19  # the path was slowed in the run


def test_run_waypoints_tracks_the_ruckig_reference(tmp_path):
    from isstrack_pin import WaypointTrajectory, load_robot

    panda = load_robot("panda")
    W = np.array([panda.neutral(), panda.neutral() + 0.2])
    f = tmp_path / "w.csv"
    names = ",".join(panda.joint_names[::-1])  # a header in another order
    f.write_text(names + "\n" + "\n".join(",".join(map(str, w[::-1])) for w in W) + "\n")
    argv = ["run", "panda", "--trajectory", "waypoints", "--waypoints", str(f)]
    argv += ["--limits", "1,4,40", "--t-end", "0.4", *QUICK, "--out", str(tmp_path / "o")]
    assert main(argv) == 0
    t, qd = qd_columns(tmp_path / "o")
    ref = WaypointTrajectory(W, 1.0, 4.0, 40.0)
    np.testing.assert_allclose(qd, ref.positions(t), atol=1e-12)


def test_run_circle_tracks_the_ik_of_the_circle(tmp_path, capsys):
    from isstrack_pin import load_robot

    argv = ["run", "panda", "--trajectory", "circle", "--frame", "panda_hand", "--radius"]
    argv += ["0.05", "--period", "4", "--center", "0.45,0,0.45", "--t-end", "0.2"]
    assert main([*argv, "-q", "--no-html", "--out", str(tmp_path)]) == 0
    assert capsys.readouterr().err == ""
    t, qd = qd_columns(tmp_path)
    panda = load_robot("panda")
    P = np.array([panda.frame_position(q, "panda_hand") for q in qd])
    th = 2 * np.pi * t / 4
    circle = np.column_stack([0.45 + 0.05 * np.cos(th), 0.05 * np.sin(th), np.full_like(t, 0.45)])
    np.testing.assert_allclose(P, circle, atol=1e-9)
    assert (tmp_path / "tracking.png").stat().st_size > 10_000


def test_run_line_and_path(tmp_path):
    from isstrack_pin import load_robot

    panda = load_robot("panda")
    p0 = panda.frame_position(panda.neutral(), "panda_hand")
    f = tmp_path / "path.csv"
    f.write_text(f"t,x,y,z\n0,{p0[0]},{p0[1]},{p0[2]}\n1,{p0[0]},{p0[1] + 0.1},{p0[2]}\n")
    for kind, extra in (("line", ["--radius", "0.05"]), ("path", ["--path", str(f)])):
        out = tmp_path / kind
        argv = ["run", "panda", "--trajectory", kind, "--frame", "panda_hand", *extra]
        assert main([*argv, "--t-end", "1.0", *QUICK, "--out", str(out)]) == 0
        _, qd = qd_columns(out)
        P = np.array([panda.frame_position(q, "panda_hand") for q in qd])
        np.testing.assert_allclose(P[0], p0, atol=1e-9)  # both start where the hand is
        end = p0 + (np.array([0.1, 0, 0]) if kind == "line" else np.array([0, 0.1, 0]))
        # the line reaches its far end after half a period (2.5 s): at 1 s it is on the way
        if kind == "path":
            np.testing.assert_allclose(P[-1], end, atol=1e-9)
        else:
            np.testing.assert_allclose(np.cross(P[-1] - p0, end - p0), 0.0, atol=1e-9)


@pytest.mark.parametrize(
    ("extra", "fragment"),
    [
        (["--trajectory", "waypoints"], "needs --waypoints FILE.csv"),
        (["--trajectory", "waypoints", "--waypoints", "nowhere.csv"], "no such file"),
        (["--trajectory", "circle", "--center", "1,2"], "is a point x,y,z"),
        (["--trajectory", "sine", "--path", "p.csv"], "--path is for --trajectory path"),
        (["--trajectory", "sine", "--frame", "panda_hand"], "--frame is for the task-space"),
        (["--near-singularity", "slow"], "--near-singularity is for the task-space kinds"),
        (["--trajectory", "circle", "--frame", "nope"], "no frame named 'nope'"),
        (["--trajectory", "circle", "--radius", "2"], "out of reach"),
        (["--trajectory", "waypoints", "--waypoints", "W", "--limits", "fast"], "--limits"),
    ],
)
def test_bad_reference_options_are_one_line(extra, fragment, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "W").write_text("0,0,0,-1.5,0,1.8,0\n")
    (tmp_path / "p.csv").write_text("t,x,y,z\n0,0,0,0\n1,0,0,0\n")
    argv = ["run", "panda", *extra, "--t-end", "0.1", *QUICK, "--out", str(tmp_path / "o")]
    assert main(argv) == 2
    line = assert_one_line_error(capsys.readouterr().err, "run")
    assert fragment in line
