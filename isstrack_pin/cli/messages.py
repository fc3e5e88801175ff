"""How the ``isstrack`` command line talks: library messages in command-line words, warnings
as one clean line, and the one-line reports of errors and of Ctrl-C."""

from __future__ import annotations

import argparse
import contextlib
import sys
import warnings
from collections.abc import Iterator

from ..exceptions import IsstrackError, SimulationInterrupted, TooManyJumpsError

__all__ = [
    "CLI_WORDS",
    "cli_words",
    "error_line",
    "interrupted_line",
    "one_line_warnings",
    "save_partial",
]

#: Python keywords in library messages and the command-line options that set them.
CLI_WORDS: tuple[tuple[str, str], ...] = (
    ("locked_joints=(...)", "--locked-joint NAME"),
    ("default_locks=False", "--no-default-locks"),
    ("pass check_inertials=False", "pass --no-inertial-check"),
    ("package_dirs=[...] of load_robot", "--package-dir DIR"),
    ("raise max_jumps", "raise --max-jumps"),
    ("raise max_samples (None: no bound)", "raise --max-samples N"),
    ("max_samples =", "--max-samples ="),
    ("control rate × duration", "--control-rate × --t-end"),
    ("sample_rate × duration", "--sample-rate × --t-end"),
    ("max_jumps =", "--max-jumps ="),
)


def cli_words(message: str) -> str:
    """``message`` on one line, its Python keywords replaced by the matching CLI options."""
    text = " ".join(str(message).split())
    for python, cli in CLI_WORDS:
        text = text.replace(python, cli)
    return text


def error_line(command: str, exc: BaseException) -> str:
    """``isstrack COMMAND: error: ...`` for a library, OS or value error."""
    msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    msg = cli_words(msg)
    if isinstance(exc, TooManyJumpsError) and "--max-jumps" not in msg:
        msg += " (raise the limit with --max-jumps N)"
    return f"isstrack {command}: error: {msg}"


def interrupted_line(command: str, exc: BaseException) -> str:
    """The one line printed on Ctrl-C, saying where a partial run was saved."""
    saved = getattr(exc, "saved_to", None) if isinstance(exc, SimulationInterrupted) else None
    where = f"; the partial run is in {saved} (summary.json: partial = true)" if saved else ""
    return f"isstrack {command}: interrupted{where}"


@contextlib.contextmanager
def one_line_warnings() -> Iterator[None]:
    """Inside: every :class:`UserWarning` (the library's
    :class:`~isstrack_pin.exceptions.IsstrackWarning` and any other a library it uses
    raises for its user) prints as ``isstrack: warning: <message>`` on stderr, on one line,
    without file path or source line; other categories (deprecations, numpy's
    RuntimeWarning) go to the usual handler."""
    with warnings.catch_warnings():
        original = warnings.showwarning

        def show(message, category, filename, lineno, file=None, line=None):
            if issubclass(category, UserWarning):
                print(f"isstrack: warning: {cli_words(str(message))}", file=sys.stderr)
            else:
                original(message, category, filename, lineno, file, line)

        warnings.showwarning = show
        yield


def save_partial(args: argparse.Namespace, exc: SimulationInterrupted, meta: dict, model) -> None:
    """On Ctrl-C: write the samples computed so far (CSV and summary.json with
    ``"partial": true``) into ``--out``; the folder is recorded on the exception."""
    partial = exc.partial
    if partial is None or len(getattr(partial, "t", ())) == 0:
        return  # nothing computed yet
    from ..studies.paper import write_outputs

    partial.meta.update(meta, partial=True)
    partial.meta.setdefault("joint_kinds", list(model.joint_kinds))
    try:
        write_outputs(partial, args.out)
    except (IsstrackError, OSError, ValueError, IndexError):
        return  # the interruption is what the user hears about, not a failed rescue
    exc.saved_to = args.out  # type: ignore[attr-defined]
