"""tdcac_arm speed, measured side by side with MuJoCo in one run (medians over repeats).

    python benchmarks/run.py [--json] [--repeats 5] [--smoke]

(``--smoke``: tiny sizes, seconds in all; a check that the benchmark still runs, not a
measurement -- tests/test_benchmarks.py runs it.)

Measures
1. UR5 plant steps/s with exact friction vs MuJoCo's Python-loop `mj_step` on the same
   URDF with frictionloss (benchmarks/plant_speed.py, interleaved repeats);
2. the standard UR5 scenario (`ur5_reversals`, 10 s simulated, L = 1 ms, 10 substeps,
   TDCAC) as a real-time factor (simulated s per wall s);
3. a 256-run gamma sweep of that scenario shortened to 0.2 s (benchmarks/ur5_sweep_short.toml:
   2000 plant steps per run), run by `tdcac_arm.runner.sweep` with the batch executor (one
   process, the batch's ABA on 2 threads; for reference also the per-run process executor
   on 2 processes), in env-steps/s, vs
   `mujoco.rollout` of 256 open-loop UR5 rollouts of 2000 steps on 2 threads (MuJoCo's is
   the plant alone, ours is the whole closed loop: sensor, estimator, controller, plant);
4. the linear motor's plant steps/s.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import plant_speed  # noqa: E402

from tdcac_arm.runner import sweep  # noqa: E402
from tdcac_arm.scenario import load_scenario  # noqa: E402

N_SWEEP, SWEEP_DURATION = 256, 0.2


def realtime_factor(repeats: int, duration: float | None = None) -> dict:
    sc = load_scenario("ur5_reversals", None if duration is None else {"duration": duration, "settle": 0.0})
    sc.run("tdcac")  # warm caches and compiled kernels
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        sc.run("tdcac")
        walls.append(time.perf_counter() - t0)
    w = statistics.median(walls)
    return {"ur5_realtime_factor": sc.duration / w, "ur5_scenario_wall_s": w,
            "ur5_scenario_walls_s": walls}


def our_sweep(repeats: int, executor: str = "batch", runs: int = N_SWEEP) -> float:
    gammas = [float(g) for g in np.geomspace(10.0, 1000.0, runs)]
    params = {"controllers.tdcac.gamma": gammas}
    scenario = str(Path(__file__).resolve().parent / "ur5_sweep_short.toml")
    steps = runs * int(round(SWEEP_DURATION / 1e-3)) * 10
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        d = sweep(scenario, params, "tdcac", executor=executor, workers=2)
        rates.append(steps / (time.perf_counter() - t0))
        assert len(d["runs"]) == runs and not any(r.get("error") for r in d["runs"])
    return statistics.median(rates)


def mujoco_rollout_rate(repeats: int, runs: int = N_SWEEP) -> float | None:
    try:
        import mujoco
        from mujoco import rollout
    except ImportError:
        return None
    m = plant_speed.mujoco_ur5(plant_speed.MOVING_COULOMB, 0.0)
    datas = [mujoco.MjData(m) for _ in range(2)]
    nstep = int(round(SWEEP_DURATION / m.opt.timestep))
    rng = np.random.default_rng(0)
    d = datas[0]
    nstate = mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    x0 = np.empty((runs, nstate))
    for i in range(runs):
        mujoco.mj_resetData(m, d)
        d.qvel[:] = rng.uniform(-1, 1, m.nv)
        mujoco.mj_getState(m, d, x0[i], mujoco.mjtState.mjSTATE_FULLPHYSICS)
    rollout.rollout(m, datas, x0, nstep=nstep)  # warm-up
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        rollout.rollout(m, datas, x0, nstep=nstep)
        rates.append(runs * nstep / (time.perf_counter() - t0))
    return statistics.median(rates)


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--json", action="store_true")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--smoke", action="store_true", help="tiny sizes: checks it runs, measures nothing")
    a = p.parse_args(argv)
    runs = 4 if a.smoke else N_SWEEP
    plant = (plant_speed.benchmark(seconds=0.05, repeats=1, block=200) if a.smoke
             else plant_speed.benchmark(repeats=a.repeats))
    out = {
        "ur5_steps_per_s": plant["ur5_steps_per_s"],
        "mujoco_steps_per_s": plant["mujoco_steps_per_s"],
        "ur5_step_ratio_vs_mujoco": plant["ur5_step_ratio_vs_mujoco"],
        "ur5_hold_ratio_vs_mujoco": plant["ur5_hold_ratio_vs_mujoco"],
        "linear_motor_steps_per_s": plant["linear_motor_steps_per_s"],
    }
    out.update(realtime_factor(1, 0.05) if a.smoke else realtime_factor(max(3, a.repeats // 2)))
    ours = our_sweep(1 if a.smoke else max(1, a.repeats // 2), "batch", runs)
    per_run = our_sweep(1, "process", runs)
    theirs = mujoco_rollout_rate(1 if a.smoke else a.repeats, runs)
    out.update({"sweep_env_steps_per_s": ours, "sweep_process_executor_env_steps_per_s": per_run,
                "mujoco_rollout_env_steps_per_s": theirs,
                "sweep_ratio_vs_mujoco_rollout": None if theirs is None else ours / theirs})
    if a.json:
        print(json.dumps(out, indent=1))
    else:
        for k, v in out.items():
            print(f"{k:36s} {v:.4g}" if isinstance(v, float) else f"{k:36s} {v}")
    return out


if __name__ == "__main__":
    main()
