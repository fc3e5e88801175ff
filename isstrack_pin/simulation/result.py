"""The record of one closed-loop simulation, and its CSV form."""

from __future__ import annotations

import csv
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import IsstrackError

__all__ = ["SimulationResult"]

_VECTORS = ("q", "q_d", "p", "p_hat", "u", "qdot", "u_o", "u_d")
_OPTIONAL_VECTORS = ("u_applied", "q_measured")
_CSV_PREFIX = {
    "q": "q",
    "q_d": "qd",
    "p": "p",
    "p_hat": "p_hat",
    "u": "u",
    "qdot": "qdot",
    "u_o": "u_o",
    "u_d": "u_d",
    "u_applied": "u_applied",
    "q_measured": "q_measured",
}


@dataclass
class SimulationResult:
    """Samples of a closed-loop run at times ``t`` (N samples, n joints).

    Vectors have shape (N, n), scalars shape (N,). ``q``, ``qdot`` and ``p`` are the
    plant's true configuration, velocity and transformed momentum p = T(q)p0 (eq 10);
    ``p_hat`` and ``phi`` the observer's estimate and gain (eq 19); ``u`` the applied input,
    ``u_o`` the observer input (39), ``u_d`` the nominal input (57) along q_d; ``H_o`` (21),
    ``H_e`` (H̃_e of 33) and ``W`` (40) the storage functions. ``jump_times`` lists the
    observer's jump instants (a time appears once per jump). ``meta`` holds the scenario
    (robot, gains, tolerances) for summaries. Runs of the sampled loop also have
    ``u_applied``, the torque held on the plant (after actuator limits), and ``q_measured``,
    what the controller read (noise, counts, delay), both shape (N, n); else None.
    """

    t: np.ndarray
    q: np.ndarray
    q_d: np.ndarray
    p: np.ndarray
    p_hat: np.ndarray
    phi: np.ndarray
    u: np.ndarray
    H_o: np.ndarray
    H_e: np.ndarray
    W: np.ndarray
    qdot: np.ndarray
    u_o: np.ndarray
    u_d: np.ndarray
    jump_times: np.ndarray
    joint_names: tuple[str, ...] = ()
    meta: dict[str, Any] = field(default_factory=dict)
    u_applied: np.ndarray | None = None
    q_measured: np.ndarray | None = None

    @property
    def n(self) -> int:
        return self.q.shape[1]

    @property
    def q_e(self) -> np.ndarray:
        """Tracking error q - q_d (25), shape (N, n)."""
        return self.q - self.q_d

    @property
    def qe_norm(self) -> np.ndarray:
        """‖q_e(t)‖, shape (N,)."""
        return np.linalg.norm(self.q_e, axis=1)

    @property
    def p_tilde(self) -> np.ndarray:
        """Momentum estimation error p̂ - p (21), shape (N, n)."""
        return self.p_hat - self.p

    @property
    def n_jumps(self) -> int:
        return len(self.jump_times)

    def _columns(self) -> list[tuple[str, np.ndarray]]:
        n = self.n
        cols: list[tuple[str, np.ndarray]] = [("t", self.t)]

        def vec(attr: str) -> None:
            arr = getattr(self, attr)
            cols.extend((f"{_CSV_PREFIX[attr]}_{i + 1}", arr[:, i]) for i in range(n))

        for attr in ("q", "q_d", "p", "p_hat"):
            vec(attr)
        cols.append(("phi", self.phi))
        vec("u")
        cols += [("H_o", self.H_o), ("H_e", self.H_e), ("W", self.W), ("qe_norm", self.qe_norm)]
        for attr in ("qdot", "u_o", "u_d"):
            vec(attr)
        for attr in _OPTIONAL_VECTORS:
            if getattr(self, attr) is not None:
                vec(attr)
        # number of observer jumps at each sample's instant (k > 1 when several happen at once)
        jumps = np.array([np.count_nonzero(self.jump_times == t) for t in self.t], dtype=float)
        cols.append(("jump", jumps))
        return cols

    def to_csv(self, path: str | os.PathLike) -> Path:
        """Write the samples as CSV (columns t, q_i, qd_i, p_i, p_hat_i, phi, u_i, H_o, H_e, W,
        qe_norm, then qdot_i, u_o_i, u_d_i, for sampled runs u_applied_i and q_measured_i, and
        ``jump``, the number of jumps at that instant)."""
        path = Path(path)
        cols = self._columns()
        data = np.column_stack([c for _, c in cols])
        with path.open("w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow([name for name, _ in cols])
            writer.writerows([[repr(float(x)) for x in row] for row in data])
        return path

    @classmethod
    def from_csv(
        cls, path: str | os.PathLike, meta: dict[str, Any] | None = None
    ) -> SimulationResult:
        """Read a file written by :meth:`to_csv`; ``meta`` (e.g. the run's summary.json)
        supplies ``joint_names`` if it has them."""
        path = Path(path)
        try:
            with path.open(newline="") as fh:
                rows = list(csv.reader(fh))
            header, body = rows[0], np.array(rows[1:], dtype=float)
        except (OSError, IndexError, ValueError) as exc:
            raise IsstrackError(f"cannot read a simulation result from {path}: {exc}") from exc
        index = {name: i for i, name in enumerate(header)}
        try:
            n = sum(1 for name in header if name.startswith("q_") and name[2:].isdigit())
            if n == 0 or body.ndim != 2:
                raise KeyError("q_1")

            def vec(attr: str) -> np.ndarray:
                return body[:, [index[f"{_CSV_PREFIX[attr]}_{i + 1}"] for i in range(n)]]

            t = body[:, index["t"]]
            counts = np.rint(body[:, index["jump"]]).astype(int)
            return cls(
                t=t,
                **{attr: vec(attr) for attr in _VECTORS},
                **{
                    attr: vec(attr)
                    for attr in _OPTIONAL_VECTORS
                    if f"{_CSV_PREFIX[attr]}_1" in index
                },
                phi=body[:, index["phi"]],
                H_o=body[:, index["H_o"]],
                H_e=body[:, index["H_e"]],
                W=body[:, index["W"]],
                jump_times=np.repeat(t, np.maximum(counts, 0)),
                joint_names=tuple((meta or {}).get("joint_names") or ()),
                meta=dict(meta or {}),
            )
        except KeyError as exc:
            raise IsstrackError(
                f"{path} is not a result written by isstrack (missing column {exc})"
            ) from exc
