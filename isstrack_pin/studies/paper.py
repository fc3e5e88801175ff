"""The paper's numerical example (section 5): the 2-link arm, its gains, initial state and
figures."""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._validation import MAX_SAMPLES, as_vector
from ..control.iss_controller import ISSTrackingController, TrackingGains
from ..exceptions import ConfigurationError
from ..models import (
    PAPER_P,
    PaperArm,
    PinocchioModel,
    ReparametrizedModel,
    RobotModel,
    load_robot,
    reparametrize,
)
from ..simulation.continuous import simulate
from ..simulation.result import SimulationResult
from ..trajectories import PaperTrajectory
from .analysis import dissipation_map, dissipation_rate, iss_bound_along

__all__ = [
    "PAPER_GAINS",
    "PAPER_P0",
    "PAPER_Q0",
    "figure1_data",
    "paper_model",
    "run_paper",
    "summarize",
    "write_outputs",
]

#: α, K_p, K_d of sections 5.2–5.3.
PAPER_GAINS: dict[str, float] = {"alpha": 0.1, "K_p": 6.0, "K_d": 10.0}
#: q(0) and canonical momentum p0(0) of section 5.1.
PAPER_Q0 = (0.0, 0.0)
PAPER_P0 = (-1.0, 2.0)
#: Figure 1's rate at α = 0.1, K_p = 6, K_d = 10 with T = 1 and the D term dropped.
FIGURE1_POINT = {"alpha": 0.1, "K_p": 6.0, "K_d": 10.0}


def paper_model(kind: str = "urdf") -> RobotModel:
    """The section-5 arm in absolute link angles with g = 9.8.

    ``"urdf"``: ``urdf/two_link_vertical.urdf`` through Pinocchio, reparametrized by
    r = Pθ; ``"closed_form"``: :class:`PaperArm` (eqs 51–53). Both are the same system.
    """
    if kind == "urdf":
        return reparametrize(load_robot("two_link_vertical", gravity=9.8), PAPER_P)
    if kind == "closed_form":
        return PaperArm()
    raise ConfigurationError(f"paper model must be 'urdf' or 'closed_form', got {kind!r}")


def run_paper(
    kappa: float = 1.0,
    disturbance: ArrayLike = (0.0, 0.0),
    *,
    t_end: float = 20.0,
    t0: float = 0.0,
    model: str | RobotModel = "urdf",
    gains: dict[str, float] | None = None,
    rtol: float = 1e-6,
    atol: float = 1e-9,
    method: str = "RK45",
    sample_rate: float = 100.0,
    progress: bool = False,
    callback: Callable[[float, np.ndarray, bool], None] | None = None,
    max_jumps: int = 10_000,
    max_samples: int | None = MAX_SAMPLES,
) -> SimulationResult:
    """Simulate section 5.2 (δ = 0) or 5.3 (constant δ) for one κ.

    The result's ``meta`` carries the scenario, the worst dissipation rate along the run,
    m̲ and the ISS bound (42) at every sample (``meta["iss_bound"]``).
    """
    robot = paper_model(model) if isinstance(model, str) else model
    g: dict[str, Any] = dict(PAPER_GAINS, **(gains or {}))
    delta = as_vector(disturbance, 2, "disturbance")
    ctrl = ISSTrackingController(robot, PaperTrajectory(), kappa=kappa, **g)
    result = simulate(
        ctrl,
        q0=PAPER_Q0,
        p0=PAPER_P0,
        t_span=(t0, t_end),
        disturbance=delta,
        controller_init={"p_hat0": np.zeros(2)},
        rtol=rtol,
        atol=atol,
        method=method,
        sample_rate=sample_rate,
        progress=progress,
        callback=callback,
        max_jumps=max_jumps,
        max_samples=max_samples,
    )
    bound, rate, m_min = iss_bound_along(result, robot, ctrl.gains, float(np.linalg.norm(delta)))
    title = f"2-link arm, κ = {kappa:g}, δ = {delta.tolist()}"
    result.meta.update(
        title=title,
        robot=_describe(robot),
        gains={
            "alpha": ctrl.gains.alpha,
            "K_p": g["K_p"],
            "K_d": g["K_d"],
            "kappa": ctrl.gains.kappa,
        },
        disturbance=delta.tolist(),
        worst_dissipation_rate=rate,
        m_min=m_min,
        iss_bound=bound,
    )
    return result


def _describe(model: RobotModel) -> str:
    if isinstance(model, ReparametrizedModel) and isinstance(model.base, PinocchioModel):
        return f"{model.base.info.source} in absolute link angles (r = Pθ)"
    if isinstance(model, PinocchioModel):
        return model.info.source
    if isinstance(model, PaperArm):
        return "PaperArm (closed form, eqs 51-53)"
    return repr(model)


def figure1_data(n_alpha: int = 60, n_kp: int = 60) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Figure 1: α ∈ [0.01, 0.5], K_p ∈ [0.1, 25], K_d = 10, T = 1, D dropped → (α, K_p, rate)."""
    alphas = np.linspace(0.01, 0.5, n_alpha)
    kps = np.linspace(0.1, 25.0, n_kp)
    return alphas, kps, dissipation_map(alphas, kps, K_d=FIGURE1_POINT["K_d"])


def figure1_rate() -> float:
    """The printed value 0.7294 (section 5.2)."""
    gains = TrackingGains.create(
        1, FIGURE1_POINT["alpha"], FIGURE1_POINT["K_p"], FIGURE1_POINT["K_d"], 1.0
    )
    return dissipation_rate([[1.0]], None, gains)


def summarize(result: SimulationResult) -> dict[str, Any]:
    """The numbers ``summary.json`` holds for a run."""
    meta = result.meta
    return {
        "title": meta.get("title", ""),
        "robot": meta.get("robot", ""),
        "gains": meta.get("gains", {}),
        "disturbance": meta.get("disturbance"),
        "joint_names": list(result.joint_names),
        "n_jumps": result.n_jumps,
        "jump_times": [float(t) for t in result.jump_times],
        "phi_initial": float(result.phi[0]),
        "phi_final": float(result.phi[-1]),
        "W_initial": float(result.W[0]),
        "W_final": float(result.W[-1]),
        "qe_norm_final": float(result.qe_norm[-1]),
        "dissipation_rate_figure1": figure1_rate(),
        "dissipation_rate_worst_along_run": meta.get("worst_dissipation_rate"),
        "m_min": meta.get("m_min"),
        "wall_time_s": meta.get("wall_time"),
        "rtol": meta.get("rtol"),
        "method": meta.get("method"),
        "t_span": meta.get("t_span"),
        # what `isstrack view` needs to rebuild the model
        "robot_source": meta.get("robot_source"),
        "locked_joints": meta.get("locked_joints"),
        "gravity": meta.get("gravity"),
        "reparametrize": meta.get("reparametrize"),
        "package_dirs": meta.get("package_dirs"),
        # a run stopped by Ctrl-C: the samples end where it stopped
        "partial": bool(meta.get("partial", False)),
        # the sampled loop (simulate_sampled); null for a continuous-time run
        **{
            key: meta.get(key)
            for key in (
                "control_rate",
                "plant",
                "plant_integrator",
                "saturated_samples",
                "encoder_resolution",
                "noise_std",
                "delay",
                "sampled_scheme",
            )
        },
    }


def _json_safe(obj: Any) -> Any:
    """Strict JSON: non-finite floats become null, numpy scalars and arrays plain Python."""
    if isinstance(obj, dict):
        return {k: _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, np.ndarray)):
        return [_json_safe(v) for v in obj]
    if isinstance(obj, (float, np.floating)):
        return float(obj) if np.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


def write_outputs(result: SimulationResult, out_dir: str | os.PathLike) -> dict[str, Path]:
    """Write ``trajectory.csv`` and ``summary.json`` into ``out_dir`` (created if needed)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    csv_path = result.to_csv(out / "trajectory.csv")
    json_path = out / "summary.json"
    json_path.write_text(
        json.dumps(_json_safe(summarize(result)), indent=2, allow_nan=False) + "\n"
    )
    return {"csv": csv_path, "summary": json_path}
