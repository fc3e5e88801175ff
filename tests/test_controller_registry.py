"""The controller registry of the comparison study: the study's seven controllers as section
5.4 defines them, and a toy baseline registered here that appears in ``isstrack compare
--help``, runs in a comparison (CLI and library), in Figure 7's legend and in a sweep."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from isstrack_pin.cli import main
from isstrack_pin.control.baselines import (
    PAPER_GAINS_11,
    PAPER_GAINS_17,
    PAPER_GAINS_18,
    PAPER_GAINS_19,
    BaselineController,
    FilteredQuantityController,
    SlidingModeController,
    VelocityOracleController,
)
from isstrack_pin.control.iss_controller import ISSTrackingController
from isstrack_pin.control.registry import (
    ISS_TUNINGS,
    controller_entries,
    controller_entry,
    controller_names,
    register_controller,
    unregister_controller,
)
from isstrack_pin.exceptions import ConfigurationError
from isstrack_pin.studies.comparison import (
    build_controller,
    paper_scenario,
    run_comparison,
    run_controller,
)
from isstrack_pin.studies.sweeps.scenario import SweepScenario, sweep_controllers

STUDY = (
    "iss-tuning-1",
    "iss-tuning-2",
    "filtered-17",
    "finite-time-18",
    "sliding-mode-19",
    "dirty-derivative-11",
    "oracle-velocity",
)


def test_the_study_is_section_5_4_in_the_order_of_its_table():
    assert controller_names() == STUDY
    citations = {e.name: e.citation for e in controller_entries()}
    assert citations == {
        "iss-tuning-1": "",
        "iss-tuning-2": "",
        "filtered-17": "[17]",
        "finite-time-18": "[18]",
        "sliding-mode-19": "[19]",
        "dirty-derivative-11": "[11]",
        "oracle-velocity": "",
    }
    for entry in controller_entries():  # a cited law says so in its legend label
        assert entry.citation in entry.label


def test_tunings_are_the_papers_gains_on_the_paper_arm():
    paper = {e.name: dict(e.paper_gains) for e in controller_entries()}
    assert paper == {
        "iss-tuning-1": {"kappa": 1.0, "alpha": 0.1, "K_d": 10.0, "K_p": 6.0},
        "iss-tuning-2": {"kappa": 0.3, "alpha": 0.18, "K_d": 0.3, "K_p": 1.4},
        "filtered-17": PAPER_GAINS_17,
        "finite-time-18": PAPER_GAINS_18,
        "sliding-mode-19": PAPER_GAINS_19,
        "dirty-derivative-11": PAPER_GAINS_11,
        "oracle-velocity": {},
    }
    arms = {e.name: dict(e.arm_gains) for e in controller_entries()}
    iss = {k: dict(v) for k, v in ISS_TUNINGS.items()}
    assert arms == {name: iss.get(name, {}) for name in STUDY}


def test_only_the_sliding_mode_needs_the_fixed_step_and_only_the_oracle_the_velocity():
    assert {e.name: e.fixed_step for e in controller_entries() if e.fixed_step} == {
        "sliding-mode-19": 1e-3
    }
    assert [e.name for e in controller_entries() if e.uses_true_velocity] == ["oracle-velocity"]


def test_build_gives_paper_gains_on_the_paper_arm_and_inertia_scaled_defaults_elsewhere():
    sc = paper_scenario(t_end=1.0)
    paper = build_controller("filtered-17", sc)
    assert isinstance(paper, FilteredQuantityController)
    np.testing.assert_array_equal(paper.K1, 50.0 * np.eye(2))
    sc.paper_gains = False
    scaled = build_controller("filtered-17", sc)
    M = sc.model.mass_matrix(sc.trajectory.evaluate(0.0)[0])
    np.testing.assert_allclose(scaled.K1, 20.0 * M, rtol=1e-12)
    iss = build_controller("iss-tuning-2", sc, kappa=4.0)
    assert isinstance(iss, ISSTrackingController) and iss.gains.kappa == 4.0
    assert build_controller("iss-kappa-7", sc).gains.kappa == 7.0  # tuning 1 with κ = 7
    with pytest.raises(ConfigurationError, match="takes no kappa"):
        build_controller("filtered-17", sc, kappa=2.0)


def test_bad_registrations_are_errors():
    with pytest.raises(ConfigurationError, match="registered already"):
        register_controller(FilteredQuantityController)
    with pytest.raises(ConfigurationError, match="without commas"):
        register_controller(FilteredQuantityController, name="a,b")
    with pytest.raises(ConfigurationError, match="not a PositionFeedbackController"):
        register_controller(dict, name="dict")
    with pytest.raises(ConfigurationError, match="fixed_step must be positive"):
        register_controller(SlidingModeController, name="smc-0", fixed_step=0.0)
    with pytest.raises(ConfigurationError, match=r"unknown controller 'pid'.*oracle-velocity"):
        controller_entry("pid")
    assert controller_names() == STUDY  # nothing half-registered


class ToyGravityP(BaselineController):
    """τ = ∇V(q) − K_p q̃ on the measured q (P + gravity compensation, no state)."""

    name = "toy-gravity-p"
    citation = "[toy]"
    label = "P + gravity [toy]"

    def __init__(self, model, trajectory, *, K_p=30.0, q_ref=None):
        super().__init__(model, trajectory, q_ref)
        self.n_states = 0
        self.K_p = self._gain(K_p, 0.0, "K_p")

    def law(self, q, q_tilde, qd_dot, qd_ddot, x_c):
        return self.model.potential_gradient(q) - self.K_p @ q_tilde, np.zeros(0)


def toy_input(model, K_p, t, q, trajectory):
    """u = G0(q)⁻¹(∇V(q) − K_p (q − q_d(t))) at one sample, written out here."""
    tau = model.potential_gradient(q) - K_p * (q - trajectory.evaluate(t)[0])
    return np.linalg.solve(model.input_matrix(q), tau)


@pytest.fixture(params=[None, 2e-3], ids=["adaptive", "fixed-step"])
def toy(request):
    entry = register_controller(ToyGravityP, paper_gains={"K_p": 40.0}, fixed_step=request.param)
    try:
        yield entry
    finally:
        unregister_controller(ToyGravityP.name)
    assert ToyGravityP.name not in controller_names()


def test_a_registered_baseline_is_in_compare_help(toy, capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "1000")  # argparse wraps help at hyphens otherwise
    with pytest.raises(SystemExit):
        main(["compare", "--help"])
    text = capsys.readouterr().out
    assert "oracle-velocity (oracle (uses true velocity)), toy-gravity-p (P + gravity [toy])" in (
        text
    )


def test_a_registered_baseline_runs_in_the_comparison(toy):
    sc = paper_scenario(t_end=0.4)
    run = run_controller(toy.name, sc, warm_up=False)
    assert run.label == "P + gravity [toy]" and not run.uses_true_velocity
    expected = "RK45, rtol 1e-06" if toy.fixed_step is None else "RK4, fixed step 0.002 s"
    assert run.method.startswith(expected)
    res = run.result
    for k in range(0, res.t.size, 7):  # the run's input is the toy's law, with its paper K_p
        u = toy_input(sc.model, 40.0, res.t[k], res.q[k], sc.trajectory)
        np.testing.assert_allclose(res.u[k], u, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(run.qe_norm, np.linalg.norm(res.q - res.q_d, axis=1))


def test_a_registered_baseline_runs_from_the_cli_and_is_in_figure7(toy, tmp_path, capsys):
    argv = ["compare", "--controllers", f"iss-tuning-2,{toy.name}", "--t-end", "0.3"]
    assert main([*argv, "--quiet", "--out", str(tmp_path)]) == 0
    with (tmp_path / "summary.csv").open() as fh:
        rows = {r["controller"]: r for r in csv.DictReader(fh)}
    assert list(rows) == ["iss-tuning-2", toy.name]
    assert float(rows[toy.name]["final_qe_norm"]) > 0.0
    assert (tmp_path / f"{toy.name}.csv").is_file()
    assert toy.name in capsys.readouterr().out  # the summary table

    from isstrack_pin.plots.comparison import figure7

    study = run_comparison(paper_scenario(t_end=0.2), controllers=[toy.name, "oracle-velocity"])
    fig = figure7(study)
    legend = [t.get_text() for t in fig.axes[1].get_legend().get_texts()]
    assert legend == ["P + gravity [toy]", "oracle (uses true velocity)"]
    styles = [line.get_linestyle() for line in fig.axes[1].get_lines()]
    assert styles == ["-", "--"]  # the oracle dashed, from its entry's uses_true_velocity
    import matplotlib.pyplot as plt

    plt.close(fig)


def test_a_registered_baseline_is_a_sweep_controller(toy, capsys):
    assert sweep_controllers() == ("iss", *STUDY, toy.name)
    scenario = SweepScenario("paper", t_end=0.2)
    res = scenario.simulate(1.0, 0.1, 6.0, 10.0, controller=toy.name)
    setting = scenario.comparison_scenario()  # the paper's arm: the toy's paper K_p = 40
    for k in (0, res.t.size // 2, res.t.size - 1):
        u = toy_input(setting.model, 40.0, res.t[k], res.q[k], setting.trajectory)
        np.testing.assert_allclose(res.u[k], u, rtol=1e-12, atol=1e-12)
    with pytest.raises(SystemExit):
        main(["sweep", "--help"])
    assert toy.name in capsys.readouterr().out


def test_an_unregistered_baseline_is_refused_again(capsys):
    register_controller(ToyGravityP)
    unregister_controller(ToyGravityP.name)
    with pytest.raises(SystemExit) as exc:
        main(["compare", "--controllers", ToyGravityP.name])
    assert exc.value.code == 2
    assert f"unknown controller {ToyGravityP.name}" in capsys.readouterr().err
    with pytest.raises(ConfigurationError, match="unknown controller"):
        run_comparison(controllers=[ToyGravityP.name])


def test_the_oracle_entry_is_the_oracle_class():
    assert controller_entry("oracle-velocity").cls is VelocityOracleController
