"""The trajectory kinds of ``isstrack run --trajectory``: the built-in kinds build the
references the command documents, and a kind registered here appears in ``run --help`` and
is the reference a run tracks."""

from __future__ import annotations

import numpy as np
import pytest
from cli_support import read_csv

from isstrack_pin.cli import main
from isstrack_pin.exceptions import ConfigurationError
from isstrack_pin.trajectories import (
    CallableTrajectory,
    QuinticTrajectory,
    SinusoidTrajectory,
    TrajectoryOptions,
    register_trajectory_kind,
    trajectory_kind,
    trajectory_kinds,
    unregister_trajectory_kind,
)

CENTER = np.array([0.3, -0.2, 0.5])


def options(**kw) -> TrajectoryOptions:
    base = dict(center=CENTER, amplitude=0.25, frequency=0.4, goal_offset=0.6, t_end=3.0)
    return TrajectoryOptions(**{**base, **kw})


def test_builtin_kinds_in_order_sine_first():
    assert [k.name for k in trajectory_kinds()][:3] == ["sine", "quintic", "hold"]


def test_sine_is_per_joint_sinusoids_with_phases_over_zero_to_pi():
    traj = trajectory_kind("sine").build(options())
    assert isinstance(traj, SinusoidTrajectory)
    for t in (0.0, 0.7, 2.1):
        phase = np.linspace(0.0, np.pi, 3)
        expected = CENTER + 0.25 * np.sin(2 * np.pi * 0.4 * t + phase)
        np.testing.assert_allclose(traj.evaluate(t)[0], expected, rtol=0, atol=1e-15)


@pytest.mark.parametrize(("t_end", "arrival"), [(3.0, 1.5), (0.4, 0.5)])
def test_quintic_moves_by_the_goal_offset_in_half_the_run_at_least_half_a_second(t_end, arrival):
    traj = trajectory_kind("quintic").build(options(t_end=t_end))
    assert isinstance(traj, QuinticTrajectory)
    np.testing.assert_array_equal(traj.evaluate(0.0)[0], CENTER)
    np.testing.assert_allclose(traj.evaluate(arrival)[0], CENTER + 0.6, rtol=0, atol=1e-15)
    before = traj.evaluate(arrival * 0.99)[0]
    assert np.all(before < CENTER + 0.6 - 1e-9)  # still moving just before arrival


def test_hold_is_constant():
    traj = trajectory_kind("hold").build(options())
    for t in (0.0, 1.3, 10.0):
        q, qd, qdd = traj.evaluate(t)
        np.testing.assert_array_equal(q, CENTER)
        assert not np.any(qd) and not np.any(qdd)


def test_unknown_and_duplicate_names_are_errors():
    with pytest.raises(ConfigurationError, match=r"unknown trajectory kind 'zigzag'.*sine"):
        trajectory_kind("zigzag")
    with pytest.raises(ConfigurationError, match="registered already"):
        register_trajectory_kind("sine", lambda o: None, "again")
    with pytest.raises(ConfigurationError, match="non-empty name"):
        register_trajectory_kind("", lambda o: None, "nameless")


def _raised_cosine(o: TrajectoryOptions) -> CallableTrajectory:
    """q_d = c + A(1 − cos ωt): starts at rest at the centre (exact derivatives)."""
    w = 2 * np.pi * o.frequency

    def f(t):
        return (
            o.center + o.amplitude * (1 - np.cos(w * t)),
            np.full(o.n, o.amplitude * w * np.sin(w * t)),
            np.full(o.n, o.amplitude * w * w * np.cos(w * t)),
        )

    return CallableTrajectory(f, o.n)


@pytest.fixture
def raised_cosine_kind():
    kind = register_trajectory_kind("raised-cosine", _raised_cosine, "c + A(1 - cos 2πft)")
    try:
        yield kind
    finally:
        unregister_trajectory_kind("raised-cosine")


def test_a_registered_kind_is_in_run_help_and_is_the_reference_tracked(
    raised_cosine_kind, tmp_path, capsys
):
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    help_text = " ".join(capsys.readouterr().out.split())
    assert "raised-cosine: c + A(1 - cos 2πft)" in help_text
    assert "{sine,quintic,hold,waypoints,circle,line,path,raised-cosine}" in help_text
    argv = ["run", "two_link_vertical", "--trajectory", "raised-cosine", "--amplitude", "0.2"]
    argv += ["--frequency", "2", "--t-end", "0.3", "-q", "--no-html", "--no-plots"]
    assert main([*argv, "--out", str(tmp_path)]) == 0
    header, body = read_csv(tmp_path / "trajectory.csv")
    t = body[:, header.index("t")]
    expected = 0.2 * (1 - np.cos(2 * np.pi * 2.0 * t))  # centre: the neutral q = 0
    for j in (1, 2):
        np.testing.assert_allclose(body[:, header.index(f"qd_{j}")], expected, atol=1e-12)
    assert t[-1] == pytest.approx(0.3)


def test_an_unregistered_kind_is_gone_from_the_choices(capsys):
    register_trajectory_kind("short-lived", _raised_cosine, "gone soon")
    unregister_trajectory_kind("short-lived")
    with pytest.raises(SystemExit) as exc:
        main(["run", "two_link_vertical", "--trajectory", "short-lived"])
    assert exc.value.code == 2
    assert "invalid choice: 'short-lived'" in capsys.readouterr().err
    with pytest.raises(ConfigurationError, match="unknown trajectory kind"):
        unregister_trajectory_kind("short-lived")


def test_task_space_kinds_refuse_or_slow_as_the_options_say(get_model):
    from isstrack_pin import PathSlowing

    panda = get_model("panda")
    o = dict(center=panda.neutral(), amplitude=0.0, frequency=1.0, goal_offset=0.0, t_end=0.5)
    circle = trajectory_kind("circle")
    refused = circle.build(TrajectoryOptions(**o, model=panda, period=0.5))
    slowed = circle.build(TrajectoryOptions(**o, model=panda, period=0.5, near_singularity="slow"))
    assert refused.slowing is None and refused.t_span == (0.0, 1.0)
    assert slowed.slowing == PathSlowing() and slowed.t_span[1] > 1.0
    assert slowed.path_span == (0.0, 1.0)
