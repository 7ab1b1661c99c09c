"""What every benchmark script reports alike: timing statistics, the machine, package versions.

Imported by the scripts in this folder (``python benchmarks/NAME.py`` puts the folder on the path)."""
from __future__ import annotations

import hashlib
import os
import platform
import subprocess
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def stats(seconds) -> dict:
    """Median, p10, p90, p99, max [µs] and the count of a sample of durations [s]."""
    a = np.asarray(seconds) * 1e6
    return {"median_us": round(float(np.median(a)), 2), "p10_us": round(float(np.percentile(a, 10)), 2),
            "p90_us": round(float(np.percentile(a, 90)), 2), "p99_us": round(float(np.percentile(a, 99)), 2),
            "max_us": round(float(a.max()), 2), "n": int(a.size)}


def noisy_states(robot, states, noise=None):
    """``states`` [(q, v, t)] as the controller would read them through a state estimator's noise
    (lexstack.runtime.noise; default the good estimator's, seeded): the same list for every peer."""
    from lexstack.runtime.noise import ESTIMATOR
    sample = (noise or ESTIMATOR).sampler(robot.model, robot.floating)
    return [(*sample(q, v), t) for q, v, t in states]


def record_states(spec_path: str, scenario_path: str, codegen: bool, seconds: float | None = None):
    """A lexstack simulation of the scenario (its whole length, or its first ``seconds``):
    (scenario, robot, compiled stack, every tick's (q, v, t) as the controller saw it, the run's
    summary)."""
    from lexstack.runtime.loading import prepare
    from lexstack.runtime.loop import RunOptions, Simulation

    spec, scenario, robot, compiled = prepare(spec_path, scenario_path, (), codegen)
    sim = Simulation(compiled, robot, scenario, RunOptions(clearance=False, detailed_log=False))
    states = []
    inner = sim.controller.step

    def recording(state, sensors=None, references=None, *, time_s=None):
        states.append((np.array(state.q, dtype=float), np.array(state.v, dtype=float), time_s))
        return inner(state, sensors, references, time_s=time_s)

    sim.controller.step = recording
    summary = sim.run(seconds).summary
    return scenario, robot, compiled, states, summary


def machine_info() -> dict:
    """CPU model, cores, Python, numpy, pinocchio, and the lexstack commit the run measured (with a
    digest of uncommitted changes to the package, so runs on different trees can be told apart)."""
    model = "?"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    info = {"cpu_model": model, "cores": os.cpu_count(), "python": platform.python_version(),
            "platform": platform.platform(), "numpy": np.__version__,
            "OPENBLAS_CORETYPE": os.environ.get("OPENBLAS_CORETYPE")}
    try:
        import pinocchio
        info["pinocchio"] = pinocchio.__version__
    except ImportError:
        pass
    try:
        info["lexstack_commit"] = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                                                 capture_output=True, text=True, check=True).stdout.strip()
        diff = subprocess.run(["git", "-C", str(ROOT), "diff", "HEAD", "--", "api", "compiler", "dsl", "runtime"],
                              capture_output=True, text=True, check=True).stdout
        info["lexstack_uncommitted_changes"] = bool(diff)
        info["lexstack_tree_digest"] = hashlib.sha1((info["lexstack_commit"] + diff).encode()).hexdigest()[:12]
    except (OSError, subprocess.CalledProcessError):
        pass
    return info


def version(pkg: str) -> str:
    """An installed distribution's version, or '?'."""
    import importlib.metadata as md
    try:
        return md.version(pkg)
    except md.PackageNotFoundError:
        return "?"
