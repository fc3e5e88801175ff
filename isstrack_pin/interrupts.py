"""A Ctrl-C that is never lost: SIGINT recorded as well as raised, and checked between steps.

Python raises KeyboardInterrupt wherever the main thread happens to be when SIGINT arrives.
Inside a C callback (numba's LLVM object-cache hooks and llvmlite's callbacks are ctypes
functions, and they run while the kernels compile or load) the exception cannot propagate:
ctypes prints ``Exception ignored on calling ctypes callback function ... KeyboardInterrupt``
and the program goes on, so a long simulation would run to its end. Inside
:func:`sticky_interrupts`:

* the SIGINT handler records that it raised KeyboardInterrupt;
* a KeyboardInterrupt that reaches :data:`sys.unraisablehook` (the ctypes case) is recorded
  instead of printed, and so is any later unraisable error (what the interruption left
  behind, e.g. llvmlite's ``__del__`` on an object it cut short);
* a swallowed one is delivered again :data:`REDELIVERY_DELAY` seconds later (as if SIGINT
  arrived once more), when the C code has most likely returned to Python (numba's compiler
  is Python code), so that a long compile stops at once rather than at its end;
* :func:`check_interrupt`, called by the simulators between solver steps and samples, raises
  KeyboardInterrupt again once one was recorded, so the run stops there with its partial
  result (:class:`~isstrack_pin.exceptions.SimulationInterrupted`), and any error raised
  after it counts as the interrupt (:func:`is_interrupt`).

The handler only wraps the one that is installed (Python's default, or e.g. a sweep worker's),
and only records the KeyboardInterrupt that handler raised: a program that ignores SIGINT or
handles it otherwise keeps its behaviour. Outside the main thread nothing is installed.
"""

from __future__ import annotations

import _thread
import contextlib
import signal
import sys
import threading
from collections.abc import Iterator

__all__ = [
    "check_interrupt",
    "interrupt_requested",
    "is_interrupt",
    "quiet_after_interrupt",
    "sticky_interrupts",
]


#: Seconds after a swallowed KeyboardInterrupt until it is delivered again.
REDELIVERY_DELAY = 0.05


class _State:
    depth = 0  # nesting of sticky_interrupts in the main thread
    requested = False  # a KeyboardInterrupt was raised (and perhaps swallowed) inside
    closing = False  # the outermost context is restoring the handlers
    timer: threading.Timer | None = None  # a pending redelivery
    lock = threading.Lock()  # between a redelivery and the context's end


def _redeliver() -> None:
    """SIGINT once more, soon, unless one is pending or the context is ending by then."""
    if _State.timer is not None and _State.timer.is_alive():
        return

    def again() -> None:
        with _State.lock:
            if _State.depth and not _State.closing:
                _thread.interrupt_main(signal.SIGINT)

    _State.timer = threading.Timer(REDELIVERY_DELAY, again)
    _State.timer.daemon = True
    _State.timer.start()


def interrupt_requested() -> bool:
    """Whether a Ctrl-C arrived inside the current :func:`sticky_interrupts`."""
    return _State.requested


def check_interrupt() -> None:
    """Raise KeyboardInterrupt if a Ctrl-C arrived inside :func:`sticky_interrupts`, even one
    that was swallowed where it landed (cheap: one attribute test)."""
    if _State.requested:
        raise KeyboardInterrupt


@contextlib.contextmanager
def sticky_interrupts() -> Iterator[None]:
    """Inside, a Ctrl-C is recorded, so that :func:`check_interrupt` raises it even if it
    was swallowed where it arrived. Nests (the outermost one installs and restores the
    SIGINT handler and :data:`sys.unraisablehook` and forgets the interrupt on exit)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    if _State.depth:
        _State.depth += 1
        try:
            yield
        finally:
            _State.depth -= 1
        return
    previous = signal.getsignal(signal.SIGINT)
    if not callable(previous):  # SIG_IGN, SIG_DFL or a handler set outside Python
        yield
        return

    def on_sigint(signum, frame):
        if _State.closing:  # a redelivery met the context's end: the Ctrl-C is being handled
            return
        try:
            previous(signum, frame)
        except KeyboardInterrupt:
            _State.requested = True
            raise

    previous_hook = sys.unraisablehook

    def on_unraisable(info):
        if isinstance(info.exc_value, KeyboardInterrupt):
            _State.requested = True  # a Ctrl-C swallowed by a C callback: raised again
            _redeliver()
            return
        if _State.requested:  # e.g. llvmlite's __del__ on an object the Ctrl-C left half-made
            return
        previous_hook(info)

    signal.signal(signal.SIGINT, on_sigint)
    sys.unraisablehook = on_unraisable
    _State.depth, _State.requested, _State.closing = 1, False, False
    try:
        yield
    finally:
        with _State.lock:  # no redelivery from here on
            _State.closing = True
            if _State.timer is not None:
                _State.timer.cancel()
        # signal.signal handles a redelivery already made with on_sigint, which now ignores it
        signal.signal(signal.SIGINT, previous)
        sys.unraisablehook = previous_hook
        _State.depth, _State.requested, _State.timer = 0, False, None
        _State.closing = False


def quiet_after_interrupt() -> None:
    """For a program about to exit on Ctrl-C: from now on, errors that cannot be raised (in
    ``__del__`` methods and C callbacks, e.g. llvmlite's objects that the interruption cut
    short, collected at exit) are not printed."""
    sys.unraisablehook = lambda info: None


def is_interrupt(exc: BaseException | None) -> bool:
    """Whether ``exc`` is a Ctrl-C: a KeyboardInterrupt, an error a C extension raised
    because one arrived inside it (numba's dispatcher reports it as a SystemError), or any
    error raised after a Ctrl-C that a C callback swallowed inside
    :func:`sticky_interrupts` (numba then fails with "no compiled object yet")."""
    if exc is not None and interrupt_requested():
        return True
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False
