"""The FR3 torque tick of ``specs/fr3_torque.stack`` against the same spec at an earlier commit, in one
process, on the same states: those of a 3 s closed-loop run of the earlier spec in lexstack's own
MuJoCo simulation (``specs/scenarios/fr3-start.yaml``), replayed in alternating batches of 100.

    python benchmarks/fr3_torque_ab.py [--before 5105dbf]

Each controller follows its own commands (the torque rate rows continue from the command it sent
last), so the two solve the same states with their own histories. Prints the step's median, p99
and max [µs] and the statuses of each, and the ratio of the medians (after / before)."""
from __future__ import annotations

import argparse
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

import lexstack
from lexstack.runtime.controller import RobotState
from lexstack.runtime.loading import find_file

from _common import record_states  # noqa: E402 - this folder's shared helpers

ROOT = Path(__file__).resolve().parents[1]
SPEC = "specs/fr3_torque.stack"
BATCH = 100
#: the first steps of each controller (its caches filling) are left out of the statistics
SKIP = 50


def spec_at(commit: str, folder: Path) -> str:
    """The path of a copy of SPEC as it was at ``commit``."""
    text = subprocess.run(["git", "-C", str(ROOT), "show", f"{commit}:{SPEC}"], capture_output=True, text=True,
                          check=True).stdout
    path = folder / "fr3_torque_before.stack"
    path.write_text(text, encoding="utf-8")
    return str(path)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--before", default="5105dbf", help="the commit to compare with (default: 5105dbf)")
    parser.add_argument("--seconds", type=float, default=3.0, help="the recorded run's length [s]")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        before = spec_at(args.before, Path(folder))
        states = [(q, v) for q, v, _ in
                  record_states(before, str(find_file("fr3-start.yaml")), False, args.seconds)[3]]
        controllers = {"before": lexstack.load(before), "after": lexstack.load(str(ROOT / SPEC))}
        times = {k: [] for k in controllers}
        statuses: dict[str, dict[str, int]] = {k: {} for k in controllers}
        for c in controllers.values():
            c.reset(RobotState(*states[0]))
        for start in range(0, len(states), BATCH):
            order = list(controllers.items())
            if (start // BATCH) % 2:
                order.reverse()
            for name, c in order:
                for q, v in states[start:start + BATCH]:
                    t0 = time.perf_counter()
                    step = c.step(RobotState(q, v))
                    times[name].append(time.perf_counter() - t0)
                    statuses[name][step.status.value] = statuses[name].get(step.status.value, 0) + 1
    print(f"{len(states)} states; before = {SPEC} at {args.before}")
    for name in controllers:
        a = np.array(times[name][SKIP:]) * 1e6
        print(f"{name}: median {np.median(a):.1f} p99 {np.percentile(a, 99):.1f} max {a.max():.1f} us {statuses[name]}")
    print(f"ratio after/before median {np.median(times['after'][SKIP:]) / np.median(times['before'][SKIP:]):.3f}")


if __name__ == "__main__":
    main()
