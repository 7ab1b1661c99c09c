"""Run outputs: logs (.npz / .csv), plots in the thesis' figure layout, and text summaries."""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np


def save_log(path: str | Path, log: dict, joint_names: list[str], summary: dict) -> None:
    """Write the per-tick log as .npz (all arrays) or .csv (one row per tick)."""
    p = Path(path)
    if p.suffix == ".npz":
        np.savez_compressed(p, joint_names=np.array(joint_names), **log)
        return
    if p.suffix != ".csv":
        raise ValueError(f"log file must end in .npz or .csv, got '{p.name}'")
    n = len(log["t"])
    cols = {"t": log["t"], "status": log["status"], "contacts": log["contacts"]}
    base = log.get("base")
    if base is not None and np.isfinite(base).any():            # a floating base's pose
        for c, name in enumerate(("x", "y", "z", "qx", "qy", "qz", "qw")):
            cols[f"base_{name}"] = base[:, c]
    for key in ("com_est", "com_true", "cp_est", "cp_true"):
        if key in log and np.isfinite(log[key]).any():
            cols[f"{key}_x"], cols[f"{key}_y"] = log[key][:, 0], log[key][:, 1]
    for i, j in enumerate(joint_names):
        cols[f"q_{j}"] = log["q"][:, i]
        cols[f"qref_{j}"] = log["q_ref"][:, i]
        cols[f"cmd_{j}"] = log["cmd"][:, i]
    for key, arr in log.items():
        if key.startswith("dist_"):
            for c in range(arr.shape[1]):
                cols[f"{key}_{c}"] = arr[:, c]
    cols["t_eval_us"] = log["t_eval"] * 1e6
    cols["t_solve_us"] = log["t_solve"] * 1e6
    cols["t_total_us"] = log["t_total"] * 1e6
    with p.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for k in range(n):
            w.writerow([f"{cols[c][k]:.9g}" for c in cols])


def moved_most(q: np.ndarray, k: int) -> list[int]:
    """The ``k`` joints (columns of q, ticks × joints) whose positions spanned the widest range in the
    log, in joint order (the first ``k`` joints when none moved)."""
    if not q.size:
        return list(range(min(k, q.shape[1] if q.ndim == 2 else 0)))
    span = np.nanmax(q, axis=0) - np.nanmin(q, axis=0)
    chosen = np.argsort(-span, kind="stable")[:k]
    return sorted(int(i) for i in chosen)


def min_distance_series(log: dict, ranges: dict[str, float]) -> np.ndarray:
    """Minimum skin reading per tick [m]; 'nothing seen' is drawn at the sensor range."""
    series = []
    for key, arr in log.items():
        if key.startswith("dist_"):
            rng = ranges.get(key[5:], np.nan)
            a = np.where((arr >= 0) & np.isfinite(arr), arr, rng)
            series.append(a.min(axis=1) if a.shape[1] else np.full(len(log["t"]), rng))
    return np.min(series, axis=0) if series else np.full(len(log["t"]), np.nan)


def plot_run(path: str | Path, log: dict, joint_names: list[str], summary: dict, title: str,
             ranges: dict[str, float], d_min: float | None = None, cell: int | None = None) -> None:
    """Thesis layout (Fig. 2.11–2.15): minimum cell distance on top (and the distance_damper
    distances), tracking of the three joints that moved most below; with synthetic distances, also
    the rate and bound of one cell (Fig. 2.16–2.17)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = log["t"]
    extra = cell is not None and "damper_rate" in log and log["damper_rate"].shape[1] > cell
    n_rows = 4 + (1 if extra else 0)
    fig, axes = plt.subplots(n_rows, 1, figsize=(8, 2.0 * n_rows + 0.6), sharex=True)
    ax = axes[0]
    if any(key.startswith("dist_") for key in log):
        ax.plot(t, min_distance_series(log, ranges) * 100, color="tab:red", lw=1.2, label="min cell distance")
    gauge = log.get("distance_m")
    if gauge is not None and gauge.size and np.isfinite(gauge).any():
        with np.errstate(all="ignore"):
            closest = np.nanmin(np.where(np.isfinite(gauge), gauge, np.nan), axis=1)
        ax.plot(t, closest * 100, color="tab:orange", lw=1.2, label="distance_damper distance (within influence)")
    if d_min is not None:
        ax.axhline(d_min * 100, color="k", ls="--", lw=0.8, label="d_min")
    ax.set_ylabel("distance [cm]")
    ax.legend(loc="lower left", fontsize=8)
    ax.set_title(title, fontsize=10)
    for row, i in enumerate(moved_most(log["q"], 3)):
        ax = axes[1 + row]
        ax.plot(t, log["q"][:, i], color="tab:blue", lw=1.2, label="q")
        if not np.all(np.isnan(log["q_ref"][:, i])):
            ax.plot(t, log["q_ref"][:, i], color="tab:gray", ls="--", lw=1.0, label="q_ref")
        ax.set_ylabel(f"{joint_names[i]}\n[rad]", fontsize=8)
        ax.legend(loc="lower right", fontsize=8)
    if extra:
        ax = axes[-1]
        n_cells = log["damper_rate"].shape[1]
        opposite = (cell + n_cells // 2) % n_cells
        for c, color in ((cell, "tab:green"), (opposite, "tab:purple")):
            ax.plot(t, log["damper_rate"][:, c] * 1000, color=color, lw=1.2, label=f"cell {c} rate nᵀJq̇")
            bound = log["damper_bound"][:, c] * 1000
            ax.plot(t, np.where(np.isfinite(bound), bound, np.nan), color=color, ls="--", lw=0.8,
                    label=f"cell {c} bound K(d − d_min)")
        finite = log["damper_bound"][:, [cell, opposite]] * 1000
        finite = finite[np.isfinite(finite)]
        if finite.size:
            ax.set_ylim(finite.min() - 1.5, finite.max() + 1.5)
        ax.set_ylabel("rate [mm/s]")
        ax.legend(loc="lower left", fontsize=7, ncol=2)
        axes[0].set_ylim(0, 10)
    # a planned reference's queries (on a stall, or on a blocked path ahead): green where a path was
    # planned, red where none was found (the legend names the first of each kind)
    labelled = set()
    for event in summary.get("plan_events", ()):
        if event.get("outcome") in ("stale", "abandoned", "dropped", "worker_failed"):
            continue                      # drawn: the queries whose answer was used or found no path
        planned = event["result"] == "ok"
        why = "blocked ahead" if event.get("trigger") == "ahead" else "stall"
        label = None
        if (why, planned) not in labelled:
            labelled.add((why, planned))
            label = f"{why}: replanned" if planned else f"{why}: no path ({event['result']})"
        for k, ax in enumerate(axes):
            ax.axvline(event["time_s"], color="tab:green" if planned else "tab:red",
                       ls=":" if why == "stall" else "-", lw=1.0 if why == "stall" else 0.5,
                       label=label if k == 0 else None)
    if summary.get("plan_events"):
        axes[0].legend(loc="lower left", fontsize=8)
    fallback = log["status"] == 2
    if fallback.any():
        for ax in axes:
            ax.fill_between(t, 0, 1, where=fallback, color="orange", alpha=0.2, transform=ax.get_xaxis_transform())
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def format_summary(summary: dict) -> str:
    """A short human-readable summary."""
    keys = ["ticks", "sim_time_s", "min_distance_m", "min_clearance_m", "contacts", "final_joint_error_rad",
            "fell", "fall_time_s", "task_time_s", "task_error_mm", "cycles", "held_s", "replans", "replans_ahead",
            "plan_failures", "plans_dropped", "plans_stale", "plans_abandoned", "plan_latency_p50_s",
            "plan_latency_p99_s", "plan_in_flight_s", "plan_wait_s", "planning_s", "solver_failures",
            "fallback_ticks", "relaxed_ticks", "sensor_faults", "evaluate_median_us", "solve_median_us",
            "total_median_us", "total_p99_us", "tick_us", "tick_cpu_us", "ticks_over_period", "missed_periods"]
    lines = []
    for k in keys:
        if k in summary and summary[k] is not None:
            v = summary[k]
            if isinstance(v, dict):
                v = ", ".join(f"{a} {b:g}" for a, b in v.items())
            lines.append(f"  {k:24s} {v:.6g}" if isinstance(v, float) else f"  {k:24s} {v}")
    for ph in summary.get("phases", []):
        lines.append(f"  phase {ph['name']}: " + ", ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}"
                                                        for k, v in ph.items() if k != "name"))
    return "\n".join(lines)
