"""``isstrack compare`` and ``isstrack figure 7``: outputs, options and one-line errors."""

from __future__ import annotations

import csv

import pytest

from isstrack_pin.cli import main


def test_compare_paper_arm_short(tmp_path, capsys):
    out = tmp_path / "cmp"
    argv = ["compare", "--t-end", "0.5", "--controllers", "iss-tuning-1,filtered-17"]
    assert main([*argv, "--out", str(out), "-q"]) == 0
    text = capsys.readouterr().out
    assert "iss-tuning-1" in text and "filtered-17" in text and "final ‖q_e‖" in text
    with (out / "summary.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [r["controller"] for r in rows] == ["iss-tuning-1", "filtered-17"]
    assert (out / "iss-tuning-1.csv").is_file() and (out / "figure7.png").is_file()
    assert not (out / "sliding-mode-19.csv").exists()


def test_compare_options_reach_the_study(tmp_path, capsys):
    """δ, noise, the sampled loop and extra κ runs on the 2-link arm; Panda with two laws."""
    out = tmp_path / "opts"
    argv = [
        "compare",
        "--t-end",
        "0.3",
        "--controllers",
        "dirty-derivative-11",
        "--disturbance",
        "1",
        "--noise",
        "1e-4",
        "--control-rate",
        "1000",
        "--kappas",
        "5",
        "--out",
        str(out),
        "-q",
    ]
    assert main(argv) == 0
    assert "iss-kappa-5" in capsys.readouterr().out
    with (out / "dirty-derivative-11.csv").open() as fh:
        rows = list(csv.reader(fh))
    assert len(rows) - 1 == 291  # every sample of the 1 kHz loop on [0.01, 0.3], ends included
    out = tmp_path / "panda"
    argv = ["compare", "panda", "--t-end", "0.2", "--controllers", "filtered-17,oracle-velocity"]
    assert main([*argv, "--out", str(out), "-q"]) == 0
    with (out / "oracle-velocity.csv").open() as fh:
        assert next(csv.reader(fh))[-1] == "u_7"


@pytest.mark.parametrize(
    ("extra", "fragment"),
    [
        (["--controllers", "pid"], "unknown controller pid"),
        (["--noise", "-1"], "--noise"),
        (["--control-rate", "0"], "--control-rate"),
        (["--disturbance", "1,2,3"], "--disturbance needs 1 or 2 values"),
        (["--kappas", "0"], "--kappas must be positive"),
        (["nosuchrobot"], "not a URDF file and not a known robot"),
    ],
)
def test_compare_errors_are_one_line(extra, fragment, tmp_path, capsys):
    try:
        code = main(["compare", "--t-end", "0.1", *extra, "--out", str(tmp_path), "-q"])
    except SystemExit as exc:  # argparse's own errors (exit 2 through _Parser.error)
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2
    assert fragment in err and len(err.strip().splitlines()) == 1, err


def test_compare_help_lists_every_option(capsys):
    with pytest.raises(SystemExit) as excinfo:
        main(["compare", "--help"])
    assert excinfo.value.code == 0
    text = capsys.readouterr().out
    for opt in (
        "ROBOT",
        "--t-end",
        "--disturbance",
        "--noise",
        "--control-rate",
        "--controllers",
        "--kappas",
        "--out",
    ):
        assert opt in text


def test_figure_7(tmp_path, capsys):
    assert main(["figure", "7", "--t-end", "0.3", "--out", str(tmp_path), "-q"]) == 0
    assert (tmp_path / "figure7.png").stat().st_size > 10_000
    assert (tmp_path / "summary.csv").is_file()


def test_compare_reports_the_compile_time_apart_from_the_wall_time(tmp_path, capsys):
    out = tmp_path / "cmp"
    argv = ["compare", "--t-end", "0.2", "--controllers", "iss-tuning-1", "--out", str(out)]
    assert main([*argv, "-q"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[-1].startswith("compile/load of the compiled kernels before the timed runs")
    assert "not in 'wall'" in lines[-1]
    with (out / "summary.csv").open() as fh:
        (row,) = list(csv.DictReader(fh))
    assert float(row["compile_time_s"]) > 0.0 and float(row["wall_time_s"]) > 0.0
