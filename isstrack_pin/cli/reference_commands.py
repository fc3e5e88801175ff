"""``isstrack check-reference``: can the robot track this reference? Position, velocity and
torque limits along q_d and the sample period against the reference's fastest content.

Exit codes: 0 nothing found, 1 a problem found (each printed on one line), 2 bad input.
"""

from __future__ import annotations

import argparse

from .checks import positive
from .options import CLIError, add_robot, command, floats, load_model
from .reference_options import add_reference_options, build_reference, slowing_line

__all__ = ["cmd_check_reference"]


def _setup(p: argparse.ArgumentParser) -> None:
    add_robot(p)
    add_reference_options(p)
    g = p.add_argument_group("what is checked")
    g.add_argument(
        "--t-end", type=positive, default=10.0, help="checked on [0, T] s (default %(default)s)"
    )
    g.add_argument(
        "--control-rate",
        type=positive,
        default=None,
        metavar="HZ",
        help="the sampled loop's rate: its period against the reference's fastest content",
    )
    g.add_argument(
        "--torque-limits",
        default="urdf",
        help="'urdf' (<limit effort>; joints without one are not checked), comma-separated "
        "|u| limits, or 'none' (default %(default)s)",
    )
    g.add_argument(
        "--velocity-limits",
        default="urdf",
        help="'urdf', comma-separated |q̇| limits, or 'none' (default %(default)s)",
    )
    g.add_argument("--samples", type=int, default=2048, help="times checked (default 2048)")


def _limits(text: str, option: str):
    if text in ("urdf", "none"):
        return None if text == "none" else "urdf"
    try:
        values = floats(text)
    except argparse.ArgumentTypeError as exc:
        raise CLIError(f"{option}: {exc}") from exc
    return values[0] if len(values) == 1 else values


@command(
    "check-reference",
    "can the robot track the reference? joint, velocity and torque limits along q_d, the "
    "sample period (exit 1 if not)",
    _setup,
)
def cmd_check_reference(args: argparse.Namespace) -> int:
    from ..studies.reference_check import check_reference

    if args.samples < 16:
        raise CLIError("--samples must be at least 16")
    model = load_model(args)
    reference = build_reference(args, model)
    period = None if args.control_rate is None else 1.0 / args.control_rate
    check = check_reference(
        model,
        reference.trajectory,
        (0.0, args.t_end),
        sample_period=period,
        velocity_limits=_limits(args.velocity_limits, "--velocity-limits"),
        torque_limits=_limits(args.torque_limits, "--torque-limits"),
        samples=args.samples,
    )
    head = f"{args.trajectory} reference on {args.robot}, t ∈ [0, {args.t_end:g}] s: "
    head += f"fastest content {check.fastest_frequency:.3g} Hz"
    if check.fastest_frequency:
        head += f", sample period at most {check.max_sample_period:.3g} s"
    print(head)
    slowed = slowing_line(reference, args.t_end)
    if slowed is not None:
        print(f"  {slowed}")
    for line in check.lines():
        print(f"  {line}")
    print("it can be tracked" if check.ok else f"{len(check.problems)} problem(s) found")
    return 0 if check.ok else 1
