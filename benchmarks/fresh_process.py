"""What a new process waits for (issue 20): ``import isstrack_pin``; import,
``load_robot("panda")``, ``ISSTrackingController(...)``, ``reset`` and the first ``step``; and
the same on the first use after installing (an empty ``NUMBA_CACHE_DIR``, so that every kernel
the step needs compiles).

Each figure comes from a fresh ``python`` subprocess with this process's environment, less
``PYTHONDONTWRITEBYTECODE`` (an installed package has its bytecode compiled; one unmeasured
process first writes it where it is missing). Inside it, the phases are timed with
``time.perf_counter``; "first torque" is the wall time from the parent's spawning the process
to the child's having the first torque (interpreter start-up included), and "bare python" the
same spawn-to-exit wall time of ``python -c pass`` for comparison. Warm figures are the
fastest and the median of several processes (timeit's convention on shared cores); the cold
one is one process, which also records whether the library announced the compilation on
stderr (:class:`~isstrack_pin.exceptions.CompilingKernelsWarning`).
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

__all__ = ["fresh_process_times"]

_FIRST_TORQUE = """
import time
t0 = time.perf_counter()
import isstrack_pin
t1 = time.perf_counter()
model = isstrack_pin.load_robot("panda")
t2 = time.perf_counter()
traj = isstrack_pin.SinusoidTrajectory(model.neutral(), 0.3, 0.25)
ctrl = isstrack_pin.ISSTrackingController(model, traj, kappa=5.0)
t3 = time.perf_counter()
ctrl.reset(0.0, model.neutral())
t4 = time.perf_counter()
tau = ctrl.step(1e-3, model.neutral())
t5 = time.perf_counter()
wall = time.time()
import json
print(json.dumps({"import_s": t1 - t0, "load_robot_s": t2 - t1, "controller_s": t3 - t2,
                  "reset_s": t4 - t3, "first_step_s": t5 - t4, "in_process_s": t5 - t0,
                  "wall_at_torque": wall, "torque_finite": bool(abs(tau).max() < 1e300)}))
"""

_IMPORT = """
import time
t0 = time.perf_counter()
import isstrack_pin
t1 = time.perf_counter()
import json, sys
print(json.dumps({"import_s": t1 - t0, "pinocchio_loaded": "pinocchio" in sys.modules,
                  "numba_loaded": "numba" in sys.modules}))
"""


def _child(script: str, env: dict) -> tuple[dict, float, str]:
    start = time.time()
    out = subprocess.run(
        [sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=900
    )
    wall = time.time() - start
    if out.returncode != 0:
        raise RuntimeError(f"fresh process failed:\n{out.stderr}")
    record = json.loads(out.stdout.strip().splitlines()[-1])
    if "wall_at_torque" in record:
        record["first_torque_s"] = record.pop("wall_at_torque") - start
    return record, wall, out.stderr


def _summary(records: list[dict]) -> dict:
    keys = [k for k, v in records[0].items() if isinstance(v, float)]
    out: dict = {f"{k}_min": min(r[k] for r in records) for k in keys}
    out.update({f"{k}_median": statistics.median(r[k] for r in records) for k in keys})
    return out


def fresh_process_times(runs: int, cold: bool) -> dict:
    """The figures of the module docstring; ``runs`` warm processes of each kind, and with
    ``cold`` one process on an empty numba cache (a minute or so on two cores)."""
    env = dict(os.environ)
    # as an installed package runs: with its bytecode cached (pip writes it at install time; a
    # shell with PYTHONDONTWRITEBYTECODE set would compile every module's source each time)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    _child(_FIRST_TORQUE, env)  # unmeasured: writes the bytecode where it is missing
    bare = [_child("import json; print(json.dumps({}))", env)[1] for _ in range(runs)]
    imports = []
    for _ in range(runs):
        rec, wall, _ = _child(_IMPORT, env)
        imports.append({**rec, "process_s": wall})
    first = [_child(_FIRST_TORQUE, env)[0] for _ in range(runs)]
    result: dict = {
        "runs": runs,
        "bare_python_s": min(bare),
        "import": {
            **_summary(imports),
            "pinocchio_loaded": imports[0]["pinocchio_loaded"],
            "numba_loaded": imports[0]["numba_loaded"],
        },
        "first_torque_warm": _summary(first),
        "bytecode_cached": True,
    }
    if cold:
        with tempfile.TemporaryDirectory(prefix="isstrack-cold-") as cache:
            rec, _, stderr = _child(_FIRST_TORQUE, dict(env, NUMBA_CACHE_DIR=cache))
        rec["announced"] = "CompilingKernelsWarning" in stderr or "compiling" in stderr
        rec["stderr"] = [line for line in stderr.splitlines() if "compil" in line][:3]
        result["first_torque_cold"] = rec
    return result
