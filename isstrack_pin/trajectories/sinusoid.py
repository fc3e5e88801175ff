"""Per-joint sinusoids about a centre configuration (``isstrack run``'s default reference)."""

from __future__ import annotations

from typing import Any, cast

import numpy as np
from numpy.typing import ArrayLike

from .. import kernels as _kernels
from .._validation import as_vector
from ..exceptions import TrajectoryError
from .base import Trajectory, TrajectorySample

__all__ = ["SinusoidTrajectory", "kernel_reference"]


class SinusoidTrajectory(Trajectory):
    """q_d,i(t) = offset_i + amplitude_i · sin(2π frequency_i · t + phase_i).

    Args:
        offset: centre configuration, shape (n,).
        amplitude: rad (or m), scalar or shape (n,).
        frequency: Hz, scalar or shape (n,).
        phase: rad, scalar or shape (n,).
    """

    def __init__(
        self,
        offset: ArrayLike,
        amplitude: ArrayLike = 0.2,
        frequency: ArrayLike = 0.2,
        phase: ArrayLike = 0.0,
    ):
        offset = np.atleast_1d(np.asarray(offset, dtype=np.float64))
        self.n = offset.shape[0]
        self.offset = as_vector(offset, self.n, "offset", TrajectoryError)
        self.amplitude = as_vector(
            np.broadcast_to(amplitude, (self.n,)), self.n, "amplitude", TrajectoryError
        )
        freq = as_vector(
            np.broadcast_to(frequency, (self.n,)), self.n, "frequency", TrajectoryError
        )
        self.omega = 2 * np.pi * freq
        self.phase = as_vector(np.broadcast_to(phase, (self.n,)), self.n, "phase", TrajectoryError)
        self._a_omega = self.amplitude * self.omega  # the products of q̇_d and q̈_d, formed once
        self._a_omega2 = -self._a_omega * self.omega
        #: ω, φ, offset and amplitude stacked, shape (4, n): the parameters of the compiled
        #: twin (:func:`isstrack_pin.kernels.trajectories.sinusoid_kernel`), formed once.
        self.kernel_parameters = np.stack([self.omega, self.phase, self.offset, self.amplitude])

    def evaluate(self, t: float) -> TrajectorySample:
        arg = self.omega * t + self.phase
        s = np.sin(arg)
        return self.offset + self.amplitude * s, self._a_omega * np.cos(arg), self._a_omega2 * s

    def evaluate_stacked(self, *times: float) -> np.ndarray:
        if _kernels.compiled():
            return _kernels.sinusoid_kernel(
                self.kernel_parameters, np.array(times, dtype=np.float64)
            )
        return super().evaluate_stacked(*times)


def kernel_reference(traj: Any) -> np.ndarray:
    """The parameters (4, n) from which a compiled kernel evaluates ``traj`` itself (the law's
    and the one-call step's): a :class:`SinusoidTrajectory` whose stacked evaluation is this
    class's (not a subclass's own); else an empty (0, 0) array (the kernel is given the rows)."""
    if type(traj).evaluate_stacked is SinusoidTrajectory.evaluate_stacked:
        params = cast(SinusoidTrajectory, traj).kernel_parameters
        return np.require(params, np.float64, cast(Any, ("C", "W")))
    return np.empty((0, 0))
