"""The table of twins: each formula's plain numpy form and its compiled twin in
isstrack_pin.kernels, checked against each other to 1e-12 (relative, with a floor of 1) on the
example robots and random chains (a 20-DOF one takes the kernels' BLAS branch above 16 DOF).

The table drives the tests: a compiled kernel in isstrack_pin.kernels without a row fails
(:func:`test_every_compiled_kernel_has_a_row`), a row's kernel module must be named after its
plain module, and the batched plain forms (the recorder's) equal the per-sample ones. How the
plain forms themselves are checked against the paper is in tests/test_law.py.
"""

from __future__ import annotations

import importlib
import pkgutil
import threading
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import pytest
from conftest import random_chain, random_tree
from test_sampled_step import MODELS as STEP_MODELS
from test_sampled_step import _measurements as step_measurements
from test_sampled_step import _run as run_steps

import isstrack_pin.kernels
from isstrack_pin import kernels as _kernels
from isstrack_pin import load_robot, reparametrize
from isstrack_pin.control.iss_controller import ISSTrackingController
from isstrack_pin.geometry.momentum import (
    MomentumGeometry,
    geometry_from_terms,
    momentum_factors,
    stacked_geometry,
)
from isstrack_pin.geometry.prediction import predicted_geometry
from isstrack_pin.kernels import law as law_kernels
from isstrack_pin.kernels import prediction as prediction_kernels
from isstrack_pin.kernels import reparametrize as reparametrize_kernels
from isstrack_pin.models.base import ModelTerms
from isstrack_pin.models.robots import TESTED_ROBOTS
from isstrack_pin.trajectories import SinusoidTrajectory

TOL = 1e-12
#: the example robots and random ones: "chain20" (20 DOF, the kernels' BLAS branch),
#: "tree12" (a branching tree), "damped_input" (constant D0 ≠ 0, G0 ≠ I); and for the change
#: of coordinates only, "reparam20", a 20-DOF chain in coordinates θ, r = Pθ (its M is too
#: badly conditioned, cond ≈ 1e5, for two eigensolvers to agree on T to 1e-12)
MODELS = (
    *TESTED_ROBOTS, "two_link_vertical", "paper_arm", "urdf_arm", "damped_input", "chain20",
    "tree12",
)  # fmt: skip
_RANDOM: dict = {}


def _model(name, get_model):
    if name not in _RANDOM:
        if name == "chain20":
            _RANDOM[name] = random_chain(7, 20)
        elif name == "tree12":
            tree = random_tree(5, 12)
            tree.model.lowerPositionLimit[:] = -np.inf  # configurations in [-π, π]
            tree.model.upperPositionLimit[:] = np.inf
            _RANDOM[name] = tree
        elif name == "reparam20":
            rng = np.random.default_rng(9)
            _RANDOM[name] = reparametrize(
                random_chain(8, 20), np.eye(20) + 0.3 * np.tril(rng.standard_normal((20, 20)), -1)
            )
        elif name == "damped_input":
            rng = np.random.default_rng(3)
            G0 = np.eye(6) + 0.2 * rng.standard_normal((6, 6))
            _RANDOM[name] = load_robot("ur5", damping=np.linspace(0.5, 2.0, 6), input_matrix=G0)
        else:
            return get_model(name)
    return _RANDOM[name]


def _close(a, b, what):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    scale = max(1.0, float(np.abs(b).max()))
    np.testing.assert_allclose(a, b, rtol=0, atol=TOL * scale, err_msg=what)


def _controller(model):
    n = model.nv
    traj = SinusoidTrajectory(model.neutral(), 0.3, 0.4, phase=np.linspace(0, 1, n))
    return ISSTrackingController(
        model, traj, alpha=0.2, K_p=np.diag(np.linspace(2, 8, n)), K_d=7.0, kappa=3.0
    )


def _plain_geometry(terms: ModelTerms) -> MomentumGeometry:
    lam, U, Ut, T, T_inv, dT_inv = momentum_factors(terms.M, terms.dM)
    return MomentumGeometry(terms, T, T_inv, dT_inv, lam, U, None, Ut)


def _built_by_the_kernel(g: MomentumGeometry) -> bool:
    """Whether the geometry kernel set X (the plain form leaves the slot for first use)."""
    try:
        MomentumGeometry.X.__get__(g, MomentumGeometry)  # the slot itself, not __getattr__
    except AttributeError:
        return False
    return True


def _states(model, name, sample_q, k=3):
    """(q, compiled geometry, plain geometry, x_p, φ, t) at k seeded configurations."""
    rng = np.random.default_rng(len(name))
    out = []
    for q in sample_q(model, name, k=k, salt=3):
        terms = model.terms(q)
        g = geometry_from_terms(terms)
        assert _built_by_the_kernel(g), "the compiled twin built the geometry"
        n = model.nv
        out.append((q, g, _plain_geometry(terms), rng.uniform(-1, 1, n), rng.uniform(0, 30),
                    float(rng.uniform(0, 5))))  # fmt: skip
    return out


# -- the rows' checks: (model, name, sample_q) with the compiled twins on ---------------------
def check_geometry(model, name, sample_q):
    """geometry_kernel, and geometry_warm started from a nearby configuration's U (the last
    sample's, in a loop) and from the previous state's (any orthonormal start)."""
    from isstrack_pin.geometry.tree_geometry import geometry_at, tree_geometry
    from isstrack_pin.kernels.kinematic_tree import tree_state_terms
    from isstrack_pin.kernels.momentum import geometry_tree_to, geometry_warm
    from isstrack_pin.models.kinematic_tree import STATE_ABOVE

    U_before = None
    for q, g, gp, *_ in _states(model, name, sample_q):
        terms = g.terms
        M, dM = terms.M, np.ascontiguousarray(terms.dM)
        near = model._terms(q + 1e-3 * np.cos(np.arange(model.nv)))
        U_near = _kernels.geometry_kernel(near.M, np.ascontiguousarray(near.dM))[1]
        for W in (np.empty((0, 0)), U_near, U_before if U_before is not None else U_near):
            lam, U, F, X, s = geometry_warm(M, dM, W)
            _close(lam, gp.eigenvalues, "eigenvalues")
            _close(F[1], gp.T, "T")
            _close(F[2], gp.T_inv, "T_inv")
            _close(U @ X @ U.T, gp.dT_inv, "dT_inv")
            _close(F[0], U.T, "U^T")
            _close(s, np.sqrt(gp.eigenvalues), "s")
            _close(U.T @ U, np.eye(model.nv), "U orthonormal")
        U_before = U
        lam, U, F, X, s = _kernels.geometry_kernel(M, dM)
        _close(U @ np.diag(lam) @ U.T, M, "geometry_kernel's eigenbasis")
        if _tree_model(model) is model:  # from the tree's state, ∂M/∂q never formed
            t = model.tree
            *_, S, Y, F_tree = tree_state_terms(
                q, t.links, t.parents, t.prismatic, t.ancestor, t.gravity
            )  # fmt: skip
            X_tree = np.empty_like(X)
            lam, U, F, s = geometry_tree_to(X_tree, M, S, Y, F_tree, t.parents, U_near)
            _close(lam, gp.eigenvalues, "eigenvalues of geometry_tree_to")
            _close(F[1], gp.T, "T of geometry_tree_to")
            _close(F[2], gp.T_inv, "T_inv of geometry_tree_to")
            _close(U @ X_tree @ U.T, gp.dT_inv, "dT_inv of geometry_tree_to")
            # the general path's (above STATE_ABOVE joints from the state its terms carry)
            state = t.mass_terms_and_state(q)[3]
            assert (terms.tree_state is not None) == (model.nv > STATE_ABOVE)
            X_general = np.empty_like(X)
            lam, U, F, s = _kernels.geometry_tree_kernel(X_general, M, *state)
            _close(lam, gp.eigenvalues, "eigenvalues of geometry_tree_kernel")
            _close(U @ X_general @ U.T, gp.dT_inv, "dT_inv of geometry_tree_kernel")
        one = tree_geometry(model)  # terms and geometry in one call, up to 16 joints
        if model._tree_arguments() is not None:
            assert (one is not None) == (model.nv <= STATE_ABOVE), "one call up to 16 joints"
        if one is not None:  # (above 16 joints, T from the tree's M and CRBA's differ by 2e-12)
            g1 = one(q)
            for key, x, y in (("M", g1.terms.M, M), ("dM", g1.terms.dM, terms.dM),
                              ("∇V", g1.terms.grad_V, terms.grad_V),
                              ("∂∇V/∂q", g1.terms.grad_V_jac, terms.grad_V_jac),
                              ("eigenvalues", g1.eigenvalues, gp.eigenvalues), ("T", g1.T, gp.T),
                              ("T_inv", g1.T_inv, gp.T_inv), ("dT_inv", g1.dT_inv, gp.dT_inv),
                              ("U orthonormal", g1.U.T @ g1.U, np.eye(model.nv)),
                              ("factors", g1.factors, np.stack([g1.U.T, g1.T, g1.T_inv])),
                              ("s", g1.s, np.sqrt(gp.eigenvalues))):  # fmt: skip
                _close(x, y, f"{key} of tree_geometry_to")
            g2 = geometry_at(model, q)
            assert (g2.terms.tree_state is None) == (one is not None), "geometry_at's route"
            _close(g2.dT_inv, gp.dT_inv, "dT_inv of geometry_at")


def check_flow_margin(model, name, sample_q):
    from isstrack_pin.kernels._linalg import eig_rows3_to
    from isstrack_pin.kernels.observer import flow_margin_rows_to, flow_margin_to

    ctrl = _controller(model)
    v_before = None
    for q, g, gp, x_p, phi, _ in _states(model, name, sample_q):
        p_hat = x_p + phi * q
        want = ctrl.observer.flow_margin_plain(gp, p_hat, phi)
        got = _kernels.flow_margin_kernel(g.X, g.factors, g.s, p_hat, phi, 3.0)
        _close(got, want, "flow margin")
        got = _kernels.state_flow_margin_kernel(g.X, g.factors, g.s, x_p, q, phi, 3.0)
        _close(got, want, "flow margin at the state")
        # warm-started (the sampled step's): from no vector, its own, another state's
        n = model.nv
        V, Ms, v = np.empty((2, n)), np.empty((2, n, n)), np.empty(n)
        args = (V, Ms, g.X, g.factors, g.s, p_hat, phi, 3.0)
        _close(flow_margin_to(*args, np.empty(0), v), want, "flow margin, kept vector")
        for start in (v.copy(), v_before if v_before is not None else v[::-1].copy()):
            _close(flow_margin_to(*args, start, np.empty(n)), want, "flow margin, warm")
        v_before = v
        # from the sampled step's one pass over X (its rows for the law beside it), at two φ
        Ut, T = g.factors[0], g.factors[1]
        w = T @ p_hat
        R_w, R_d, R_p, N_w = (np.empty((n, n)) for _ in range(4))
        N_w[:] = 0.0
        eig_rows3_to(R_d, R_p, R_w, N_w, g.X, Ut @ q, Ut @ p_hat, Ut @ w, w)
        for R, vec in ((R_d, Ut @ q), (R_p, Ut @ p_hat), (R_w, Ut @ w)):
            _close(R, np.einsum("iab,b->ia", g.X, vec), "eig_rows3_to's rows")
        _close(N_w, np.einsum("i,iab->ab", w, g.X), "eig_rows3_to's sum")
        for k in (0.0, 2.0):
            want_k = ctrl.observer.flow_margin_plain(gp, p_hat, phi + k)
            got = flow_margin_rows_to(np.empty((n, n)), R_w, N_w, g.factors, g.s, phi + k, 3.0,
                                      np.empty(0), np.empty(0))  # fmt: skip
            _close(got, want_k, "flow margin from the rows")


def check_law(model, name, sample_q):
    """law_kernel at the sample, and law_to's second input form (and law_sum_to's, with Ñ):
    the predicted geometry with ∂T⁻¹/∂q extrapolated between two eigenbases (the sampled
    step's mid-period law)."""
    ctrl = _controller(model)
    law = ctrl.law
    states = _states(model, name, sample_q)
    for k, (q, g, gp, x_p, phi, t) in enumerate(states):
        Qd = ctrl.trajectory.evaluate_stacked(t)
        r = law.kernel(Qd, q, x_p, phi, g)
        want = law.plain(gp, q, x_p, phi, ctrl.trajectory.evaluate(t))
        fields = ("u", "u_o", "xp_dot", "p_hat", "p_d", "q_e", "p_e", "y_e")
        for row, key in enumerate(fields):
            _close(r[row], getattr(want, key), key)
        _close(r[8, 0], want.H_e, "H_e")
        u, xp_dot = law.evaluate(t, q, x_p, phi, g)  # the sinusoid evaluated in the kernel
        assert law._ref.shape == (4, model.nv), "the evaluation's kernel formed the reference"
        _close(u, want.u, "u (reference in the kernel)")
        _close(xp_dot, want.xp_dot, "xp_dot (reference in the kernel)")
        # the extrapolated form, against the plain law at predicted_geometry
        prev = states[k - 1][1]
        c, dq = 0.7, 0.05 * np.sin(np.arange(model.nv) + k)
        H = model.potential_hessian(q)
        dT = gp.dT_inv + c * (gp.dT_inv - states[k - 1][2].dT_inv)
        g_mid = predicted_geometry(gp, dq, H, dT)
        want = law.plain(g_mid, q + dq, x_p, phi, ctrl.trajectory.evaluate(t))
        n = model.nv
        out = np.empty((9, n))
        V = np.empty((law_kernels.LAW_VECTORS, n))
        Ms = np.empty((law_kernels.LAW_MATRICES, n, n))
        C = law.constants(g.terms)
        law_kernels.law_to(
            out, V, Ms, g_mid.T, g_mid.T_inv, g.X, g.Ut, prev.X, prev.Ut, c, C, q + dq, x_p,
            Qd[0], Qd[1], Qd[2], g_mid.grad_V, phi, law.gains.alpha, law.undamped,
            law.unit_input,
        )  # fmt: skip
        for row, key in enumerate(fields):
            _close(out[row], getattr(want, key), f"{key} (extrapolated ∂T⁻¹/∂q)")
        # with the prediction's Ñ = Σᵢ δqᵢ X[i] added in the same pass over X; then with that
        # pass made by the caller (the sampled step's, beside the margin's): its rows in Ms
        N = np.ones((n, n))
        no_eig = np.empty((0, 0, 0))
        for rows_given in (False, True):
            if rows_given:
                Ms[0] = np.einsum("iab,b->ia", g.X, g.Ut @ Qd[1])
                Ms[1] = np.einsum("iab,b->ia", g.X, g.Ut @ (x_p + phi * (q + dq)))
                out[:] = np.nan
            law_kernels.law_sum_to(
                out, V, Ms, g_mid.T, g_mid.T_inv, g.X, g.Ut, prev.X, prev.Ut, c, C, q + dq,
                x_p, Qd[0], Qd[1], Qd[2], g_mid.grad_V, phi, law.gains.alpha, law.undamped,
                law.unit_input, dq, N, rows_given, no_eig,
            )  # fmt: skip
            what = "law_sum_to, rows given" if rows_given else "law_sum_to"
            for row, key in enumerate(fields):
                _close(out[row], getattr(want, key), f"{key} ({what})")
            # (given rows: N is the caller's, and law_sum_to leaves it as it was)
            _close(N, 1.0 + np.einsum("i,iab->ab", dq, g.X), f"N + Ñ ({what})")
        # T and T⁻¹ at q + δq given in M's eigenbasis instead (predicted_eig_to's form): the
        # matrices passed are NaN, so a product that read them would show
        T_eig = np.empty((4, n, n))
        prediction_kernels.predicted_eig_to(
            T_eig, np.empty(n), np.einsum("i,iab->ab", dq, g.X), g.X, g.U, g.Ut, g.grad_V,
            H, dq, g.s, True,
        )  # fmt: skip
        nan = np.full((n, n), np.nan)
        law_kernels.law_sum_to(
            out, V, Ms, nan, nan, g.X, g.Ut, prev.X, prev.Ut, c, C, q + dq, x_p, Qd[0],
            Qd[1], Qd[2], g_mid.grad_V, phi, law.gains.alpha, law.undamped, law.unit_input,
            np.empty(0), np.empty((0, 0)), False, T_eig,
        )  # fmt: skip
        for row, key in enumerate(fields):
            _close(out[row], getattr(want, key), f"{key} (T, T⁻¹ in M's eigenbasis)")


def check_prediction(model, name, sample_q):
    for k, (q, g, gp, *_) in enumerate(_states(model, name, sample_q)):
        n = model.nv
        dq = 0.03 * np.cos(np.arange(n) + k)
        H = model.potential_hessian(q)
        want = predicted_geometry(gp, dq, H)
        N_formed = np.einsum("i,iab->ab", dq, g.X)  # Ñ = Σᵢ δqᵢ X[i], as law_sum_to forms it
        # √λ given (above 16 DOF: the two stacked products) or not (the four), Ñ formed here
        # or given
        for s, formed in ((g.s, False), (np.empty(0), False), (g.s, True)):
            T_m, T_inv_m, grad_V_m = np.empty((n, n)), np.empty((n, n)), np.empty(n)
            N = N_formed.copy() if formed else np.full((n, n), np.nan)
            prediction_kernels.predicted_to(
                T_m, T_inv_m, grad_V_m, N, np.empty((n, n)), g.X, g.U, g.Ut, g.T, g.T_inv,
                g.grad_V, H, dq, s, formed,
            )  # fmt: skip
            _close(T_m, want.T, f"T(q + δq) (s: {s.shape}, formed: {formed})")
            _close(T_inv_m, want.T_inv, "T⁻¹(q + δq)")
            _close(grad_V_m, want.grad_V, "∇V(q + δq)")
        # in M's eigenbasis (the law applies them from there above 16 DOF), Ñ formed or given
        for formed in (False, True):
            T_eig, grad_V_m = np.empty((4, n, n)), np.empty(n)
            N = N_formed.copy() if formed else np.full((n, n), np.nan)
            prediction_kernels.predicted_eig_to(
                T_eig, grad_V_m, N, g.X, g.U, g.Ut, g.grad_V, H, dq, g.s, formed
            )  # fmt: skip
            _close(T_eig[0], g.U, "U")
            _close(T_eig[1], g.Ut, "Uᵀ")
            _close(g.U @ T_eig[2] @ g.Ut, want.T, f"U (UᵀT(q + δq)U) Uᵀ (formed: {formed})")
            _close(g.U @ T_eig[3] @ g.Ut, want.T_inv, "U (UᵀT⁻¹(q + δq)U) Uᵀ")
            _close(grad_V_m, want.grad_V, "∇V(q + δq), in the eigenbasis form")


def check_sampled_step(model, name, sample_q, monkeypatch):
    """A short loop (tests/test_sampled_step.py's measurements: a step of q that makes φ jump
    at the start and later, a sample period that changes once), both backends, both schemes
    (Heun's and the exponential one), with and without torque limits that clip."""
    for scheme in ("heun", "exponential"):
        for step in (0.3, -0.3, 1.0, -1.0, 2.0, -2.0, 3.0, -3.0):
            times, qs = step_measurements(model, 40, 2e-3, step)
            plain = run_steps(model, times, qs, "expand", 0, False, monkeypatch, scheme=scheme)
            if sum(r[5] for r in plain[1:]) > 0:
                break
        assert plain[0][5] > 0 and sum(r[5] for r in plain[1:]) > 0, "jumps at and after start"
        limits = 0.5 * np.max(np.abs([r[0] for r in plain]), axis=0)  # clips some samples
        # the exponential scheme on a kinematic tree runs a whole sample in one kernel call
        paths = [False]
        if scheme == "exponential" and _tree_model(model) is model:
            paths.append(True)
        for lim in (None, limits) if scheme == "exponential" else (None,):
            plain = run_steps(model, times, qs, "expand", 0, False, monkeypatch, lim, scheme)
            for one_call in paths:
                fast = run_steps(
                    model, times, qs, "expand", 0, True, monkeypatch, lim, scheme, one_call
                )
                what = ("u", "x_p", "p_hat", "qdot_hat", "phi", "jumps", "flow_margin",
                        "stiffness")  # fmt: skip
                for k, (a, b) in enumerate(zip(fast, plain, strict=True)):
                    for key, x, y in zip(what, a, b, strict=True):
                        _close(x, y, f"{scheme} {key} at sample {k} (limits {lim is not None}, "
                               f"one call {one_call})")  # fmt: skip


def _tree_model(model):
    base = getattr(model, "base", model)
    return base if getattr(base, "tree", None) is not None else None


def check_kinematic_tree(model, name, sample_q):
    """M, ∂M/∂q and ∂∇V/∂q from one pass of the tree against Pinocchio's route: CRBA, the n
    Coriolis matrices (∂M/∂q_k = C(q, e_k) + C(q, e_k)ᵀ), the gravity derivatives; and
    Uᵀ(∂M/∂q_k)U from the tree's state against the Coriolis route's."""
    from isstrack_pin.geometry.tree_geometry import tree_geometry
    from isstrack_pin.kernels.kinematic_tree import (
        rotated_mass_derivatives_to,
        tree_model_terms,
        tree_state_terms,
    )
    from isstrack_pin.models.kinematic_tree import STATE_ABOVE

    base = _tree_model(model)
    for q in sample_q(base, name, k=3, salt=4):
        M, dM, H = base.tree.mass_terms(q)
        _close(M, pin.crba(base.model, base.data, q), "M")
        _close(dM, base._dM(q), "dM")
        _close(H, base._potential_hessian(q), "∂∇V/∂q")
        t = base.tree  # tree_terms: the same and ∇V, against Pinocchio's generalized gravity
        M2, dM2, H2, grad_V = _kernels.tree_terms_kernel(
            q, t.links, t.parents, t.prismatic, t.ancestor, t.gravity
        )
        for key, x, y in (("M", M2, M), ("dM", dM2, dM), ("∂∇V/∂q", H2, H)):
            _close(x, y, f"{key} of tree_terms")
        _close(grad_V, pin.computeGeneralizedGravity(base.model, base.data, q), "∇V")
        # without ∂M/∂q: its rotation by any orthonormal U from the tree's state
        M3, H3, grad_V3, S, Y, F = tree_state_terms(
            q, t.links, t.parents, t.prismatic, t.ancestor, t.gravity
        )  # fmt: skip
        for key, x, y in (("M", M3, M), ("∂∇V/∂q", H3, H), ("∇V", grad_V3, grad_V)):
            _close(x, y, f"{key} of tree_state_terms")
        M4, dM4, H4, state = t.mass_terms_and_state(q)  # mass_derivatives_and_state
        for key, x, y in (("M", M4, M), ("dM", dM4, dM), ("∂∇V/∂q", H4, H), ("S", state.S, S),
                          ("Y", state.Y, Y), ("F", state.F, F)):  # fmt: skip
            _close(x, y, f"{key} of mass_terms_and_state")
        n = base.nv
        U = np.linalg.qr(np.random.default_rng(n).normal(size=(n, n)))[0]
        s = np.linspace(0.5, 2.0, n)
        X = np.empty((n, n, n))
        rotated_mass_derivatives_to(X, S, Y, F, t.parents, U, s)
        dM_ref = base._dM(q)  # Pinocchio's Coriolis route
        _close(X * (s[:, None] + s[None, :]), U.T @ dM_ref @ U, "rotated ∂M/∂q")
    args = model._tree_arguments()  # the model's own terms (armature; P for coordinates θ)
    for q in sample_q(model, name, k=2, salt=5) if args is not None else ():
        terms = model.terms(q)
        want = (terms.M, terms.dM, terms.grad_V_jac, terms.grad_V)
        got = tree_model_terms(q, *args)
        for key, x, y in zip(("M", "dM", "∂∇V/∂q", "∇V"), got, want, strict=True):
            _close(x, y, f"{key} of tree_model_terms")
    if args is not None and model.nv <= STATE_ABOVE:  # the recorder's, all samples in one call
        Q = np.array(sample_q(model, name, k=3, salt=6))
        stacked = tree_geometry(model).stacked_terms(np.asfortranarray(Q))  # (not C-ordered)
        for k, q in enumerate(Q):
            terms = model.terms(q)
            for key in ("q", "M", "dM", "grad_V_jac", "grad_V", "G0", "D0", "G0_inv"):
                _close(getattr(stacked, key)[k], getattr(terms, key), f"{key} of stacked_terms")


def check_reparametrize(model, name, sample_q):
    """The congruences of r = Pθ in one kernel call against numpy: with ∂M/∂r given, with the
    Coriolis matrices instead, and fused with the tree's pass."""
    base, P, PT = model.base, model.P, model.P.T
    for q in sample_q(model, name, k=3, salt=4):
        r = P @ q
        M_r = base.mass_matrix(r)
        C_r = base._coriolis_stack(r)
        grad_V_r = base.potential_gradient(r)
        H_r = base._potential_hessian(r)
        want = (PT @ M_r @ P, model._transform_dM(C_r + C_r.transpose(0, 2, 1)), PT @ grad_V_r,
                PT @ H_r @ P)  # fmt: skip
        for coriolis, D in ((True, C_r), (False, C_r + C_r.transpose(0, 2, 1))):
            got = reparametrize_kernels.congruence_kernel(P, M_r, D, grad_V_r, coriolis, H_r)
            for key, x, y in zip(("M", "dM", "∇V", "∂∇V/∂θ"), got, want, strict=True):
                _close(x, y, f"{key} (coriolis={coriolis})")
        if base.tree is not None:
            got = base._congruent_terms(r, P)
            for key, x, y in zip(("M", "dM", "∇V", "∂∇V/∂θ"), got, want, strict=True):
                _close(x, y, f"{key} (fused with the tree)")


def check_sinusoid(model, name, sample_q):
    traj = _controller(model).trajectory
    times = np.array([0.0, 0.37, 2.5])
    got = _kernels.sinusoid_kernel(traj.kernel_parameters, times)
    _close(got, np.vstack([np.stack(traj.evaluate(t)) for t in times]), "q_d, q̇_d, q̈_d")


def check_closed_loop(model, name, sample_q):
    """The closed loop's flow in one call against the general right-hand side (the
    controller's evaluation and Pinocchio's ABA), with a disturbance, at random (q, q̇, x_p),
    t and φ; and the geometry it keeps equals geometry_at's."""
    from isstrack_pin.geometry.tree_geometry import geometry_at, tree_geometry
    from isstrack_pin.kernels.continuous import coriolis_to
    from isstrack_pin.models.base import RobotModel
    from isstrack_pin.simulation.continuous import _ClosedLoop
    from isstrack_pin.simulation.one_call_flow import one_call_flow
    from isstrack_pin.simulation.setup import RunSetup

    ctrl = _controller(model)
    n = model.nv
    rng = np.random.default_rng(len(name) + 7)
    q0 = sample_q(model, name, k=1, salt=5)[0]
    delta = rng.uniform(-2, 2, n)
    setup = RunSetup.validate(
        ctrl, model, q0=q0, p0=np.zeros(n), t_span=(0.0, 1.0), disturbance=delta
    )  # fmt: skip
    loop = _ClosedLoop(setup)
    y0 = np.concatenate([q0, rng.uniform(-1, 1, 2 * n)])
    ctrl.reset(0.0, q0)
    flow = one_call_flow(setup, loop.general_rhs, y0)
    assert (flow is not None) == (tree_geometry(model) is not None), "where it applies"
    if flow is None:
        return
    for q in sample_q(model, name, k=3, salt=6):
        y = np.concatenate([q, rng.uniform(-2, 2, n), rng.uniform(-1, 1, n)])
        t = float(rng.uniform(0, 5))
        ctrl.observer.phi = float(rng.uniform(0, 30))
        got = flow(t, y)
        assert got is not None
        kept = ctrl.geometry(q)  # the flow's, from the cache
        _close(got, loop.general_rhs(t, y), "ẏ = [q̇, q̈, ẋ_p]")
        # C(q, q̇)q̇ against its plain home, the generic forward dynamics of models/base.py
        terms, v, c = model.terms(q), y[n : 2 * n], np.empty(n)
        coriolis_to(c, np.ascontiguousarray(terms.dM), v)
        qdd = RobotModel._generic_forward_dynamics(model, q, v, np.zeros(n), terms)
        _close(c, -(terms.M @ qdd) - terms.grad_V, "C(q, q̇)q̇ (models/base.py's plain form)")
        want = geometry_at(model, q)
        _close(kept.T, want.T, "the kept geometry's T")
        _close(kept.dT_inv, want.dT_inv, "the kept geometry's dT_inv")
        _close(kept.terms.grad_V, want.terms.grad_V, "the kept terms' ∇V")


@dataclass(frozen=True)
class Twin:
    """One row: a formula, its plain home, its compiled twin's module and kernels."""

    formula: str
    plain: str  # the plain form's home (module.function or module.Class.method)
    twin: str  # the kernel module, named after the plain module
    kernels: tuple[str, ...]
    check: Callable
    models: tuple[str, ...] = MODELS  # the models it applies to


TWINS = (
    Twin("T = M^{-1/2}, T⁻¹, ∂T⁻¹/∂q (8), (14)",
         "isstrack_pin.geometry.momentum.momentum_factors",
         "isstrack_pin.kernels.momentum",
         ("geometry_kernel", "geometry_tree_kernel", "geometry_tree_to", "geometry_warm",
          "tree_geometry_to"),
         check_geometry),
    Twin("flow margin λ_min(φT − symm S̄(q, p̂)) − κ (20)",
         "isstrack_pin.control.observer.HybridMomentumObserver.flow_margin_plain",
         "isstrack_pin.kernels.observer",
         ("flow_margin_kernel", "flow_margin_rows_to", "flow_margin_to",
          "state_flow_margin_kernel"),
         check_flow_margin),
    Twin("law (29), (32), (33), (39) and flow (20); ∂T⁻¹/∂q extrapolated",
         "isstrack_pin.control.law.tracking_law",
         "isstrack_pin.kernels.law", ("law_kernel", "law_sum_to", "law_to"), check_law),
    Twin("geometry at q + δq to first order",
         "isstrack_pin.geometry.prediction.predicted_geometry",
         "isstrack_pin.kernels.prediction", ("predicted_eig_to", "predicted_to"), check_prediction),
    Twin("sampled step: Heun (19)–(20), jumps, mid-period torque",
         "isstrack_pin.control.sampled_step.SampledDataStep",
         "isstrack_pin.kernels.sampled_step",
         ("step_kernel", "torque_kernel", "exponential_step_kernel", "exponential_torque_kernel",
          "sample_kernel", "memory_set"),
         check_sampled_step, STEP_MODELS),
    Twin("M, ∂M/∂q, ∂∇V/∂q of a kinematic tree",
         "isstrack_pin.models.kinematic_tree.KinematicTree.mass_terms",
         "isstrack_pin.kernels.kinematic_tree",
         ("mass_derivatives_and_state", "mass_derivatives_kernel", "rotated_mass_derivatives_to",
          "tree_model_terms", "tree_model_terms_to", "tree_state_terms", "tree_terms"),
         check_kinematic_tree, tuple(m for m in MODELS if m != "paper_arm")),
    Twin("terms in coordinates θ, r = Pθ",
         "isstrack_pin.models.reparametrize.ReparametrizedModel",
         "isstrack_pin.kernels.reparametrize", ("congruence_kernel", "congruent_terms_kernel"),
         check_reparametrize, ("urdf_arm", "reparam20")),
    Twin("the closed loop's flow: law, observer (20), plant (1) with C(q, q̇)q̇ from ∂M/∂q",
         "isstrack_pin.simulation.continuous._ClosedLoop.general_rhs",
         "isstrack_pin.kernels.continuous", ("closed_loop_to", "coriolis_to"),
         check_closed_loop),
    Twin("sinusoid q_d, q̇_d, q̈_d at several times",
         "isstrack_pin.trajectories.sinusoid.SinusoidTrajectory.evaluate",
         "isstrack_pin.kernels.trajectories", ("sinusoid_kernel",), check_sinusoid),
)  # fmt: skip
#: congruent_terms_kernel lives in kernels/kinematic_tree.py (it fuses the tree's pass with
#: the congruence): its row is the reparametrization's
_DEFINED_ELSEWHERE = {"congruent_terms_kernel": "isstrack_pin.kernels.kinematic_tree"}


def _compiled_kernels() -> dict[str, str]:
    """{kernel name: module} of every public compiled function in isstrack_pin.kernels."""
    from numba.core.registry import CPUDispatcher

    found = {}
    for info in pkgutil.iter_modules(isstrack_pin.kernels.__path__):
        if info.name == "cache" or info.name.startswith("_"):
            continue  # the cache locator, and the helpers the kernels share (_linalg, _jacobi)
        module = importlib.import_module(f"isstrack_pin.kernels.{info.name}")
        for name, obj in vars(module).items():
            if isinstance(obj, CPUDispatcher) and not name.startswith("_"):
                if obj.py_func.__module__ == module.__name__:
                    found[name] = module.__name__
    return found


def test_every_compiled_kernel_has_a_row():
    found = _compiled_kernels()
    listed = {k: row.twin for row in TWINS for k in row.kernels}
    listed.update(_DEFINED_ELSEWHERE)
    assert found == listed, f"kernels without a row: {set(found) - set(listed)}"


@pytest.mark.parametrize("row", TWINS, ids=lambda r: r.twin.rsplit(".", 1)[-1])
def test_each_twin_is_named_after_its_plain_module(row):
    parts = row.plain.split(".")
    k = 1
    while k < len(parts) and _is_module(".".join(parts[: k + 1])):
        k += 1
    obj = importlib.import_module(".".join(parts[:k]))
    for part in parts[k:]:  # the plain form exists
        obj = getattr(obj, part)
    assert callable(obj)
    assert row.twin.rsplit(".", 1)[-1] in parts[1:k], (row.twin, row.plain)


def _is_module(name: str) -> bool:
    try:
        importlib.import_module(name)
    except ImportError:
        return False
    return True


@pytest.mark.parametrize(
    ("row", "name"),
    [pytest.param(row, name, id=f"{row.twin.rsplit('.', 1)[-1]}-{name}")
     for row in TWINS for name in row.models],
)  # fmt: skip
@pytest.mark.filterwarnings("ignore::isstrack_pin.exceptions.SampledLoopStiffnessWarning")
def test_plain_form_and_compiled_twin_agree(row, name, get_model, sample_q, monkeypatch):
    assert _kernels.compiled(), "the test extra installs numba: the twins must be tested"
    model = _model(name, get_model)
    if row.check is check_sampled_step:
        row.check(model, name, sample_q, monkeypatch)
    else:
        row.check(model, name, sample_q)


@pytest.mark.parametrize("name", ["paper_arm", "urdf_arm", "damped_input", "panda", "chain20"])
def test_batched_plain_forms_equal_the_per_sample_ones(name, get_model, sample_q, monkeypatch):
    """stacked_geometry, tracking_law and flow_margin_plain on N configurations at once (the
    recorder's batches) against one configuration at a time."""
    monkeypatch.setattr(_kernels, "AVAILABLE", False)
    model = _model(name, get_model)
    ctrl = _controller(model)
    rng = np.random.default_rng(4)
    qs = sample_q(model, name, k=4, salt=8)
    N, n = len(qs), model.nv
    X = rng.uniform(-1, 1, (N, n))
    phi = rng.uniform(0, 30, N)
    t = rng.uniform(0, 5, N)
    terms = [model.terms(q) for q in qs]
    gb = stacked_geometry(terms)
    ref = [ctrl.trajectory.evaluate(s) for s in t]
    qd = tuple(np.array([r[i] for r in ref]) for i in range(3))
    Q = np.array(qs)
    out = ctrl.law.plain(gb, Q, X, phi, qd)
    margins = ctrl.observer.flow_margin_plain(gb, X + phi[:, None] * Q, phi)
    for k in range(N):
        g = geometry_from_terms(terms[k])
        for attr in ("T", "T_inv", "dT_inv", "eigenvalues", "D", "G", "T_grad_V"):
            _close(getattr(gb, attr)[k], getattr(g, attr), attr)
        _close(gb.G_inv()[k], g.G_inv(), "G_inv")
        p = rng.uniform(-1, 1, n)
        _close(gb.S(np.tile(p, (N, 1)))[k], g.S(p), "S")
        _close(gb.S_bar(np.tile(p, (N, 1)))[k], g.S_bar(p), "S_bar")
        want = ctrl.law.plain(g, Q[k], X[k], phi[k], ref[k])
        for key in ("u", "u_o", "xp_dot", "p_hat", "p_d", "q_d", "q_e", "p_e", "y_e", "H_e"):
            _close(getattr(out, key)[k], getattr(want, key), key)
        p_hat = X[k] + phi[k] * Q[k]
        _close(margins[k], ctrl.observer.flow_margin_plain(g, p_hat, phi[k]), "flow margin")


def test_one_switch_selects_the_backend(get_model, monkeypatch):
    """kernels.compiled() decides for the geometry, the law, the flow margin and the step:
    with it off, no kernel is called."""
    model = get_model("panda")
    ctrl = _controller(model)
    q = model.neutral() + 0.1
    calls = []
    assert _kernels.usable()  # loaded now: loading later would put the real kernels back
    for name in ("geometry_kernel", "geometry_tree_kernel", "law_kernel",
                 "state_flow_margin_kernel", "step_kernel", "torque_kernel",
                 "exponential_step_kernel", "exponential_torque_kernel",
                 "mass_derivatives_kernel", "sinusoid_kernel", "sample_kernel",
                 "tree_terms_kernel", "tree_geometry_kernel"):  # fmt: skip
        kernel = getattr(_kernels, name)
        monkeypatch.setattr(
            _kernels, name, lambda *a, _k=kernel, _n=name: calls.append(_n) or _k(*a)
        )
    for compiled in (False, True):
        monkeypatch.setattr(_kernels, "AVAILABLE", compiled)
        calls.clear()
        ctrl.reset(0.0, q + compiled * 1e-3, warm_up=False)
        x = ctrl.x_p
        ctrl.flow_margin(0.1, q, x)
        ctrl.evaluate(0.1, q, x)
        ctrl.step(0.0, q)
        ctrl.step(1e-3, q + 1e-4)
        expected = {
            "tree_geometry_kernel",  # (the evaluations' terms and geometry, in one call)
            "law_kernel",
            "state_flow_margin_kernel",
            "sample_kernel",
        }  # fmt: skip (the default scheme's step: one kernel call per sample on Panda; the
        # sinusoid reference is evaluated inside the law's and the sample's kernels)
        assert set(calls) >= expected if compiled else not calls, (compiled, set(calls))


def test_plain_holds_the_switch_off_in_its_own_thread_only(get_model):
    """kernels.plain(): the plain forms inside the block (nested too), the kernels again after
    it, and another thread's switch untouched meanwhile."""
    model = get_model("panda")
    q = model.neutral() + 0.1
    assert _kernels.compiled()
    other: list[bool] = []
    with _kernels.plain():
        with _kernels.plain():
            assert not _kernels.compiled()
        g = geometry_from_terms(model._terms(q))
        thread = threading.Thread(target=lambda: other.append(_kernels.compiled()))
        thread.start()
        thread.join()
    assert not _built_by_the_kernel(g)  # built by the plain form
    assert other == [True]
    assert _kernels.compiled() and _built_by_the_kernel(geometry_from_terms(model._terms(q)))
    _close(g.dT_inv, geometry_from_terms(model._terms(q)).dT_inv, "dT_inv")


def test_a_broken_numba_install_falls_back_to_numpy_with_a_warning(monkeypatch, get_model):
    from isstrack_pin import IsstrackWarning

    def broken():
        raise ImportError("numba is broken here")

    monkeypatch.setattr(_kernels, "AVAILABLE", True)
    monkeypatch.setattr(_kernels, "_LOADED", False)
    monkeypatch.setattr(_kernels, "_load", broken)
    model = get_model("panda")
    q = model.neutral()
    with pytest.warns(IsstrackWarning, match="numba is broken here"):
        g = geometry_from_terms(model.terms(q))
    assert not _kernels.compiled() and not _built_by_the_kernel(g)  # the plain form built it
    _close(g.dT_inv, _plain_geometry(model.terms(q)).dT_inv, "dT_inv")
