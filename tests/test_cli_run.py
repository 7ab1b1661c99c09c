"""`lexstack compile`, `run` and `bench` as a user runs them."""
from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from lexstack.compiler.stack import CompiledStack
from lexstack.runtime.cli import main

from conftest import SPECS

UR5 = str(SPECS / "ur5_skin.stack")
TEST2 = str(SPECS / "scenarios" / "ur5-test2.yaml")


def test_compile_prints_the_structure_and_saves(tmp_path, capsys):
    out = tmp_path / "ur5"
    assert main(["compile", UR5, "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "levels (3):" in text
    assert "1. joint_limits: 12 rows (0 equalities, 12 inequalities)" in text
    assert "2. velocity_damper: 40 rows (0 equalities, 40 inequalities)" in text     # 8 cells × 5 rays
    assert "3. posture: 6 rows (6 equalities, 0 inequalities)" in text
    loaded = CompiledStack.load(out)
    assert [lv.n_rows for lv in loaded.levels] == [12, 40, 6]
    p = np.random.default_rng(0).normal(size=loaded.n_params)
    rows = loaded.evaluate_flat(p)
    assert rows[0].A.shape == (12, 6)
    # the least-squares last level comes with its normal equations, computed in the compiled function
    N, g = loaded.normal_equations()
    L, b = rows[-1].A, rows[-1].lb
    np.testing.assert_allclose(N, L.T @ L, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(g, L.T @ b, rtol=1e-12, atol=1e-12)
    # a last level of inequalities has none
    assert main(["compile", UR5, "-o", str(tmp_path / "np"), "--disable", "posture"]) == 0
    assert CompiledStack.load(tmp_path / "np").normal_equations() is None


@pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None, reason="no C compiler")
def test_codegen_builds_loads_and_caches_by_content(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("LEXSTACK_CACHE", str(tmp_path / "cache"))
    out = tmp_path / "ur5c"
    assert main(["compile", UR5, "-o", str(out), "--codegen", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    lib = info["codegen_library"]
    assert lib and lib.endswith(".so")
    loaded = CompiledStack.load(out)
    assert loaded.codegen_library == lib
    p = np.random.default_rng(1).normal(size=loaded.n_params)
    loaded.evaluate_flat(p)
    A, lb, ub, _ = loaded.stacked_rows()
    N, g = loaded.normal_equations()
    args = [p[a:b].reshape((slot.rows, slot.cols), order="F")
            for slot, (a, b) in ((slot, loaded.param_offsets[slot.name]) for slot in loaded.params)]
    ref = loaded.flat_vector(loaded.flat_source, args)
    # the stacked A row by row, then the two checks: the matrices' sum, the bounds' NaN count (none)
    assert np.allclose(np.concatenate([A.ravel(order="C"), lb, ub, N.ravel(order="F"), g]), ref[:-2], equal_nan=True)
    assert np.isclose(ref[-2], A.sum() + N.sum() + g.sum()) and ref[-1] == 0.0
    # the same content reuses the library; another spec gets another one
    assert main(["compile", UR5, "-o", str(tmp_path / "again"), "--codegen", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["codegen_library"] == lib
    assert main(["compile", UR5, "-o", str(tmp_path / "other"), "--codegen", "--json",
                 "--disable", "velocity_damper"]) == 0
    assert json.loads(capsys.readouterr().out)["codegen_library"] != lib


def test_run_json_log_and_plot(tmp_path, capsys):
    log_npz, log_csv, plot = tmp_path / "run.npz", tmp_path / "run.csv", tmp_path / "run.png"
    assert main(["run", UR5, "--scenario", TEST2, "--json", "--no-progress", "--duration", "2",
                 "--log", str(log_npz), "--plot", str(plot)]) == 0
    s = json.loads(capsys.readouterr().out)
    for key in ("ticks", "sim_time_s", "min_distance_m", "contacts", "final_joint_error_rad", "solver_failures",
                "fallback_ticks"):
        assert key in s
    assert s["ticks"] == 200
    data = np.load(log_npz)
    assert data["q"].shape == (200, 6)
    assert plot.stat().st_size > 10_000
    assert main(["run", UR5, "--scenario", TEST2, "--no-progress", "--duration", "0.5", "--log", str(log_csv)]) == 0
    header = log_csv.read_text().splitlines()[0]
    assert "q_shoulder_pan_joint" in header and "dist_skin_0" in header


def test_run_disable_unknown_task_is_a_clear_error(capsys):
    assert main(["run", UR5, "--scenario", TEST2, "--disable", "velocity_dampr", "--no-progress"]) == 1
    err = capsys.readouterr().err
    assert "no task named 'velocity_dampr'" in err and "velocity_damper" in err


def test_run_rejects_a_scenario_for_another_robot(capsys):
    talos = str(SPECS / "scenarios" / "balance-test1.yaml")
    assert main(["run", UR5, "--scenario", talos, "--no-progress"]) == 1
    assert "written for robot 'talos'" in capsys.readouterr().err


def test_viewer_without_display_is_a_usage_error(monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["run", UR5, "--scenario", TEST2, "--viewer"]) == 2
    assert "display" in capsys.readouterr().err


def test_bench_json(capsys):
    assert main(["bench", UR5, "--ticks", "100", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    for key in ("evaluate_median_us", "evaluate_p99_us", "solve_median_us", "solve_p99_us", "total_median_us",
                "total_p99_us", "overhead_ratio", "whole_qp_median_us", "whole_qp_ratio", "cpu_median_us",
                "cpu_p99_us", "total_max_us"):
        assert r[key] > 0
    assert r["state_noise"].startswith("estimator noise") and r["relaxed_ticks"] >= 0
    assert main(["bench", UR5, "--ticks", "20", "--json", "--state-noise", "none"]) == 0
    assert json.loads(capsys.readouterr().out)["state_noise"].startswith("none")


TIMING_KEYS = ("evaluate_", "solve_", "total_", "tick_", "peak_rss")


def test_a_ring_log_keeps_the_last_ticks_and_the_summary_of_every_tick():
    from lexstack.runtime.loading import prepare
    from lexstack.runtime.loop import RunOptions, Simulation
    infeasible = str(SPECS / "scenarios" / "ur5-infeasible.yaml")
    _, scenario, robot, compiled = prepare(UR5, infeasible)
    runs = {}
    for keep in (None, 37):
        result = Simulation(compiled, robot, scenario, RunOptions(log_ticks=keep)).run(14.0)
        runs[keep] = result
    full, ring = runs[None], runs[37]
    # the same run: every figure of the summary but the timings, though the ring kept 37 of 1,400 ticks
    same = {k: v for k, v in full.summary.items() if not k.startswith(TIMING_KEYS) and k != "ticks_over_period"}
    assert {k: ring.summary[k] for k in same} == same
    assert full.summary["relaxed_ticks"] > 0 and full.summary["damper_max_violation_mps"] > 0    # phase 2
    assert [p["relaxed_ticks"] for p in full.summary["phases"]] == [p["relaxed_ticks"] for p in ring.summary["phases"]]
    assert len(full.log["t"]) == 1400 and len(ring.log["t"]) == 37
    for key, arr in ring.log.items():
        if key in ("t_pack", "t_eval", "t_solve", "t_total", "cpu"):
            continue                                      # timed again: not equal from run to run
        assert np.array_equal(arr, full.log[key][-37:], equal_nan=True), key


def test_a_streamed_log_is_the_whole_runs_log_in_bounded_memory(tmp_path):
    from lexstack.runtime.loading import prepare
    from lexstack.runtime.loop import RunOptions, Simulation
    infeasible = str(SPECS / "scenarios" / "ur5-infeasible.yaml")
    _, scenario, robot, compiled = prepare(UR5, infeasible)
    full = Simulation(compiled, robot, scenario, RunOptions()).run(3.05)
    streamed = Simulation(compiled, robot, scenario, RunOptions(log_ticks=40, log_stream=str(tmp_path))).run(3.05)
    assert set(streamed.log) == set(full.log) and len(streamed.log["t"]) == 305      # 7 rings and a part
    for key, arr in full.log.items():
        if key in ("t_pack", "t_eval", "t_solve", "t_total", "cpu"):
            assert len(streamed.log[key]) == 305
            continue
        assert np.array_equal(streamed.log[key], arr, equal_nan=True), key
    assert sorted(p.name for p in tmp_path.iterdir())[0].endswith(".bin")


def test_run_state_noise_changes_what_the_controller_reads_not_the_start(capsys):
    """`run --state-noise estimator` hands the controller noisy states: the same 0.5 s run ends at
    another joint error than without noise (and the same one again with noise: seeded)."""
    out = {}
    for noise in ("none", "estimator", "estimator"):
        assert main(["run", UR5, "--duration", "0.5", "--no-progress", "--json", "--state-noise", noise]) == 0
        out.setdefault(noise, []).append(json.loads(capsys.readouterr().out)["final_joint_error_rad"])
    assert out["estimator"][0] == out["estimator"][1]
    assert out["estimator"][0] != out["none"][0]
