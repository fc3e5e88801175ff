"""The ``isstrack`` command line: ``paper``, ``run``, ``figure``, ``inspect``, ``view``,
``compare``, ``check-model``, ``check-reference``, ``sweep`` and ``tune``.

Subcommands register themselves with :func:`isstrack_pin.cli.options.command` in the
modules imported below; shared option groups live in :mod:`isstrack_pin.cli.options`.
Errors print one line and exit with code 2; Ctrl-C prints one line and exits with 130 (a
simulation stopped midway leaves its partial CSV); library warnings print as one line.
"""

from __future__ import annotations

import argparse
import os
import sys

from ..exceptions import IsstrackError, SimulationInterrupted
from ..interrupts import is_interrupt, quiet_after_interrupt, sticky_interrupts
from . import engine_commands as _engine_commands  # noqa: F401  (check-model)
from . import (  # noqa: F401  (subcommands)
    reference_commands,
    robot_commands,
    simulate_commands,
    sweep_commands,
)
from .messages import error_line, interrupted_line, one_line_warnings
from .options import _COMMANDS, _Parser

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    from . import compare_commands  # noqa: F401  (registers ``isstrack compare``)

    parser = _Parser(
        prog="isstrack", description="Position-only ISS trajectory tracking for URDF robots."
    )
    from .._version import __version__

    parser.add_argument("--version", action="version", version=f"isstrack {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (help_text, setup, func) in _COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        setup(p)
        p.set_defaults(func=func)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run ``isstrack``; returns the exit code (2 on bad arguments, files or models, 130 on
    Ctrl-C)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    with sticky_interrupts():  # a Ctrl-C is never lost, even one numba's callbacks swallow
        try:
            with one_line_warnings():
                return int(args.func(args))
        except (KeyboardInterrupt, SimulationInterrupted) as exc:
            return _interrupted(args.command, exc)
        except BrokenPipeError:  # `isstrack inspect ... | head`: the reader left, not an error
            sys.stdout = open(os.devnull, "w")  # silence the interpreter's flush at exit
            return 0
        except Exception as exc:
            # Ctrl-C inside a C extension (numba's SystemError), or what broke after a Ctrl-C
            # that a C callback swallowed (e.g. numba's "no compiled object yet")
            if is_interrupt(exc):
                return _interrupted(args.command, KeyboardInterrupt())
            if isinstance(exc, (IsstrackError, OSError, ValueError)):
                print(error_line(args.command, exc), file=sys.stderr)
                return 2
            raise


def _interrupted(command: str, exc: BaseException) -> int:
    """The one line on Ctrl-C; exit code 130."""
    print(interrupted_line(command, exc), file=sys.stderr)
    quiet_after_interrupt()  # no "Exception ignored" at exit from what the Ctrl-C cut short
    return 130
