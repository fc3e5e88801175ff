"""Figures of isstrack_pin.plots.figures, checked on synthetic results (no simulation needed)."""

from __future__ import annotations

import sys

import numpy as np
import pytest

matplotlib = pytest.importorskip("matplotlib")
matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.contour import ContourSet  # noqa: E402

from isstrack_pin.exceptions import ConfigurationError, IsstrackError  # noqa: E402
from isstrack_pin.plots.figures import (  # noqa: E402
    plot_dissipation_map,
    plot_kappa_study,
    plot_tracking,
    save_figure,
)
from isstrack_pin.simulation.result import SimulationResult  # noqa: E402

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def make_result(
    n: int = 2,
    *,
    samples: int = 301,
    jumps: tuple[float, ...] = (0.5, 1.2, 2.0),
    rate: float = 1.5,
    names: tuple[str, ...] | None = None,
    meta: dict | None = None,
) -> SimulationResult:
    """Exponentially decaying errors around a sinusoidal reference; φ steps at ``jumps``."""
    t = np.linspace(0.0, 5.0, samples)
    j = np.arange(1, n + 1)
    decay = np.exp(-rate * t)[:, None]
    q_d = np.sin(np.outer(t, j) * 0.8) * 0.5
    q = q_d + 0.3 * decay * np.cos(j)
    p = np.cos(np.outer(t, j)) * 0.2
    p_hat = p + 0.5 * decay * np.sin(j + 1.0)
    u_d = 2.0 * np.sin(np.outer(t, j))
    u = u_d + 3.0 * decay * np.cos(2.0 * j)
    H_o = 0.5 * np.sum((p_hat - p) ** 2, axis=1)
    H_e = 0.5 * np.sum((q - q_d) ** 2, axis=1) * 6.0
    jump_times = np.array([t[np.argmin(abs(t - tj))] for tj in jumps])
    phi = 1.0 + np.searchsorted(jump_times, t, side="right").astype(float)
    return SimulationResult(
        t=t,
        q=q,
        q_d=q_d,
        p=p,
        p_hat=p_hat,
        phi=phi,
        u=u,
        H_o=H_o,
        H_e=H_e,
        W=H_o + H_e,
        qdot=np.gradient(q, t, axis=0),
        u_o=np.zeros_like(u),
        u_d=u_d,
        jump_times=jump_times,
        joint_names=names if names is not None else tuple(f"j{i}" for i in range(1, n + 1)),
        meta=dict(meta or {}),
    )


def axis_by_title(fig, fragment: str):
    matches = [ax for ax in fig.axes if fragment in ax.get_title()]
    assert len(matches) == 1, [ax.get_title() for ax in fig.axes]
    return matches[0]


def labelled_lines(ax) -> list:
    """Lines with a user label (drops axvline's '_child…' lines)."""
    return [ln for ln in ax.get_lines() if not ln.get_label().startswith("_")]


def test_plot_tracking_two_joints_curves_and_scales():
    res = make_result(2, meta={"title": "Paper arm, κ = 1"})
    fig = plot_tracking(res)
    assert len(fig.axes) == 7
    assert fig.get_suptitle() == "Paper arm, κ = 1"

    ax = axis_by_title(fig, "Configuration")
    lines = ax.get_lines()
    assert [ln.get_label() for ln in lines] == ["j1", "j1 (q_d)", "j2", "j2 (q_d)"]
    np.testing.assert_array_equal(lines[0].get_ydata(), res.q[:, 0])
    np.testing.assert_array_equal(lines[3].get_ydata(), res.q_d[:, 1])
    assert lines[1].get_linestyle() == "--"
    assert "rad" in ax.get_ylabel()
    (legend,) = fig.legends  # joint colours + q / q_d line styles, shared by all panels
    assert [t.get_text() for t in legend.get_texts()] == ["j1", "j2", "q", "$q_d$"]

    ax = axis_by_title(fig, "Tracking error")
    assert ax.get_yscale() == "log"
    (line,) = ax.get_lines()
    np.testing.assert_allclose(line.get_ydata(), res.qe_norm)

    ax = axis_by_title(fig, "Momentum estimation")
    assert len(ax.get_lines()) == 2
    assert ax.get_yscale() == "log"  # the t = 0 error does not flatten the rest
    np.testing.assert_array_equal(ax.get_lines()[1].get_ydata(), np.abs(res.p_tilde[:, 1]))

    ax = axis_by_title(fig, "Storage")
    assert ax.get_yscale() == "log"
    assert "J" in ax.get_ylabel()
    lines = ax.get_lines()
    assert [ln.get_label() for ln in lines] == ["$H_o$", r"$\tilde H_e$", "$W$"]
    np.testing.assert_array_equal(lines[2].get_ydata(), res.W)
    np.testing.assert_array_equal(lines[0].get_ydata(), res.H_o)
    np.testing.assert_array_equal(lines[1].get_ydata(), res.H_e)
    # W (= H̃_e once H_o is small) is drawn over H̃_e, dashed, so H̃_e cannot hide it
    assert lines[2].get_zorder() > lines[1].get_zorder()
    assert lines[2].get_linestyle() == "--" and lines[1].get_linestyle() == "-"

    ax = axis_by_title(fig, "Applied input")
    assert "N·m" in ax.get_ylabel()
    np.testing.assert_array_equal(ax.get_lines()[0].get_ydata(), res.u[:, 0])

    ax = axis_by_title(fig, "nominal input")
    np.testing.assert_allclose(ax.get_lines()[1].get_ydata(), (res.u - res.u_d)[:, 1])

    ax = axis_by_title(fig, "Observer gain")
    step, marks = labelled_lines(ax)
    assert step.get_drawstyle() == "steps-post"
    np.testing.assert_array_equal(step.get_ydata(), res.phi)
    assert marks.get_label() == "jumps (3)"
    np.testing.assert_array_equal(marks.get_xdata(), res.jump_times)
    # the marker sits on φ just after each jump (φ = 2, 3, 4 here)
    np.testing.assert_array_equal(marks.get_ydata(), [2.0, 3.0, 4.0])
    assert len(ax.get_lines()) == 2 + res.n_jumps  # one vertical line per jump
    assert ax.get_xlabel() == "t [s]"


def test_plot_tracking_seven_joints_with_iss_bound_and_defaults():
    res = make_result(7, jumps=(), names=())
    res.meta["iss_bound"] = res.W[0] * np.exp(-0.5 * res.t) + 1e-3
    fig = plot_tracking(res)
    assert fig.get_suptitle() == "Position-only ISS tracking"
    ax = axis_by_title(fig, "Configuration")
    assert len(ax.get_lines()) == 14
    assert ax.get_lines()[12].get_label() == "joint 7"
    assert len(fig.legends[0].get_texts()) == 7 + 2
    assert len(axis_by_title(fig, "Momentum estimation").get_lines()) == 7
    lines = axis_by_title(fig, "Storage").get_lines()
    assert lines[-1].get_label() == "ISS bound (42)"
    assert lines[-1].get_linestyle() == ":"
    np.testing.assert_array_equal(lines[-1].get_ydata(), res.meta["iss_bound"])
    step, marks = axis_by_title(fig, "Observer gain").get_lines()
    np.testing.assert_array_equal(step.get_ydata(), res.phi)
    assert marks.get_label() == "jumps (0)"
    assert len(marks.get_xdata()) == 0


def test_plot_tracking_rejects_inconsistent_result():
    res = make_result(2)
    res.meta["iss_bound"] = np.ones(5)
    with pytest.raises(ConfigurationError, match="iss_bound"):
        plot_tracking(res)
    res = make_result(2)
    res.W = res.W[:-1]
    with pytest.raises(ConfigurationError, match="W"):
        plot_tracking(res)


def _min_dissipation(alpha: float, kp: float, kd: float = 10.0) -> float:
    """λ_min(QR_clQ)/λ_max(Q) of eq 35 for n = 1, T = D = 1."""
    Q = np.array([[kp, alpha * kp], [alpha * kp, 1.0 + alpha**2 * kp]])
    R = np.diag([alpha, 1.0 + kd])
    return np.linalg.eigvalsh(Q @ R @ Q).min() / np.linalg.eigvalsh(Q).max()


@pytest.fixture(scope="module")
def rate_grid():
    alpha = np.linspace(0.02, 0.5, 25)  # contains 0.1
    kp = np.linspace(1.0, 16.0, 31)  # contains 6
    rate = np.array([[_min_dissipation(a, k) for a in alpha] for k in kp])
    return alpha, kp, rate


def test_dissipation_map_levels_colourbar_and_marker(rate_grid):
    alpha, kp, rate = rate_grid
    fig = plot_dissipation_map(alpha, kp, rate, K_d=10, marker=(0.1, 6.0, 0.7294))
    ax = fig.axes[0]
    assert len(fig.axes) == 2  # map + colour bar
    assert "K_d" in ax.get_title() and "10" in ax.get_title()
    assert ax.get_xlabel() == r"$\alpha$" and ax.get_ylabel() == "$K_p$"
    filled = [c for c in ax.collections if isinstance(c, ContourSet) and c.filled]
    assert len(filled) == 1
    levels = filled[0].levels
    assert levels[0] == pytest.approx(rate.min()) and levels[-1] == pytest.approx(rate.max())
    assert levels[0] <= rate.min() and levels[-1] >= rate.max()
    (point,) = ax.get_lines()
    assert (point.get_xdata()[0], point.get_ydata()[0]) == (0.1, 6.0)
    texts = [t.get_text() for t in ax.texts]
    assert len(texts) == 1 and "0.7294" in texts[0]


def test_dissipation_map_interpolates_marker_value(rate_grid):
    alpha, kp, rate = rate_grid
    fig = plot_dissipation_map(alpha, kp, rate, marker=(0.1, 6.0))
    expected = f"{_min_dissipation(0.1, 6.0):.4g}"
    assert expected in fig.axes[0].texts[0].get_text()
    assert "K_d" not in fig.axes[0].get_title()


def test_dissipation_map_rejects_bad_input(rate_grid):
    alpha, kp, rate = rate_grid
    with pytest.raises(ConfigurationError, match="shape"):
        plot_dissipation_map(alpha, kp, rate.T)
    with pytest.raises(ConfigurationError, match="outside"):
        plot_dissipation_map(alpha, kp, rate, marker=(2.0, 6.0))
    with pytest.raises(ConfigurationError, match="monotonic"):
        plot_dissipation_map([0.1, 0.3, 0.2], kp, rate[:, :3])


def test_kappa_study_layout_curves_and_iss_bound():
    results = {}
    for kappa in (10.0, 1.0, 5.0):  # drawn in increasing κ whatever the order given
        res = make_result(2, rate=0.5 + 0.1 * kappa)
        res.meta["iss_bound"] = res.W[0] * np.exp(-0.3 * res.t) + 0.1 / kappa
        results[kappa] = res
    fig = plot_kappa_study(results)
    assert len(fig.axes) == 2 * 2 + 1
    assert "1, 5, 10" in fig.get_suptitle()

    ax_w = axis_by_title(fig, "storage function W")
    assert ax_w.get_yscale() == "log"
    labels = [ln.get_label() for ln in ax_w.get_lines()]
    assert labels == [
        "κ = 1",
        "ISS bound κ = 1",
        "κ = 5",
        "ISS bound κ = 5",
        "κ = 10",
        "ISS bound κ = 10",
    ]
    lines = ax_w.get_lines()
    np.testing.assert_array_equal(lines[2].get_ydata(), results[5.0].W)
    np.testing.assert_array_equal(lines[5].get_ydata(), results[10.0].meta["iss_bound"])
    assert lines[1].get_linestyle() == "--" and lines[0].get_linestyle() == "-"
    assert lines[0].get_color() == lines[1].get_color()

    left = [ax for ax in fig.axes if ax is not ax_w]
    for j in range(2):
        q_ax, p_ax = left[j], left[2 + j]
        assert [ln.get_label() for ln in q_ax.get_lines()] == ["$q_d$", "κ = 1", "κ = 5", "κ = 10"]
        np.testing.assert_array_equal(q_ax.get_lines()[0].get_ydata(), results[1.0].q_d[:, j])
        np.testing.assert_array_equal(q_ax.get_lines()[3].get_ydata(), results[10.0].q[:, j])
        assert f"j{j + 1}" in q_ax.get_ylabel()
        assert len(p_ax.get_lines()) == 3
        assert (q_ax.get_legend() is not None) == (j == 0)
        np.testing.assert_array_equal(p_ax.get_lines()[1].get_ydata(), results[5.0].p_tilde[:, j])


def test_kappa_study_seven_joints_without_bound_and_errors():
    results = {k: make_result(7, samples=101, rate=k) for k in (0.5, 2.0)}
    fig = plot_kappa_study(results, title="Panda κ study")
    assert fig.get_suptitle() == "Panda κ study"
    assert len(fig.axes) == 2 * 7 + 1
    ax_w = axis_by_title(fig, "storage function W")
    assert [ln.get_label() for ln in ax_w.get_lines()] == ["κ = 0.5", "κ = 2"]
    with pytest.raises(ConfigurationError):
        plot_kappa_study({})
    with pytest.raises(ConfigurationError, match="same number of joints"):
        plot_kappa_study({1.0: make_result(2), 2.0: make_result(3)})


def test_save_figure_writes_png_and_closes(tmp_path):
    fig = plot_tracking(make_result(2))
    num = fig.number
    assert num in plt.get_fignums()
    out = save_figure(fig, tmp_path / "tracking.png", dpi=60)
    assert out == tmp_path / "tracking.png"
    data = out.read_bytes()
    assert len(data) > 1000 and data[:8] == PNG_SIGNATURE
    assert num not in plt.get_fignums()


def test_save_figure_closes_on_failure(tmp_path):
    fig = plot_dissipation_map([0.0, 1.0], [0.0, 1.0], np.eye(2))
    num = fig.number
    with pytest.raises(IsstrackError, match="cannot write"):
        save_figure(fig, tmp_path / "missing" / "map.png")
    assert num not in plt.get_fignums()


def test_missing_matplotlib_gives_install_hint(monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    with pytest.raises(IsstrackError, match=r"pip install \"isstrack_pin\[plot\]\""):
        plot_tracking(make_result(2))


def _phi_height_ratio(fig) -> float:
    ax = axis_by_title(fig, "Observer gain")
    ratios = ax.get_subplotspec().get_gridspec().get_height_ratios()
    return ratios[-1] / ratios[0]


def test_plot_tracking_constant_phi_gets_a_thin_strip():
    jumping = plot_tracking(make_result(2))
    constant = plot_tracking(make_result(2, jumps=()))
    assert _phi_height_ratio(constant) < 0.5 * _phi_height_ratio(jumping)
    assert "constant, φ = 1" in axis_by_title(constant, "Observer gain").get_title()
    assert "constant" not in axis_by_title(jumping, "Observer gain").get_title()


def test_plot_units_follow_joint_kinds():
    res = make_result(2, meta={"joint_kinds": ("prismatic", "prismatic")})
    fig = plot_tracking(res)
    assert axis_by_title(fig, "Configuration").get_ylabel() == "q, $q_d$ [m]"
    assert axis_by_title(fig, "Applied input").get_ylabel() == "u [N]"
    assert "[m]" in axis_by_title(fig, "Tracking error").get_ylabel()
    assert "N·m" not in axis_by_title(fig, "nominal input").get_ylabel()
    mixed = make_result(2, meta={"joint_kinds": ("revolute", "prismatic")})
    fig = plot_tracking(mixed)
    assert axis_by_title(fig, "Applied input").get_ylabel() == "u [N·m | N]"
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert labels[:2] == ["j1 [rad, N·m]", "j2 [m, N]"]
    fig = plot_kappa_study({1.0: mixed, 2.0: mixed})
    ylabels = [ax.get_ylabel() for ax in fig.axes]
    assert "q [rad]\nj1" in ylabels and "q [m]\nj2" in ylabels
    with pytest.raises(ConfigurationError, match="joint_kinds"):
        plot_tracking(make_result(2, meta={"joint_kinds": ("revolute", "helical")}))


def test_kappa_study_coinciding_bounds_share_one_labelled_line():
    """When eq 42 gives the same bound for every κ, one line says so (three coinciding
    lines showed only the last one's colour); distinct bounds get distinct dash patterns."""
    results = {}
    for kappa in (1.0, 5.0, 10.0):
        res = make_result(2, rate=0.5 + 0.1 * kappa)
        res.meta["iss_bound"] = res.W[0] * np.exp(-0.3 * res.t) + 0.1
        results[kappa] = res
    ax_w = axis_by_title(plot_kappa_study(results), "storage function W")
    labels = [ln.get_label() for ln in ax_w.get_lines()]
    assert labels == ["κ = 1", "κ = 5", "κ = 10", "ISS bound (42), the same for κ = 1, 5, 10"]
    results[5.0].meta["iss_bound"] = results[5.0].meta["iss_bound"] * 1.005
    ax_w = axis_by_title(plot_kappa_study(results), "storage function W")
    assert ax_w.get_lines()[-1].get_label() == (
        "ISS bound (42), the same within 0.5 % for κ = 1, 5, 10"
    )
    np.testing.assert_array_equal(ax_w.get_lines()[-1].get_ydata(), results[1.0].meta["iss_bound"])
    results[10.0].meta["iss_bound"] = results[10.0].meta["iss_bound"] * 1.5  # 50 % apart
    ax_w = axis_by_title(plot_kappa_study(results), "storage function W")
    bounds = [ln for ln in ax_w.get_lines() if "ISS" in ln.get_label()]
    assert len(bounds) == 3
    assert (
        len(
            {
                str(ln.get_dashes() if hasattr(ln, "get_dashes") else ln._dash_pattern)
                for ln in bounds
            }
        )
        == 3
    )


def test_plot_tracking_adds_the_task_space_error_on_its_own_axis():
    res = make_result(2)
    e_x = 0.1 * np.exp(-res.t)
    fig = plot_tracking(res, task_error=e_x, task_frame="tool")
    assert len(fig.axes) == 8  # the tracking-error panel's twin
    ax = axis_by_title(fig, "Tracking error (25) and task-space error")
    twin = next(a for a in fig.axes if a is not ax and a.bbox.bounds == ax.bbox.bounds)
    [line] = twin.get_lines()
    np.testing.assert_array_equal(line.get_ydata(), e_x)
    assert line.get_label().endswith("tool") and twin.get_yscale() == "log"
    assert "[m]" in twin.get_ylabel()
    with pytest.raises(ConfigurationError, match="task_error must have shape"):
        plot_tracking(res, task_error=e_x[:-1])
