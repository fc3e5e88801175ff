"""The ``isstrack`` command line: ``paper``, ``run``, ``figure``, ``inspect``, ``view``,
``compare``, ``check-model``, ``sweep`` and ``tune``.

Subcommands register themselves with :func:`isstrack_pin.cli.options.command` in the
modules imported below; shared option groups live in :mod:`isstrack_pin.cli.options`.
Errors print one line and exit with code 2; Ctrl-C prints one line and exits with 130 (a
simulation stopped midway leaves its partial CSV); library warnings print as one line.
"""

from __future__ import annotations

import argparse
import os
import sys

from ..exceptions import IsstrackError, SimulationInterrupted, is_interrupt
from ..interrupts import sticky_interrupts
from . import engine_commands as _engine_commands  # noqa: F401  (check-model)
from . import robot_commands, simulate_commands, sweep_commands  # noqa: F401  (subcommands)
from .messages import error_line, interrupted_line, one_line_warnings
from .options import _COMMANDS, _Parser

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    from . import compare_commands  # noqa: F401  (registers ``isstrack compare``)

    parser = _Parser(
        prog="isstrack", description="Position-only ISS trajectory tracking for URDF robots."
    )
    from .. import __version__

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
    try:
        with one_line_warnings(), sticky_interrupts():  # a Ctrl-C is never lost (numba)
            return int(args.func(args))
    except (KeyboardInterrupt, SimulationInterrupted) as exc:
        print(interrupted_line(args.command, exc), file=sys.stderr)
        return 130
    except SystemError as exc:  # Ctrl-C inside a C extension (numba) comes as a SystemError
        if not is_interrupt(exc):
            raise
        print(interrupted_line(args.command, KeyboardInterrupt()), file=sys.stderr)
        return 130
    except BrokenPipeError:  # `isstrack inspect ... | head`: the reader left, not an error
        sys.stdout = open(os.devnull, "w")  # silence the interpreter's flush at exit
        return 0
    except (IsstrackError, OSError, ValueError) as exc:
        print(error_line(args.command, exc), file=sys.stderr)
        return 2
