"""A Ctrl-C that is never lost (isstrack_pin.interrupts): one swallowed by a C callback,
as
numba's LLVM callbacks swallow it while the kernels compile, still stops the simulators."""

from __future__ import annotations

import ctypes
import signal

import numpy as np
import pytest
from conftest import cached_model

from isstrack_pin.control.iss_controller import ISSTrackingController
from isstrack_pin.control.law import TrackingLaw
from isstrack_pin.exceptions import SimulationInterrupted
from isstrack_pin.interrupts import (
    check_interrupt,
    interrupt_requested,
    sticky_interrupts,
)
from isstrack_pin.simulation.continuous import simulate
from isstrack_pin.simulation.fixed_step import simulate_fixed_step
from isstrack_pin.simulation.sample_and_hold import simulate_sampled
from isstrack_pin.trajectories import PaperTrajectory

_CALLBACK = ctypes.CFUNCTYPE(ctypes.c_int)


def _raise_keyboard_interrupt():
    raise KeyboardInterrupt


def swallowed_by_a_c_callback() -> None:
    """A KeyboardInterrupt raised in Python code called from C through ctypes, as in numba's
    object-cache hooks: ctypes reports it as unraisable and C carries on."""
    assert _CALLBACK(_raise_keyboard_interrupt)() == -1  # the call returned: swallowed


def swallowed_sigint() -> None:
    """A real SIGINT whose KeyboardInterrupt lands in code that drops it."""
    try:
        signal.raise_signal(signal.SIGINT)
    except KeyboardInterrupt:
        pass


@pytest.mark.parametrize("swallow", [swallowed_by_a_c_callback, swallowed_sigint])
def test_a_swallowed_interrupt_is_raised_at_the_next_check(swallow, capfd):
    with sticky_interrupts():
        check_interrupt()  # nothing yet
        swallow()
        assert interrupt_requested()
        with pytest.raises(KeyboardInterrupt):
            check_interrupt()
        with pytest.raises(KeyboardInterrupt):  # and again: it sticks until the context ends
            check_interrupt()
    err = capfd.readouterr().err
    assert "KeyboardInterrupt" not in err and "Exception ignored" not in err
    assert not interrupt_requested()
    check_interrupt()  # forgotten outside
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def _raise_value_error():
    raise ValueError("an error a C callback cannot raise")


def test_other_unraisable_errors_pass_until_a_ctrl_c_then_are_dropped(monkeypatch):
    """Before a Ctrl-C an unraisable error reaches the previous hook; after one, none does
    (e.g. llvmlite's ``__del__`` on an object the interruption cut short)."""
    seen = []
    monkeypatch.setattr("sys.unraisablehook", lambda info: seen.append(info.exc_type))
    with sticky_interrupts():
        _CALLBACK(_raise_value_error)()
        assert seen == [ValueError] and not interrupt_requested()
        swallowed_by_a_c_callback()
        _CALLBACK(_raise_value_error)()
        assert seen == [ValueError] and interrupt_requested()
    _CALLBACK(_raise_value_error)()  # the previous hook is back
    assert seen == [ValueError, ValueError]


def test_nested_contexts_keep_the_interrupt_until_the_outermost_ends():
    with sticky_interrupts():
        with sticky_interrupts():
            swallowed_by_a_c_callback()
        assert interrupt_requested()  # the inner context (a simulate inside a CLI command)
        with pytest.raises(KeyboardInterrupt):
            check_interrupt()
    assert not interrupt_requested()


def test_a_program_that_handles_sigint_itself_keeps_its_behaviour():
    seen = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: seen.append(signum))
    try:
        with sticky_interrupts():
            signal.raise_signal(signal.SIGINT)
            check_interrupt()  # its handler did not raise: nothing to re-raise
        assert seen == [signal.SIGINT]
        assert signal.getsignal(signal.SIGINT) is not signal.default_int_handler
    finally:
        signal.signal(signal.SIGINT, previous)


class _HookedLaw(TrackingLaw):
    """The controller's law with a hook before each evaluation (what the simulators, the
    sampled step and the recording all go through)."""

    def __init__(self, law, hook):
        self.__dict__.update(law.__dict__)
        self.hook = hook

    def output(self, *args):
        self.hook()
        return super().output(*args)

    def evaluate(self, *args):
        self.hook()
        return super().evaluate(*args)


class _SwallowsOnce(ISSTrackingController):
    """The ISS controller whose first law evaluation meets a Ctrl-C inside a C callback (what
    happens when SIGINT arrives while numba compiles the law kernel)."""

    swallowed = False

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.law = self.sampled.law = _HookedLaw(self.law, self._hook)

    def _hook(self):
        if not self.swallowed:
            self.swallowed = True
            swallowed_by_a_c_callback()


@pytest.mark.parametrize("simulator", ["simulate", "simulate_sampled", "simulate_fixed_step"])
def test_a_ctrl_c_swallowed_while_compiling_stops_the_simulators(simulator, capfd):
    arm = cached_model("urdf_arm")
    ctrl = _SwallowsOnce(arm, PaperTrajectory(), kappa=1.0)
    run = {"simulate": simulate, "simulate_sampled": simulate_sampled}.get(simulator)
    kwargs = {"q0": np.zeros(2), "p0": np.array([-1.0, 2.0]), "t_span": (0.0, 3.0)}
    if run is None:  # fixed-step RK4 has no partial result: the KeyboardInterrupt itself
        with pytest.raises(KeyboardInterrupt):
            simulate_fixed_step(ctrl, **kwargs)
    else:
        with pytest.raises(SimulationInterrupted) as info:
            run(ctrl, **kwargs)
        partial = info.value.partial
        # stopped at once, not at the end, with the samples up to there
        assert partial is not None and partial.meta["partial"] is True
        assert 1 <= partial.t.size <= 3 and partial.t[-1] < 0.01
    assert ctrl.swallowed
    assert "Exception ignored" not in capfd.readouterr().err


class _SwallowsThenFails(ISSTrackingController):
    """A Ctrl-C swallowed inside numba's object-cache hook leaves numba without the compiled
    object, and the compile then fails with a RuntimeError of its own."""

    swallow = True

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.law = self.sampled.law = _HookedLaw(self.law, self._hook)

    def _hook(self):
        if self.swallow:
            swallowed_by_a_c_callback()
        raise RuntimeError("no compiled object yet for <Library '_kinematics'>")


@pytest.mark.parametrize("simulator", [simulate, simulate_sampled])
def test_an_error_after_a_swallowed_ctrl_c_is_the_interrupt(simulator):
    arm = cached_model("urdf_arm")
    kwargs = {"q0": np.zeros(2), "p0": np.array([-1.0, 2.0]), "t_span": (0.0, 1.0)}
    with pytest.raises(SimulationInterrupted):
        simulator(_SwallowsThenFails(arm, PaperTrajectory()), **kwargs)
    ctrl = _SwallowsThenFails(arm, PaperTrajectory())
    ctrl.swallow = False  # the same error without a Ctrl-C is the error
    with pytest.raises(RuntimeError, match="no compiled object"):
        simulator(ctrl, **kwargs)


def test_a_swallowed_ctrl_c_is_delivered_again_to_python_code_without_checks():
    """numba's compiler is Python code that never calls check_interrupt: the swallowed Ctrl-C
    is delivered again there, so a long compile stops at once rather than at its end."""
    import time

    with sticky_interrupts():
        start = time.monotonic()
        with pytest.raises(KeyboardInterrupt):
            swallowed_by_a_c_callback()
            while time.monotonic() - start < 5.0:  # stands for the rest of a compile
                pass
        assert time.monotonic() - start < 2.0
