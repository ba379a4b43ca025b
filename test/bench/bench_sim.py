"""Benchmark (not a test): real-time factor of the in-process closed loop at the configured 1 kHz.

    .venv/bin/python test/bench/bench_sim.py [--duration S] [--batch N] [--batch-duration S]

Prints simulated seconds per wall-clock second for: the linear force model (one run of the step sequence),
the coil force model (if msbs_core.rig provides load_rig), a batch of N seeds of the linear model run one
after the other in this process (aggregate simulated time / wall time), and the same N seeds run in lock-step
by the vectorised msbs_core.sim.batch.BatchSimulation (aggregate, and its largest pose difference from the
sequential runs).  Targets on the 2-core project machine: linear >= 100x, coil >= 5x, single process.
"""
from __future__ import annotations

import argparse
import time

import numpy as np
from msbs_core.errors import ConfigError
from msbs_core.sim import experiments as ex
from msbs_core.sim.batch import BatchSimulation
from msbs_core.sim.run_config import load_run_config
from msbs_core.sim.simulation import Schedule, Simulation


def rtf(sim: Simulation, schedule: Schedule) -> tuple[float, float]:
    t0 = time.perf_counter()
    traj = sim.run(schedule)
    wall = time.perf_counter() - t0
    simulated = len(traj.t) * sim.dt
    return simulated / wall, wall


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--duration', type=float, default=12.5, help='s simulated per single run')
    ap.add_argument('--batch', type=int, default=100)
    ap.add_argument('--batch-duration', type=float, default=1.0)
    ap.add_argument('--substeps', type=int, help='override plant.substeps (default: config/sim.yaml)')
    args = ap.parse_args()

    cfg = load_run_config(overrides={'plant': {'substeps': args.substeps}} if args.substeps else None)
    sim = Simulation(cfg, seed=0)
    sched = ex.step_schedule(sim.config, sim.spec.equilibrium)
    sched.duration = args.duration
    print(f'control rate {1 / sim.dt:.0f} Hz, RK4 sub-steps {sim.plant.substeps}')
    f, wall = rtf(sim, sched)
    print(f'linear  single run : {f:8.1f}x real time ({args.duration:.1f} s in {wall:.2f} s, '
          f'{1e6 * wall / (args.duration / sim.dt):.1f} us per period)')
    try:
        coil = Simulation(cfg, seed=0, model='coil')
    except ConfigError as exc:
        print(f'coil    single run : not available ({exc})')
    else:
        short = Schedule(min(args.duration, 2.0), setpoints=sched.setpoints[:2])
        f, wall = rtf(coil, short)
        print(f'coil    single run : {f:8.1f}x real time ({short.duration:.1f} s in {wall:.2f} s)')
    short = Schedule(args.batch_duration, setpoints=sched.setpoints[:2])
    t0 = time.perf_counter()
    poses = []
    for seed in range(args.batch):
        sim.reset(seed)
        poses.append(sim.run(short).pose)
    wall = time.perf_counter() - t0
    total = args.batch * args.batch_duration
    print(f'linear  {args.batch} seeds  : {total / wall:8.1f}x real time aggregate ({total:.0f} s in {wall:.2f} s)')
    batch = BatchSimulation(cfg, seeds=range(args.batch))
    t0 = time.perf_counter()
    bt = batch.run(short)
    wall = time.perf_counter() - t0
    dev = max(float(np.max(np.abs(bt.trajectory(n).pose - p))) for n, p in enumerate(poses))
    print(f'linear  {args.batch} seeds  : {total / wall:8.1f}x real time aggregate, vectorised batch '
          f'({total:.0f} s in {wall:.2f} s; max pose difference from the sequential runs {dev:.1e})')


if __name__ == '__main__':
    main()
