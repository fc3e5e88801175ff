"""``isstrack sweep`` and ``isstrack tune`` on the command line (in-process)."""

from __future__ import annotations

import argparse
import csv
import sys

import pytest
from cli_support import assert_one_line_error

from isstrack_pin.cli import build_parser, main

FAST = ["--t-end", "1", "--rtol", "1e-4", "--atol", "1e-7"]


def test_sweep_grid_and_random(tmp_path, capsys):
    out = tmp_path / "s"
    argv = ["sweep", "paper", "--grid", "kappa=1,3", "--random", "2", "--range", "kp=1:100"]
    assert main([*argv, "--kd", "8", *FAST, "--workers", "2", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "4 runs (4 simulated, 0 from an earlier sweep, 0 failed)" in text
    with (out / "sweep.csv").open() as fh:
        reader = csv.DictReader(fh)
        rows = list(reader)
    assert reader.fieldnames == [
        "kappa",
        "alpha",
        "kp",
        "kd",
        "final_qe_norm",
        "final_W",
        "jumps",
        "peak_u",
        "wall_time_s",
        "error",
    ]
    assert [float(r["kappa"]) for r in rows] == [1.0, 1.0, 3.0, 3.0]
    assert {r["kd"] for r in rows} == {"8.0"} and {r["alpha"] for r in rows} == {"0.1"}
    kps = [float(r["kp"]) for r in rows]
    assert kps[:2] == kps[2:] and all(1 <= k <= 100 for k in kps)  # same sample per κ
    # run again with one more κ: only those two runs are simulated
    assert main(["sweep", "paper", "--grid", "kappa=1,3,9", *argv[4:], "--kd", "8", *FAST,
                 "--workers", "1", "--out", str(out), "-q"]) == 0  # fmt: skip
    with (out / "sweep.csv").open() as fh:
        assert len(list(csv.DictReader(fh))) == 6


@pytest.mark.parametrize(
    "extra, fragment",
    [
        (["--grid", "gamma=1,2"], "unknown parameter 'gamma'"),
        (["--grid", "kp"], "NAME=v1,v2"),
        (["--grid", "kp=1,x"], "expected a number"),
        (["--grid", "kp=1,-2"], "positive"),
        (["--grid", "kd=0"], "positive"),
        (["--random", "2", "--range", "kp=5:1"], "lo < hi"),
        (["--random", "2", "--range", "kp=0:1"], "positive"),
        (["--random", "2", "--range", "kp=1-5"], "lo:hi"),
        (["--random", "0", "--range", "kp=1:5"], "positive integer"),
        (["--workers", "0"], "positive integer"),
    ],
)
def test_sweep_argument_errors(extra, fragment, tmp_path, capsys):
    with pytest.raises(SystemExit) as excinfo:
        main(["sweep", "paper", *extra, "--out", str(tmp_path)])
    assert excinfo.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert fragment in err


@pytest.mark.parametrize(
    "extra, fragment",
    [
        (["--random", "3"], "--range"),
        (["--range", "kp=1:5"], "--random"),
        (["--grid", "kp=1", "--grid", "kp=2"], "given twice"),
        (["--grid", "kp=1", "--kp", "3"], "fixed"),
        (["--disturbance", "1,2,3"], "disturbance"),
        (["--grid", "controller=iss,filtered_17"], "choose from iss, iss-tuning-1"),
        (["--controller", "pid"], "unknown controller 'pid'"),
        (["--random", "2", "--range", "controller=iss:filtered-17"], "not numeric"),
        (["--grid", "controller=iss", "--controller", "iss"], "fixed"),
    ],
)
def test_sweep_library_errors(extra, fragment, tmp_path, capsys):
    assert main(["sweep", "paper", *extra, *FAST, "--out", str(tmp_path)]) == 2
    assert fragment in assert_one_line_error(capsys.readouterr().err, "sweep")
    assert not (tmp_path / "sweep.csv").exists()


def test_sweep_controller_grid(tmp_path, capsys):
    from isstrack_pin.studies.sweeps.run import run_sweep
    from isstrack_pin.studies.sweeps.scenario import SweepScenario

    out = tmp_path / "c"
    argv = ["sweep", "paper", "--grid", "controller=iss,dirty-derivative-11", "--grid", "kp=3,6"]
    assert main([*argv, *FAST, "--workers", "1", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "4 runs (3 simulated" in text and "at controller " in text
    with (out / "sweep.csv").open() as fh:
        reader = csv.DictReader(fh)
        rows = list(reader)
    assert reader.fieldnames[:5] == ["controller", "kappa", "alpha", "kp", "kd"]
    assert [(r["controller"], r["kp"]) for r in rows] == [
        ("iss", "3.0"), ("iss", "6.0"), ("dirty-derivative-11", "3.0"),
        ("dirty-derivative-11", "6.0"),
    ]  # fmt: skip
    sc = SweepScenario("paper", t_end=1.0, rtol=1e-4, atol=1e-7)
    lib = run_sweep(sc, grid={"controller": ["dirty-derivative-11"]}, workers=1, progress=False)
    assert float(rows[3]["final_qe_norm"]) == lib.rows[0]["final_qe_norm"]
    assert rows[3]["final_W"] == "nan" and rows[3]["jumps"] == "0"


def test_tune_refuses_a_controller_range(tmp_path, capsys):
    argv = ["tune", "paper", "--range", "controller=iss:filtered-17", *FAST, "--random", "1"]
    assert main([*argv, "-q", "--out", str(tmp_path)]) == 2
    assert "ISS controller only" in assert_one_line_error(capsys.readouterr().err, "tune")


def test_unknown_robot(tmp_path, capsys):
    assert main(["sweep", "no_such_robot", "--grid", "kp=1", "--out", str(tmp_path)]) == 2
    assert_one_line_error(capsys.readouterr().err, "sweep")


def test_scheduler_without_dask_names_the_extra(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "distributed", None)
    argv = ["sweep", "paper", "--grid", "kp=1", *FAST, "--scheduler", "tcp://127.0.0.1:1"]
    assert main([*argv, "--out", str(tmp_path)]) == 2
    assert "isstrack_pin[dask]" in assert_one_line_error(capsys.readouterr().err, "sweep")


def test_dead_scheduler_leaves_no_files(monkeypatch, tmp_path, capsys):
    """One error line, exit 2, and neither an empty sweep.csv nor a sweep.json: the
    connection comes before the folder is touched; an earlier sweep's files stay as they
    were (a resume still finds them)."""
    pytest.importorskip("distributed")
    import isstrack_pin.studies.sweeps.run as sweep

    monkeypatch.setattr(sweep, "CONNECT_TIMEOUT", 0.5)  # a refused port retries until then
    out = tmp_path / "s"
    argv = ["sweep", "paper", "--grid", "kp=1", *FAST, "-q", "--out", str(out)]
    dead = ["--scheduler", "tcp://127.0.0.1:1"]
    assert main([*argv, *dead]) == 2
    line = assert_one_line_error(capsys.readouterr().err, "sweep")
    assert "cannot connect to the Dask scheduler 'tcp://127.0.0.1:1'" in line
    assert not out.exists()
    assert main([*argv, "--workers", "1"]) == 0  # a real sweep, then the dead scheduler again
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert main([*argv, *dead]) == 2
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    capsys.readouterr()


def test_tune_writes_its_files(tmp_path, capsys):
    out = tmp_path / "t"
    argv = ["tune", "paper", "--disturbance", "1,1", "--cap-u", "300", *FAST]
    assert (
        main([*argv, "--random", "3", "--rounds", "1", "--batch", "2", "-q", "--out", str(out)])
        == 0
    )
    assert capsys.readouterr().out == ""
    for name in ("sweep.csv", "sweep.json", "tune.csv", "tune.json", "tune.png"):
        assert (out / name).stat().st_size > 0
    with (out / "tune.csv").open() as fh:
        assert len(list(csv.DictReader(fh))) == 1 + 3 + 2


def test_tune_with_an_impossible_cap_says_so(tmp_path, capsys):
    argv = ["tune", "paper", "--cap-u", "1e-3", *FAST, "--random", "1", "--rounds", "0"]
    assert main([*argv, "-q", "--out", str(tmp_path)]) == 2
    assert "--cap-u" in assert_one_line_error(capsys.readouterr().err, "tune")


@pytest.mark.parametrize("name", ["sweep", "tune"])
def test_help_documents_every_option(name, capsys):
    with pytest.raises(SystemExit) as excinfo:
        main([name, "--help"])
    assert excinfo.value.code == 0
    text = capsys.readouterr().out
    parser = build_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    for action in sub.choices[name]._actions:
        assert action.help and action.help.strip(), action.dest
        for opt in action.option_strings:
            assert opt in text


def test_ctrl_c_keeps_the_finished_runs(monkeypatch, tmp_path, capsys):
    from isstrack_pin.studies.sweeps.scenario import SweepScenario

    real, calls = SweepScenario.simulate, []

    def simulate(self, *gains, **kw):
        calls.append(gains)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(self, *gains, **kw)

    monkeypatch.setattr(SweepScenario, "simulate", simulate)
    argv = ["sweep", "paper", "--grid", "kappa=1,2,3", *FAST, "--workers", "1", "-q"]
    with pytest.raises(SystemExit) as excinfo:
        main([*argv, "--out", str(tmp_path)])
    assert excinfo.value.code == 130
    assert "run the same command again to resume" in one_line_error_free(capsys)
    with (tmp_path / "sweep.csv").open() as fh:
        assert [r["kappa"] for r in csv.DictReader(fh)] == ["1.0"]
    assert main([*argv, "--out", str(tmp_path)]) == 0
    assert [g[0] for g in calls] == [1.0, 2.0, 2.0, 3.0]


def one_line_error_free(capsys) -> str:
    err = capsys.readouterr().err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    return err
