"""ModelPlant: its integrators against each other and their orders; the direct-ABA fast path."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import cached_model

from isstrack_pin import load_robot
from isstrack_pin.exceptions import ConfigurationError, SimulationError
from isstrack_pin.plants import INTEGRATORS, ModelPlant


def _run(model, integrator, dt, t_end=0.4, substeps=1, u=None):
    plant = ModelPlant(model, integrator, substeps=substeps)
    plant.reset(np.full(model.nv, 0.3), np.full(model.nv, -0.5))
    u = np.full(model.nv, 0.7) if u is None else u
    for _ in range(round(t_end / dt)):
        plant.step(u, dt, disturbance=np.full(model.nv, 0.1))
    return plant.q, plant.v


@pytest.mark.parametrize(
    "integrator, order", [("rk4", 4), ("semi-implicit-euler", 1), ("euler", 1)]
)
def test_integrators_converge_at_their_order(integrator, order):
    """Error against DOP853 at rtol 1e-12 falls by 2^order when the step halves."""
    model = load_robot("two_link_vertical", damping=[0.5, 0.2])
    exact = ModelPlant(model, "dop853", rtol=1e-12, atol=1e-14)
    exact.reset(np.full(2, 0.3), np.full(2, -0.5))
    exact.step(np.full(2, 0.7), 0.4, disturbance=np.full(2, 0.1))
    errs = [np.abs(_run(model, integrator, dt)[0] - exact.q).max() for dt in (0.01, 0.005)]
    assert errs[0] / errs[1] == pytest.approx(2.0**order, rel=0.25)


def test_direct_aba_equals_the_model_forward_dynamics():
    """The fast path (pin.aba on the plant's own data) is the model's (1) with −D0 q̇."""
    model = load_robot("panda", damping=np.linspace(0.1, 0.7, 7))
    plant = ModelPlant(model)
    rng = np.random.default_rng(3)
    for _ in range(3):
        q, v, f = model.neutral() + rng.normal(size=7) * 0.3, rng.normal(size=7), rng.normal(size=7)
        expected = model.forward_dynamics(q, v, f - model.damping_matrix(q) @ v)
        np.testing.assert_allclose(plant.acceleration(q, v, f), expected, rtol=1e-12, atol=1e-12)
    # and a model without the fast path (the paper's arm in absolute angles) integrates too
    arm = cached_model("urdf_arm")
    q_fast = _run(load_robot("two_link_vertical", gravity=9.8), "rk4", 0.01)[0]
    assert np.all(np.isfinite(_run(arm, "rk4", 0.01)[0])) and np.all(np.isfinite(q_fast))


def test_bad_plant_arguments():
    model = cached_model("urdf_arm")
    with pytest.raises(ConfigurationError, match="integrator"):
        ModelPlant(model, "verlet")
    with pytest.raises(ConfigurationError):
        ModelPlant(model, substeps=0)
    plant = ModelPlant(model)
    plant.reset([0.0, 0.0], [0.0, 0.0])
    with pytest.raises(ConfigurationError):
        plant.step([1.0], 1e-3)
    with pytest.raises(ConfigurationError):
        plant.step([1.0, 0.0], -1e-3)
    with pytest.raises(SimulationError, match="non-finite"):
        plant.step([1e300, 1e300], 1.0)
    assert set(INTEGRATORS) == {"rk4", "dop853", "semi-implicit-euler", "euler"}


def test_held_force_is_G0_u_minus_delta():
    """One explicit Euler step by hand with the generalised force G0(q)u − δ − D0(q)q̇ of (1)
    (the force Plant._held_force hands every engine)."""
    model = load_robot("two_link_vertical", damping=[0.5, 0.2])
    q, v, u, delta, h = (
        np.array([0.3, -0.2]),
        np.array([0.4, 0.1]),
        np.array([0.7, -1.1]),
        0.2,
        1e-3,
    )
    plant = ModelPlant(model, "euler", substeps=1)
    plant.reset(q, v)
    plant.step(u, h, disturbance=np.array([delta, -delta]))
    force = model.input_matrix(q) @ u - np.array([delta, -delta]) - model.damping_matrix(q) @ v
    np.testing.assert_allclose(plant.q, q + h * v, rtol=0, atol=1e-15)
    np.testing.assert_allclose(
        plant.v, v + h * model.forward_dynamics(q, v, force), rtol=1e-13, atol=1e-15
    )


def test_a_plant_stepped_too_coarsely_for_its_damping_says_so():
    # KUKA iiwa (pybullet_data): damping 0.5 on a 9.5e-4 inertia, λ_max(M⁻¹D0) ≈ 560 1/s; one
    # semi-implicit Euler step of 10 ms is itself unstable (h·λ = 5.6 > 2): the plant warns once,
    # naming enough substeps, and an accurate plant or an undamped model does not
    import os
    import warnings

    import pybullet_data

    from isstrack_pin import load_robot
    from isstrack_pin.exceptions import PlantIntegrationWarning
    from isstrack_pin.plants.model_plant import ModelPlant

    kuka = load_robot(os.path.join(pybullet_data.getDataPath(), "kuka_iiwa/model.urdf"))
    q = kuka.neutral()
    plant = ModelPlant(kuka, "semi-implicit-euler", substeps=1)
    plant.reset(q, np.zeros(kuka.nv))
    with pytest.warns(PlantIntegrationWarning, match=r"h·λ_max\(M⁻¹D0\) = 5\.\d+ > 2") as rec:
        plant.step(np.zeros(kuka.nv), 0.01)
        plant.step(np.zeros(kuka.nv), 0.01)
    assert len([w for w in rec if w.category is PlantIntegrationWarning]) == 1  # once
    steps = int(str(rec[0].message).split("use at least ")[1].split()[0])
    assert 0.01 / steps * 560 < 2.0  # the advice is enough
    with warnings.catch_warnings():
        warnings.simplefilter("error", PlantIntegrationWarning)
        good = ModelPlant(kuka, "semi-implicit-euler", substeps=steps)
        good.reset(q, np.zeros(kuka.nv))
        good.step(np.zeros(kuka.nv), 0.01)
        undamped = load_robot("panda", damping=0.0)
        coarse = ModelPlant(undamped, "euler", substeps=1)
        coarse.reset(undamped.neutral(), np.zeros(undamped.nv))
        coarse.step(np.zeros(undamped.nv), 0.05)
