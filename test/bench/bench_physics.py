"""Benchmark of the loop physics against magpylib (a script, not a test): run
``.venv/bin/python test/bench/bench_physics.py [--quick]``.

Scene: the rig-like case of issue 2.  10 source loops (8 electromagnets, radius 80 mm, 255 turns x 10..20 A,
100-200 mm from the centre, and the 2 large permanent magnets as 50 mm loops of 2.1207e4 A, 200 mm above and
below) and a model of 2 or 4 NdFeB magnet loops (radius 17.5 mm, 4.4245e4 A) 40 mm below the centre.

One *full evaluation* is the force and moment (about the model's centre) on all model loops from all 10 sources
with their currents.  Accuracy is the relative error (|dF| / |F|, |dM| / |M|) against a converged reference
(ours at 4x the automatic quadrature order; its agreement with magpylib's Richardson-extrapolated getFT is
printed too).  magpylib's getFT is run at increasing meshing; the speed-up is taken at equal or better accuracy.
Times are the median of repeated batches on this machine (2 cores shared with other work; the best batch is
printed too): read them as orders of magnitude.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import magpylib
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # a script: make the test helpers importable
from msbs_core.physics import loop_force
from msbs_core.physics.loop_field import loop_field
from msbs_core.physics.loop_force import LoopSet, loop_wrench, quadrature_order
from msbs_testing.loop_reference import MU0_FIX, magpy_circles, unit


def scene(n_model: int) -> tuple[LoopSet, LoopSet, np.ndarray]:
    """(sources, model loops, moment point): a symmetric rig with slightly tilted coils, seeded currents."""
    rng = np.random.default_rng(0)
    centers, axes = [], []
    for z_sign in (+1, -1):  # two groups of four coils in quadrants, axes tilted towards the centre
        for sx, sy in ((1, 1), (-1, 1), (-1, -1), (1, -1)):
            c = np.array([0.095 * sx, 0.095 * sy, 0.1435 * z_sign])
            centers.append(c)
            axes.append(unit(-c * np.array([0.3, 0.3, 1.0])))
    currents = list(255 * rng.uniform(10.0, 20.0, 8) * rng.choice([-1, 1], 8))
    centers += [[0.0, 0.0, 0.2], [0.0, 0.0, -0.2]]
    axes += [[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]]
    currents += [2.1207e4, 2.1207e4]
    radii = [0.08] * 8 + [0.05] * 2
    sources = LoopSet(np.array(centers, float), unit(np.array(axes, float)), np.array(radii), np.array(currents))
    xs = np.array([-0.03, 0.03]) if n_model == 2 else np.array([-0.09, -0.03, 0.03, 0.09])
    o = np.array([0.0, 0.0, -0.04])
    model = LoopSet(o + np.c_[xs, np.zeros_like(xs), np.zeros_like(xs)], np.tile([0.05, 0.0, 1.0], (xs.size, 1)),
                    np.full(xs.size, 0.0175), np.full(xs.size, 4.4245e4))
    return sources, model, o


def timed(fn, repeat: int, min_time: float = 0.05) -> float:
    """Median seconds per call over ``repeat`` batches, each batch at least ``min_time`` long."""
    fn()
    n = 1
    while True:
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        dt = time.perf_counter() - t0
        if dt >= min_time:
            break
        n *= 2
    samples = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        samples.append((time.perf_counter() - t0) / n)
    timed.best = float(np.min(samples))
    return float(np.median(samples))


def rel(x: np.ndarray, ref: np.ndarray) -> float:
    return float(np.linalg.norm(x - ref) / np.linalg.norm(ref))


def magpy_objects(model: LoopSet, sources: LoopSet):
    srcs = magpy_circles(sources.centers, sources.axes, sources.radii, sources.currents)
    tgt = magpylib.Collection(magpy_circles(model.centers, model.axes, model.radii, model.currents))
    return srcs, tgt


def magpy_ft(srcs, tgt, o, meshing) -> tuple[np.ndarray, np.ndarray]:
    f, m = magpylib.getFT(srcs, tgt, pivot=o, meshing=meshing, squeeze=False)
    f, m = np.asarray(f).reshape(len(srcs), 3), np.asarray(m).reshape(len(srcs), 3)
    return f.sum(axis=0) * MU0_FIX, m.sum(axis=0) * MU0_FIX


def bench_wrench(n_model: int, repeat: int, meshings: list[int]) -> None:
    sources, model, o = scene(n_model)
    n_auto = quadrature_order(model, sources)
    f_ref, m_ref = loop_wrench(model, sources, o, n_quad=4 * n_auto)
    srcs, tgt = magpy_objects(model, sources)
    f1, m1 = magpy_ft(srcs, tgt, o, 4096)
    f2, m2 = magpy_ft(srcs, tgt, o, 8192)
    fr, mr = (4 * f2 - f1) / 3, (4 * m2 - m1) / 3
    print(f'\n== force + moment on {n_model} model loops (r = 17.5 mm) from 10 source loops ==')
    print(f'reference: ours at n_quad = {4 * n_auto}: |F| = {np.linalg.norm(f_ref):.6g} N, '
          f'|M| = {np.linalg.norm(m_ref):.6g} N m')
    print(f'  vs magpylib getFT Richardson(4096, 8192): dF/F = {rel(fr, f_ref):.1e}, dM/M = {rel(mr, m_ref):.1e}')
    rows = []  # (label, seconds, eF, eM)
    for n in sorted({8, 12, 16, n_auto}):
        f, m = loop_wrench(model, sources, o, n_quad=n)
        t = timed(lambda n=n: loop_wrench(model, sources, o, n_quad=n), repeat)
        rows.append((f'ours loop_wrench n_quad={n}', (t, timed.best), rel(f, f_ref), rel(m, m_ref), 'ours'))
    f, m = loop_wrench(model, sources, o)
    t = timed(lambda: loop_wrench(model, sources, o), repeat)
    rows.append((f'ours loop_wrench (auto n={n_auto})', (t, timed.best), rel(f, f_ref), rel(m, m_ref), 'ours'))
    if hasattr(loop_force, 'WrenchEvaluator'):
        body = LoopSet(model.centers - o, model.axes, model.radii, model.currents)
        for n in sorted({12, n_auto}):
            ev = loop_force.WrenchEvaluator(body, sources, n)
            eye = np.eye(3)
            w = ev.matrix(eye, o) @ sources.currents
            t = timed(lambda ev=ev, eye=eye: ev.matrix(eye, o) @ sources.currents, repeat)
            rows.append((f'ours WrenchEvaluator n_quad={n}', (t, timed.best), rel(w[:3], f_ref), rel(w[3:], m_ref),
                         'ours'))
    for n in meshings:
        f, m = magpy_ft(srcs, tgt, o, n)
        t = timed(lambda n=n: magpy_ft(srcs, tgt, o, n), max(3, repeat // 3), min_time=0.02)
        rows.append((f'magpylib getFT meshing={n}', (t, timed.best), rel(f, f_ref), rel(m, m_ref), 'magpylib'))
        if 2 * n in meshings:  # magpylib at its best: Richardson on (n, 2n), O(1/n^2) -> O(1/n^4), both timed
            f2, m2 = magpy_ft(srcs, tgt, o, 2 * n)
            best = rows[-1][1][1]
            t2 = timed(lambda n=n: magpy_ft(srcs, tgt, o, 2 * n), max(3, repeat // 3), min_time=0.02)
            rows.append((f'magpylib Richardson({n}, {2 * n})', (t + t2, best + timed.best),
                         rel((4 * f2 - f) / 3, f_ref), rel((4 * m2 - m) / 3, m_ref), 'magpylib'))
    print(f'{"method":42s} {"median/eval":>12s} {"best":>10s} {"evals/s":>8s} {"dF/F":>8s} {"dM/M":>8s}')
    for label, (t, tb), ef, em, _ in rows:
        print(f'{label:42s} {t * 1e6:9.1f} us {tb * 1e6:7.1f} us {1 / t:8.0f} {ef:8.1e} {em:8.1e}')
    rows = [(label, t[0], ef, em, kind) for label, t, ef, em, kind in rows]
    print('speed-up at equal or better accuracy (each ours row vs the fastest magpylib row at least as accurate):')
    mags = [r for r in rows if r[4] == 'magpylib']
    for label, t, ef, em, kind in rows:
        if kind != 'ours':
            continue
        acc = max(ef, em)
        ok = [r for r in mags if max(r[2], r[3]) <= acc]
        if ok:
            best = min(ok, key=lambda r: r[1])
            print(f'  {label:42s} err {acc:.1e}: {best[1] / t:8.0f}x faster than {best[0]} (err '
                  f'{max(best[2], best[3]):.1e})')
        else:
            slowest = max(mags, key=lambda r: r[1])
            print(f'  {label:42s} err {acc:.1e}: no magpylib meshing tried reaches it; the finest '
                  f'({slowest[0]}, err {max(slowest[2], slowest[3]):.1e}) is {slowest[1] / t:.0f}x slower')


def bench_field(repeat: int) -> None:
    sources, _, _ = scene(2)
    rng = np.random.default_rng(1)
    srcs = magpy_circles(sources.centers, sources.axes, sources.radii, sources.currents)
    print('\n== field of the 10 source loops ==')
    print(f'{"points":>8s} {"ours":>12s} {"magpylib getB":>14s} {"ratio":>7s} {"ours pts*loops/s":>17s} '
          f'{"max dB/B":>9s}')
    for n_pts in (1, 100, 10_000):
        pts = rng.uniform(-0.1, 0.1, (n_pts, 3))

        def ours(pts=pts):
            return loop_field(pts, sources.centers, sources.axes, sources.radii, sources.currents)

        def theirs(pts=pts):
            return magpylib.getB(srcs, pts, sumup=True)

        b, bm = ours(), np.asarray(theirs()).reshape(n_pts, 3) * MU0_FIX
        err = float(np.max(np.linalg.norm(b - bm, axis=1) / np.linalg.norm(bm, axis=1)))
        t1 = timed(ours, repeat, min_time=0.02)
        t2 = timed(theirs, max(3, repeat // 3), min_time=0.02)
        print(f'{n_pts:8d} {t1 * 1e6:9.1f} us {t2 * 1e6:11.1f} us {t2 / t1:6.1f}x {10 * n_pts / t1:17.3g} {err:9.1e}')


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='fewer repeats and meshings')
    args = parser.parse_args()
    repeat = 5 if args.quick else 15
    meshings = [8, 32, 128, 512, 2048] if args.quick else [4, 8, 16, 32, 64, 128, 256, 512, 1024, 2048, 4096, 8192]
    print(f'numpy {np.__version__}, magpylib {magpylib.__version__}')
    for n_model in (2, 4):
        bench_wrench(n_model, repeat, meshings)
    bench_field(repeat)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
