"""The embedding examples run as a user runs them, keep the damper rows and reach their goal."""
from __future__ import annotations

import re
import subprocess
import sys

from conftest import ROOT


def run_example(name: str) -> str:
    proc = subprocess.run([sys.executable, str(ROOT / "examples" / name)], capture_output=True, text=True,
                          timeout=300, cwd=ROOT / "tests")
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def number(pattern: str, text: str) -> float:
    m = re.search(pattern, text)
    assert m, text
    return float(m.group(1))


def test_embed_velocity():
    out = run_example("embed_velocity.py")
    assert number(r"final joint error ([\d.e+-]+) rad", out) < 1e-2
    assert number(r"damper rows active on (\d+) ticks", out) > 100          # the ball was seen
    assert number(r"worst row violation ([\d.e+-]+) m/s", out) < 1e-9       # and every damper row held
    assert number(r"(\d+) fallback ticks", out) == 0


def test_embed_mujoco():
    """Written with the public lexstack.mujoco alone: no lexstack.runtime internals."""
    assert "lexstack.runtime" not in (ROOT / "examples" / "embed_mujoco.py").read_text()
    out = run_example("embed_mujoco.py")
    assert number(r"final joint error ([\d.e+-]+) rad", out) < 1e-2
    assert number(r"damper rows active on (\d+) ticks", out) > 100
    assert number(r"closest reading ([\d.]+) mm", out) > 10                # never touched the ball
    assert number(r"(\d+) fallback ticks", out) == 0
