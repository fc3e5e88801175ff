"""The sample in one compiled call (isstrack_pin.control.compiled_sample): when the step uses
it, that it equals the general path sample for sample (and on a model with armature), that
its model check refuses a tree that disagrees with Pinocchio, and that every unusual sample
is handed to the general path, which raises the error that names it. The one-call path is
also a column of the sampled-step row of tests/test_twins.py (plain form to 1e-12)."""

from __future__ import annotations

import functools
import warnings

import numpy as np
import pinocchio as pin
import pytest

from isstrack_pin import kernels as _kernels
from isstrack_pin import load_robot
from isstrack_pin.control import sampled_step as sampled_step_module
from isstrack_pin.control.compiled_sample import CompiledSample, compiled_sample
from isstrack_pin.control.iss_controller import ISSTrackingController
from isstrack_pin.exceptions import ConfigurationError, ControllerError, SingularMassMatrixError
from isstrack_pin.trajectories import QuinticTrajectory, SinusoidTrajectory, Trajectory

TOL = 1e-12


@pytest.fixture(autouse=True)
def _compiled():
    assert _kernels.compiled(), "the test extra installs numba"


def _controller(model, traj=None, **options):
    if traj is None:  # (a sinusoid: the kernel evaluates it itself)
        traj = SinusoidTrajectory(model.neutral(), 0.2, 0.4, phase=np.linspace(0, 1, model.nv))
    return ISSTrackingController(model, traj, kappa=2.0, **options)


def _loop(model, one_call, monkeypatch, samples=200, h=2e-3, **options):
    """Rows (u, x_p, p̂, q̇̂, φ, jumps, margin, stiffness, ζ, gap) of a run on measured q that
    steps by 1 rad at a third (φ jumps then), with or without the one-call path."""
    with monkeypatch.context() as m:
        if not one_call:
            m.setattr(sampled_step_module, "compiled_sample", lambda step: None)
        ctrl = _controller(model, **options)
        n = model.nv
        c = model.neutral()
        rows = []
        ctrl.reset(0.0, c, phi0=0.0)  # outside C: jumps at the first sample
        for k in range(samples):
            t = k * h
            q = c + 0.2 * np.sin(np.linspace(0, 1, n) + 3 * t) + 1.0 * (k >= samples // 3)
            u = ctrl.step(t, q)
            assert (ctrl.sampled._one_call is not None) == one_call
            r = ctrl.last
            rows.append((u, ctrl.x_p.copy(), r.p_hat, r.qdot_hat, r.phi, r.jumps, r.flow_margin,
                         r.stiffness, r.loop_stiffness, r.prediction_gap))  # fmt: skip
    return rows


def _same(a_rows, b_rows):
    keys = ("u", "x_p", "p_hat", "qdot_hat", "phi", "jumps", "margin", "stiffness", "zeta", "gap")
    for k, (a, b) in enumerate(zip(a_rows, b_rows, strict=True)):
        for key, x, y in zip(keys, a, b, strict=True):
            scale = max(1.0, float(np.max(np.abs(y))))
            np.testing.assert_allclose(x, y, rtol=0, atol=TOL * scale, err_msg=f"{key} at {k}")


def test_panda_uses_one_call_and_equals_the_general_path(monkeypatch):
    """(The reference, a sinusoid, evaluated inside the kernel against the general path's
    Python evaluation of it.)"""
    model = load_robot("panda")
    sampled = _controller(model).sampled
    assert compiled_sample(sampled) is not None  # (it takes the law's reference arguments)
    assert sampled.law.kernel_reference(0.0, 0.1)[1].shape == (4, model.nv)
    fast = _loop(model, True, monkeypatch)
    general = _loop(model, False, monkeypatch)
    assert fast[0][5] > 0 and sum(r[5] for r in fast[1:]) > 0, "jumps at and after the start"
    _same(fast, general)


class _ShiftedSinusoid(SinusoidTrajectory):
    """A subclass with its own stacked evaluation (shifted by 0.01): the kernel must take
    the rows it is given, not the sinusoid's parameters."""

    def evaluate(self, t):
        q, v, a = super().evaluate(t)
        return q + 0.01, v, a

    def evaluate_stacked(self, *times):
        return Trajectory.evaluate_stacked(self, *times)


@pytest.mark.parametrize("kind", ["quintic", "sinusoid subclass"])
def test_other_references_are_given_to_the_kernel_and_equal_the_general_path(kind, monkeypatch):
    model = load_robot("panda")
    c = model.neutral()
    if kind == "quintic":
        traj = QuinticTrajectory(c, c + np.linspace(0.1, 0.4, model.nv), 0.0, 0.4)
    else:
        traj = _ShiftedSinusoid(c, 0.2, 0.4, phase=np.linspace(0, 1, model.nv))
    sampled = _controller(model, traj).sampled
    assert compiled_sample(sampled) is not None
    assert sampled.law.kernel_reference(0.0, 0.1)[1].size == 0  # rows given
    fast = _loop(model, True, monkeypatch, traj=traj)
    _same(fast, _loop(model, False, monkeypatch, traj=traj))


def test_a_model_with_armature_equals_the_general_path(monkeypatch):
    """M = the tree's M + diag(armature) (CRBA adds the armature; the tree pass does not)."""
    model = load_robot("ur5")
    model.model.armature[:] = np.linspace(0.05, 0.3, model.nv)
    assert compiled_sample(_controller(model).sampled) is not None
    _same(_loop(model, True, monkeypatch), _loop(model, False, monkeypatch))


def test_the_kernels_terms_are_the_models_own(get_model):
    """CompiledSample.terms (the kernel in mode TERMS_ONLY, what the set-up check compares):
    M and ∇V of the tree, and through the congruence r = Pθ, against CRBA and gravity."""
    for name in ("panda", "urdf_arm"):
        model = get_model(name)
        one = compiled_sample(_controller(model).sampled)
        assert one is not None
        for q in (model.neutral(), model.neutral() + np.linspace(-0.7, 0.9, model.nv)):
            M, grad_V = one.terms(q)
            M_own, grad_V_own = model.mass_matrix(q), model.potential_gradient(q)
            np.testing.assert_allclose(M, M_own, rtol=0, atol=TOL * np.abs(M_own).max())
            np.testing.assert_allclose(
                grad_V, grad_V_own, rtol=0, atol=TOL * 10 * np.abs(M_own).max()
            )


def test_reset_and_the_one_call_samples_call_no_other_kernel(monkeypatch):
    """A loop whose sample is one compiled call loads that kernel only (and the reference's):
    reset's initial state and the set-up check take no kernel of the general path (each costs
    a fresh process 10–40 ms to load, 30–75 s to compile on a first use). The initial state
    (φ(0) from p̂(0), here several jumps above 0) equals the kernels' own."""
    model = load_robot("panda")
    q0 = model.neutral()
    p_hat0 = np.linspace(-4.0, 3.0, model.nv)
    ctrl = _controller(model)
    ctrl.reset(0.0, q0, p_hat0=p_hat0)  # the kernels are loaded from here on
    x_ref, phi_ref = ctrl.observer.initial_state(ctrl.geometry(q0), p_hat0, q0)  # compiled
    assert phi_ref >= 3 * ctrl.observer.kappa
    reference = [ctrl.step(k * 1e-3, q0 + 1e-3 * k) for k in range(5)]

    def refuse(*args, name=""):
        raise AssertionError(f"{name} called")

    for name in _kernels.__all__:
        if name.endswith("_kernel") and name not in ("sample_kernel", "sinusoid_kernel"):
            monkeypatch.setattr(_kernels, name, functools.partial(refuse, name=name))
    ctrl = _controller(model)
    x_p = ctrl.reset(0.0, q0, p_hat0=p_hat0)
    assert ctrl.observer.phi == phi_ref
    np.testing.assert_allclose(x_p, x_ref, rtol=0, atol=TOL * np.abs(x_ref).max())
    for k, u_ref in enumerate(reference):
        u = ctrl.step(k * 1e-3, q0 + 1e-3 * k)
        np.testing.assert_allclose(u, u_ref, rtol=0, atol=TOL * np.abs(u_ref).max())
    assert isinstance(ctrl.sampled._one_call, CompiledSample)


def test_pinocchios_default_limits_are_checked_off_the_middle(monkeypatch):
    """A model built in code keeps Pinocchio's default limits, ±1.8e308 (their range
    overflows): the check's second configuration is then 0.4 off the middle, where the tree
    is compared with CRBA like anywhere else (a wrong mass there refuses the one-call path)."""
    model = load_robot("ur5")
    model.model.lowerPositionLimit[:] = -np.finfo(float).max
    model.model.upperPositionLimit[:] = np.finfo(float).max
    seen = []
    real_terms = CompiledSample.terms
    monkeypatch.setattr(
        CompiledSample, "terms", lambda self, q: seen.append(q) or real_terms(self, q)
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # (no overflow warning either)
        assert compiled_sample(_controller(model).sampled) is not None
    np.testing.assert_array_equal(seen[1], model.neutral() + 0.4)
    model.tree.links[2, 15] *= 1.001
    assert compiled_sample(_controller(model).sampled) is None


def test_a_tree_that_disagrees_with_pinocchio_is_not_used():
    model = load_robot("ur5")
    model.tree.links[2, 15] *= 1.001  # one body's mass, in the tree only
    assert compiled_sample(_controller(model).sampled) is None


@pytest.mark.parametrize(
    "options",
    [
        {"sampled_scheme": "heun"},
        {"geometry_prediction": "exact"},
        {"measurement_delay": 1},
    ],
)
def test_options_the_kernel_does_not_cover_take_the_general_path(options):
    """(A simulation, which never calls step(), never sets the one-call path up: no CRBA at
    extra configurations, tests/test_hybrid_integration.py.)"""
    ctrl = _controller(load_robot("panda"), **options)
    ctrl.reset(0.0, ctrl.model.neutral())
    ctrl.step(0.0, ctrl.model.neutral())
    assert ctrl.sampled._one_call is None


def test_models_without_a_tree_take_the_general_path(get_model):
    assert compiled_sample(_controller(get_model("paper_arm")).sampled) is None  # closed form
    for name in ("panda", "urdf_arm"):  # a tree; a tree in other coordinates (r = Pθ)
        assert isinstance(compiled_sample(_controller(get_model(name)).sampled), CompiledSample)


def test_the_paper_angles_on_a_urdf_arm_equal_the_general_path(get_model, monkeypatch):
    """urdf_arm: the 2-link URDF in the paper's absolute angles (r = Pθ): the kernel's
    congruence of the tree's terms against the model's own, sample for sample."""
    model = get_model("urdf_arm")
    fast = _loop(model, True, monkeypatch)
    assert sum(r[5] for r in fast) > 1
    _same(fast, _loop(model, False, monkeypatch))


def test_unusual_samples_raise_the_general_paths_errors():
    model = load_robot("panda")
    ctrl = _controller(model)
    q = model.neutral()
    ctrl.reset(0.0, q)
    ctrl.step(0.0, q)
    with pytest.raises(ConfigurationError, match="NaN or inf"):
        ctrl.step(1e-3, np.full(model.nv, np.nan))
    with pytest.raises(ControllerError, match="increasing finite times"):
        ctrl.step(-1.0, q)
    u_list = ctrl.step(1e-3, list(q))  # not an ndarray: converted by the general path
    assert np.all(np.isfinite(u_list))
    # φ that would need more jumps than the observer allows: the general path names it
    ctrl.observer.set_state(x_p=np.full(model.nv, 1e200))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(ControllerError):
            ctrl.step(2e-3, q)


def test_a_singular_mass_matrix_is_named(monkeypatch):
    model = load_robot("ur5")
    ctrl = _controller(model)
    q = model.neutral()
    ctrl.reset(0.0, q)
    ctrl.step(0.0, q)
    model.tree.links[:, 15:] = 0.0  # massless bodies: M = 0, in the tree and in Pinocchio
    for i in range(1, model.model.njoints):
        model.model.inertias[i] = pin.Inertia.Zero()
    with pytest.raises(SingularMassMatrixError, match="not positive definite"):
        ctrl.step(1e-3, q + 0.01)  # (a new q: the controller keeps the geometry at q)


@pytest.mark.parametrize(
    "options",
    [{}, {"geometry_prediction": "exact"}, {"sampled_scheme": "heun", "kappa": 50.0, "K_d": 1.0}],
    ids=["one call", "general path", "heun"],
)
def test_the_loop_warnings_point_at_the_callers_line(options):
    """Each path's stiffness warning names the line that called step() (its stack level
    counts the step's own frames)."""
    model = load_robot("panda")
    kw = {"K_d": 400.0, **options}
    ctrl = ISSTrackingController(model, SinusoidTrajectory(model.neutral(), 0.3, 0.5), **kw)
    ctrl.reset(0.0, model.neutral())
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for k in range(3):
            ctrl.step(k * 0.005, model.neutral())
    assert caught, "the loop is too stiff at 200 Hz: it warns"
    assert {w.filename for w in caught} == {__file__}


def _recording(calls):
    """A ``compiled_sample`` whose one-call objects append each kernel call's q to ``calls``."""
    one = sampled_step_module.compiled_sample

    def recording(step):
        found = one(step)
        if found is not None:
            kernel = found._kernel
            found._kernel = lambda *a: calls.append(a[2]) or kernel(*a)
        return found

    return recording


def test_strided_and_read_only_measurements_take_the_one_call_path(monkeypatch):
    """A q that is a column of a log or a read-only buffer is copied into the layout the kernel
    is compiled for (no second compilation mid-loop), and gives the same torques."""
    model = load_robot("panda")
    n = model.nv
    calls = []
    monkeypatch.setattr(sampled_step_module, "compiled_sample", _recording(calls))
    runs = []
    for layout in ("contiguous", "strided", "read-only"):
        ctrl = _controller(model)
        ctrl.reset(0.0, model.neutral())
        log = np.ascontiguousarray(model.neutral()[:, None] + 0.01 * np.arange(3))  # (n, 3)
        us = []
        for k in range(3):
            q = np.ascontiguousarray(log[:, k])
            if layout == "strided":
                q = log[:, k]
                assert not q.flags.c_contiguous
            elif layout == "read-only":
                q.flags.writeable = False
            before = len(calls)
            us.append(ctrl.step(1e-3 * k, q))
            assert len(calls) == before + 1, "the sample took the one-call path"
            sent = calls[-1]
            assert sent.flags.c_contiguous and sent.flags.writeable and sent.shape == (n,)
        runs.append(np.array(us))
    assert len(_kernels.sample_kernel.signatures) == 1
    np.testing.assert_array_equal(runs[1], runs[0])
    np.testing.assert_array_equal(runs[2], runs[0])


def test_samples_alternating_with_the_general_path_equal_it(monkeypatch):
    """A q given as a list takes the general path (the one-call path takes float64 arrays):
    alternating the two, each one-call sample reads the general path's memory (its geometry
    for the extrapolation of ∂T⁻¹/∂q, its flows and torque) and the run equals the general
    path's alone."""
    model = load_robot("panda")
    n = model.nv
    c = model.neutral()
    calls = []
    counting = _recording(calls)
    runs = []
    for alternate in (True, False):
        with monkeypatch.context() as m:
            m.setattr(
                sampled_step_module, "compiled_sample", counting if alternate else lambda s: None
            )
            ctrl = _controller(model)
            ctrl.reset(0.0, c)
            calls.clear()  # (reset's warm-up runs the kernel on a scratch copy)
            rows = []
            for k in range(60):
                q = c + 0.2 * np.sin(np.linspace(0, 1, n) + 3e-3 * k * 7)
                u = ctrl.step(2e-3 * k, q.tolist() if alternate and k % 2 else q)
                rows.append((u, ctrl.x_p.copy(), ctrl.last.p_hat, ctrl.last.qdot_hat))
            runs.append(rows)
            if alternate:
                assert len(calls) == 30, "every other sample took the one-call path"
    for k, (a, b) in enumerate(zip(*runs, strict=True)):
        for x, y in zip(a, b, strict=True):
            np.testing.assert_allclose(x, y, rtol=0, atol=TOL * max(1.0, np.abs(y).max()),
                                       err_msg=f"sample {k}")  # fmt: skip


@pytest.mark.parametrize("n", [1, 2, 7])
def test_the_memory_sets_tile_their_arena_in_the_documented_order(n):
    """:func:`memory_set`'s eleven views are the two rows of the arena cut end to end (no
    overlap, no gap, :func:`memory_size` long), with the shapes its docstring gives, and they
    are views: what the kernel writes into them is what Python reads back; its Python form
    (what CompiledSample calls) cuts the same views."""
    from isstrack_pin.kernels.sampled_step import memory_set, memory_size

    size = memory_size(n)
    memory = np.arange(2.0 * size).reshape(2, size)
    shapes = [(n,)] * 6 + [(2, n), (n, n), (n, n), (2, n, n), (n, n, n)]
    for k in (0, 1):
        views = memory_set(memory, k, n)
        assert [v.shape for v in views] == shapes
        np.testing.assert_array_equal(np.concatenate([v.ravel() for v in views]), memory[k])
        views[10][-1, -1, -1] = -1.0
        assert memory[k, -1] == -1.0
        for mine, its in zip(memory_set.py_func(memory, k, n), views, strict=True):
            assert np.shares_memory(mine, its) and mine.shape == its.shape  # the same views
            np.testing.assert_array_equal(mine, its)
