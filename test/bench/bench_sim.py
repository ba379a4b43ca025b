"""Benchmark (not a test): real-time factor and cost per control period of the in-process closed loop at 1 kHz,
the Python reference beside the compiled kernel, in one run.

    .venv/bin/python test/bench/bench_sim.py [--duration S] [--batch N] [--batch-duration S] [--substeps N]

Prints simulated seconds per wall-clock second and microseconds per 1 ms period for: the linear force model, one
run of the step sequence, reference and kernel (and their largest difference); the coil force model, reference
(2 s of it) and kernel (and their largest difference); N seeds of the linear model, the reference's vectorised
batch and the kernel's batch (one compiled call over the CPUs; aggregate simulated time / wall time), the kernel's
batch twice (the first run's records are fresh memory, slow to touch the first time on a virtual machine).  The
kernel is loaded (from numba's disk cache, or compiled) before the timing; that load is printed first.  Targets
(issue "a compiled closed loop", 2-core machine): linear kernel >= 300x (<= 3.3 us/period), coil >= 30x, batch
of 100 seeds >= 1000x aggregate.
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


def timed(run) -> tuple[object, float]:
    t0 = time.perf_counter()
    out = run()
    return out, time.perf_counter() - t0


def line(label: str, simulated: float, wall: float, periods: float, extra: str = '') -> None:
    print(f'{label:34s}: {simulated / wall:9.1f}x real time  {1e6 * wall / periods:8.2f} us/period  '
          f'({simulated:.1f} s in {wall:.3f} s){extra}')


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--duration', type=float, default=12.5, help='s simulated per single run')
    ap.add_argument('--batch', type=int, default=100, help='seeds in the batch runs')
    ap.add_argument('--batch-duration', type=float, default=1.0, help='s simulated per seed in the batch runs')
    ap.add_argument('--substeps', type=int, help='override plant.substeps (default: config/sim.yaml)')
    args = ap.parse_args()

    cfg = load_run_config(overrides={'plant': {'substeps': args.substeps}} if args.substeps else None)
    ref = Simulation(cfg, seed=0, engine='python')
    ker = Simulation(cfg, seed=0, engine='kernel')
    sched = ex.step_schedule(cfg, ref.spec.equilibrium)
    sched.duration = args.duration
    dt = ref.dt
    print(f'control rate {1 / dt:.0f} Hz, RK4 sub-steps {ref.plant.substeps}, kernel engine: '
          f'{ker.kernel_reason() or "compiled"}')
    _, wall = timed(lambda: ker.run(Schedule(2 * dt)))
    print(f'kernel load (disk cache or compile)  : {wall:.3f} s')
    batch_short = Schedule(args.batch_duration, setpoints=sched.setpoints[:2])
    _, wall = timed(lambda: BatchSimulation(cfg, seeds=range(2)).run(Schedule(2 * dt)))
    print(f'kernel batch load (cache or compile) : {wall:.3f} s')

    periods = args.duration / dt
    a, wall = timed(lambda: ref.run(sched))
    line('linear, single run, reference', args.duration, wall, periods)
    b, wall = timed(lambda: ker.run(sched))
    diff = float(np.max(np.abs(a.pose - b.pose)))
    line('linear, single run, kernel', args.duration, wall, periods,
         f'; max |kernel - reference| pose {diff:.1e}, bit-equal {np.array_equal(a.pose, b.pose)}')

    try:
        coil = Simulation(cfg, seed=0, model='coil')
    except ConfigError as exc:
        print(f'coil, single run                  : not available ({exc})')
    else:
        short = Schedule(min(args.duration, 2.0), setpoints=sched.setpoints[:2])
        coil_ref = Simulation(cfg, seed=0, model='coil', engine='python')
        a, wall = timed(lambda: coil_ref.run(short))
        line('coil, single run, reference', short.duration, wall, short.duration / dt)
        coil.run(Schedule(0.01))  # the compiled coil model loaded (or compiled) before the timing
        _, wall = timed(lambda: coil.run(sched))
        c = coil.run(short)
        diff = float(np.max(np.abs(a.pose - c.pose)))
        line(f'coil, single run, {coil.kernel_reason() or "kernel"}', args.duration, wall, periods,
             f'; max |kernel - reference| pose {diff:.1e} over {short.duration:g} s (sensor quantisation on)')

    total = args.batch * args.batch_duration
    n_periods = total / dt
    bref, wall = timed(lambda: BatchSimulation(cfg, seeds=range(args.batch), engine='python').run(batch_short))
    line(f'linear, {args.batch} seeds, reference batch', total, wall, n_periods, ' (aggregate)')
    kernel_batch = BatchSimulation(cfg, seeds=range(args.batch))
    bker, wall = timed(lambda: kernel_batch.run(batch_short))
    diff = float(np.nanmax(np.abs(bref.pose - bker.pose)))
    line(f'linear, {args.batch} seeds, kernel batch', total, wall, n_periods,
         f' (aggregate); max |kernel - reference| pose {diff:.1e}')
    del bker  # a repeat: the records' memory is the process's already (a VM's first touch of fresh memory is slow)
    _, wall = timed(lambda: kernel_batch.run(batch_short))
    line(f'linear, {args.batch} seeds, kernel batch again', total, wall, n_periods, ' (aggregate)')


if __name__ == '__main__':
    main()
