"""Balance trials (thesis chapter 3): support polygon, plots of the capture point and the reach."""
from __future__ import annotations

from pathlib import Path

import numpy as np


def plot_balance(path: str | Path, log: dict, summary: dict, title: str) -> None:
    """CoM and capture point (estimated by the controller, true in the simulator) against the
    support polygon, and the distance of the frame a task drives to its target (the hand's, in a reach)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = log["t"]
    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    poly = log.get("support_polygon")
    for i, axis in enumerate("xy"):
        ax = axes[i]
        ax.plot(t, log["cp_est"][:, i] * 100, color="tab:blue", lw=1.2, label="capture point (controller)")
        ax.plot(t, log["cp_true"][:, i] * 100, color="tab:red", lw=1.2, label="capture point (true)")
        ax.plot(t, log["com_est"][:, i] * 100, color="tab:blue", ls=":", lw=1.0, label="CoM (controller)")
        ax.plot(t, log["com_true"][:, i] * 100, color="tab:red", ls=":", lw=1.0, label="CoM (true)")
        if poly is not None and len(poly):
            for edge in (poly[:, i].min(), poly[:, i].max()):
                ax.axhline(edge * 100, color="k", ls="--", lw=0.8)
        ax.set_ylabel(f"{axis} [cm]")
        ax.legend(loc="best", fontsize=7, ncol=2)
    axes[0].set_title(title + (f" — fell at {summary['fall_time_s']:.2f} s" if summary.get("fell") else ""),
                      fontsize=10)
    ax = axes[2]
    if "target" in log:
        d = np.linalg.norm(log["reach_pos"] - log["target"], axis=1) * 1000
        ax.plot(t, d, color="tab:green", lw=1.2)
    frame = str(log["reach_frame"]) if "reach_frame" in log else "hand"
    ax.set_ylabel(f"{frame} to target [mm]")
    ax.set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
