"""The ``<inertial>`` of every URDF link, checked before Pinocchio sees it.

Pinocchio reads a URDF through urdfdom, which on a value that is not a finite number
(``nan``, ``inf``, ``1e400``, ``abc``, a missing ``ixy``) prints a C++ error on stderr and
drops that link's whole inertial: the robot then loads with part of its mass missing. And
it accepts any finite numbers, so a negative mass or an inertia no rigid body can have
loads and runs. :func:`check_urdf_inertials` refuses both with one line naming the link and
the value:

* **numbers** (every link): ``<mass value>``, the six ``<inertia>`` entries and the
  ``<origin xyz rpy>`` of ``<inertial>`` are present (where urdfdom needs them) and finite;
* **physics** (links that move, see below): the mass is not negative; the inertia about the
  centre of mass is positive semi-definite and its principal moments obey the triangle
  inequality I₁ + I₂ ≥ I₃ (together: the pseudo-inertia ½tr(I)·1 − I is positive
  semi-definite, the condition for a mass distribution to exist), each up to
  :data:`ROUNDING` of their sum; a link with zero mass has zero inertia unless it is welded
  (fixed joints) to a link with mass, whose body then simply carries it (pybullet_data's
  Panda gives its flange ``panda_link8`` inertia without mass).

The tolerance is for rounding: printing every entry of a plate's or a rod's inertia (which
sit on the boundary I₁ + I₂ = I₃) with three significant digits moves the triangle
inequality by up to 0.42 % of the trace (measured over random point clouds). The example
robots and pybullet_data files that break it do so by at most 0.4 % (xArm6's link2,
pybullet's TwoJointRobot: accepted) or by at least 2.1 % (the mini cheetah's thighs; up to
100 %: refused).

Links welded to the fixed base (the root and links joined to it by fixed joints only) get
the number checks alone: nothing of theirs enters M(q) or V(q) (eq 1), and several real
files give them placeholder values (pybullet_data's iiwa and cartpole: zero mass with unit
inertia). Entries below :data:`NOISE` times the file's largest inertia count as zero
(iCub's CAD export writes ±5e-20 kg·m² for zero).

Why not yourdfpy's parse (which ``load_robot`` uses to rewrite the file): it fills a missing
inertia entry with 1.0 where urdfdom drops the inertial, its parse errors do not name the
link, and it returns the origin as a matrix, not the ``rpy`` as written.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from xml.etree.ElementTree import Element

import numpy as np

from ..exceptions import InertialError

__all__ = ["INERTIA_KEYS", "NOISE", "ROUNDING", "check_urdf_inertials"]

#: The six entries of ``<inertia>``, all required by urdfdom.
INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
#: Tolerance of the positive semi-definiteness and triangle checks, relative to the trace.
ROUNDING = 1e-2
#: Inertia entries below NOISE × (the file's largest trace) are treated as zero.
NOISE = 1e-9


def _number(text: str | None, tag: str, attr: str) -> float:
    """``text``, the attribute ``attr`` of ``<tag>``, as a finite float; else an error
    showing it as written."""
    if text is None:
        raise ValueError(f"<{tag}> has no {attr}")
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f'<{tag} {attr}="{text}"> is not a number') from None
    if not math.isfinite(value):
        raise ValueError(f'<{tag} {attr}="{text}"> is not a finite number')
    return value


def _vector(text: str | None, attr: str) -> None:
    """Check the ``xyz``/``rpy`` of ``<origin>``: three finite numbers (absent: zeros)."""
    if text is None:
        return
    parts = text.split()
    try:
        finite = len(parts) == 3 and all(math.isfinite(float(p)) for p in parts)
    except ValueError:
        finite = False
    if not finite:
        raise ValueError(f'<origin {attr}="{text}"> is not three finite numbers')


class _Inertial:
    """One link's mass (kg) and 3×3 inertia about its centre of mass (kg·m²), as written."""

    def __init__(self, element: Element) -> None:
        origin = element.find("origin")
        if origin is not None:
            _vector(origin.get("xyz"), "xyz")
            _vector(origin.get("rpy"), "rpy")
        mass = element.find("mass")
        if mass is None:
            raise ValueError("<inertial> has no <mass>")
        self.mass = _number(mass.get("value"), "mass", "value")
        inertia = element.find("inertia")
        if inertia is None:
            raise ValueError("<inertial> has no <inertia>")
        self.entries = {k: _number(inertia.get(k), "inertia", k) for k in INERTIA_KEYS}
        e = self.entries
        self.matrix = np.array(
            [
                [e["ixx"], e["ixy"], e["ixz"]],
                [e["ixy"], e["iyy"], e["iyz"]],
                [e["ixz"], e["iyz"], e["izz"]],
            ]
        )

    def written(self) -> str:
        """The six entries as in the file, e.g. ``ixx=0.1 ixy=0 ... izz=0.1``."""
        return " ".join(f"{k}={v:.6g}" for k, v in self.entries.items())


def _static_links(root: Element) -> set[str]:
    """The root link(s) and every link joined to them by fixed joints only."""
    children: dict[str, list[tuple[str, str]]] = {}
    child_links = set()
    for joint in root.findall("joint"):
        parent, child = joint.find("parent"), joint.find("child")
        if parent is None or child is None:
            continue  # a malformed joint: yourdfpy and urdfdom say so after this check
        children.setdefault(parent.get("link", ""), []).append(
            (child.get("link", ""), joint.get("type", ""))
        )
        child_links.add(child.get("link", ""))
    static = {link.get("name", "") for link in root.findall("link")} - child_links
    stack = list(static)
    while stack:
        for name, kind in children.get(stack.pop(), ()):
            if kind == "fixed" and name not in static:
                static.add(name)
                stack.append(name)
    return static


def _welded_mass(root: Element, masses: dict[str, float]) -> dict[str, float]:
    """For each link, the mass of the rigid body it belongs to (itself and every link
    joined to it by fixed joints)."""
    body = {name: name for name in masses}

    def find(name: str) -> str:
        while body.get(name, name) != name:
            name = body[name]
        return name

    for joint in root.findall("joint"):
        parent, child = joint.find("parent"), joint.find("child")
        if joint.get("type") == "fixed" and parent is not None and child is not None:
            body[find(child.get("link", ""))] = find(parent.get("link", ""))
    total: dict[str, float] = {}
    for name, mass in masses.items():
        total[find(name)] = total.get(find(name), 0.0) + mass
    return {name: total[find(name)] for name in masses}


def _physics_problem(inertial: _Inertial, body_mass: float, noise: float) -> str | None:
    """What makes this inertial impossible for a rigid body, or None."""
    m, inertia = inertial.mass, inertial.matrix
    if m < 0:
        return f"its mass {m:.6g} kg is negative"
    nonzero = bool(np.abs(inertia).max() > noise)
    if m == 0 and nonzero and body_mass <= 0:
        return (
            f"it has zero mass but a non-zero inertia ({inertial.written()} kg·m²) and no "
            "link welded to it has mass"
        )
    lam = np.linalg.eigvalsh(inertia)  # ascending principal moments
    tol = ROUNDING * abs(float(lam.sum())) + noise
    shown = np.where(np.abs(lam) <= noise, 0.0, lam)  # CAD noise (±1e-20) printed as 0
    if lam[0] < -tol:
        return (
            f"its inertia ({inertial.written()} kg·m²) is not positive semi-definite: "
            f"principal moments {', '.join(f'{v:.3g}' for v in shown)} kg·m²"
        )
    if lam[0] + lam[1] < lam[2] - tol:
        gap = (lam[2] - lam[0] - lam[1]) / lam.sum()
        return (
            f"its inertia ({inertial.written()} kg·m²) breaks the triangle inequality: "
            f"principal moments {shown[0]:.3g} + {shown[1]:.3g} < {shown[2]:.3g} kg·m² (by "
            f"{100 * gap:.3g} % of their sum; no rigid body has such an inertia)"
        )
    return None


def check_urdf_inertials(root: Element, origin: str, *, physics: bool = True) -> None:
    """Check the ``<inertial>`` of every ``<link>`` of the URDF ``root`` (see the module
    docstring).

    Args:
        root: the parsed ``<robot>`` element.
        origin: the file, robot name or ``"<xml string>"``, for the message.
        physics: also check that the masses and inertias are physically possible; the
            number checks always apply (urdfdom would drop a broken inertial).

    Raises:
        InertialError: one line naming the first bad link, its value and the fix.
    """
    where = Path(origin).name if os.sep in origin else origin
    inertials: dict[str, _Inertial] = {}
    for link in root.findall("link"):
        element = link.find("inertial")
        if element is None:
            continue
        name = link.get("name", "")
        try:
            inertials[name] = _Inertial(element)
        except ValueError as exc:
            raise InertialError(
                f"URDF ({where}): link {name!r}: {exc} (urdfdom would drop this link's "
                "inertial and load the robot without it). Fix the link's <inertial>."
            ) from None
    if not physics or not inertials:
        return
    noise = NOISE * max(abs(float(np.trace(i.matrix))) for i in inertials.values())
    static = _static_links(root)
    body_mass = _welded_mass(root, {n: i.mass for n, i in inertials.items()})
    for name, inertial in inertials.items():
        if name in static:
            continue  # welded to the fixed base: nothing of it enters M(q) or V(q)
        problem = _physics_problem(inertial, body_mass[name], noise)
        if problem:
            raise InertialError(
                f"URDF ({where}): link {name!r}: {problem}. Fix the link's <inertial>, or "
                "pass check_inertials=False to load it as written."
            )
