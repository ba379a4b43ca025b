"""Design sweeps and Monte Carlo tolerances: a list of designs evaluated serially, on a process pool or on a Dask
cluster, one table row per design in the order of the list.

A row holds the varied values and every column of the metrics asked for; metric names are the dotted paths of
``msbs design --json`` (``authority`` gives authority.fx .. authority.mz, ``dynamic.step.peak_supply_power_W`` one
column) plus ``step_rmse`` (step_rmse.x .. step_rmse.yaw).  A design that fails (uncontrollable, unstable design,
touchdown, a key that does not apply) is a row with ``status = failed`` and its ``reason``; the sweep goes on.
Each evaluation is a pure function of its design (fixed seed), so every executor gives the same table bit for bit.
"""
from __future__ import annotations

import concurrent.futures as cf
import itertools
import math
import multiprocessing as mp
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from msbs_core.design import keys
from msbs_core.design.report import Design, evaluate
from msbs_core.errors import InputError, MsbsError

#: metric name (prefix) -> the report sections it needs
_SECTION_OF = {'authority_map': 'authority', 'authority': 'authority', 'singular_values': 'authority',
               'condition_number': 'authority', 'capacity': 'holding', 'holding': 'holding',
               'power_at': 'holding', 'drag_sweep': 'holding', 'dynamic': 'dynamic', 'step_rmse': 'dynamic',
               'stability': 'stability', 'operating_point': None, 'bias_currents_A': None, 'derivatives': None}


#: one thread per worker for the BLAS and numba's parallel loops (the workers are the parallelism)
_THREAD_VARIABLES = ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS', 'NUMBA_NUM_THREADS')


@dataclass(frozen=True)
class Vary:
    """One varied key: ``KEY=START:STOP:N`` (N evenly spaced values, N >= 1)."""

    key: str
    start: float
    stop: float
    n: int

    @property
    def values(self) -> list[float]:
        return np.linspace(self.start, self.stop, self.n).tolist() if self.n > 1 else [self.start]


def parse_vary(text: str) -> Vary:
    """``KEY=START:STOP:N`` -> :class:`Vary` (InputError naming the option)."""
    key, sep, spec = text.partition('=')
    parts = spec.split(':')
    try:
        if not sep or not key or len(parts) != 3:
            raise ValueError
        start, stop, n = float(parts[0]), float(parts[1]), int(parts[2])
    except ValueError:
        raise InputError(f'--vary {text[:60]!r}: expected KEY=START:STOP:N (numbers, N an integer)') from None
    if not (math.isfinite(start) and math.isfinite(stop)) or not 1 <= n <= 10_000:
        raise InputError(f'--vary {text[:60]!r}: expected finite START, STOP and 1 <= N <= 10000')
    return Vary(key, start, stop, n)


def parse_tolerance(text: str) -> tuple[str, float]:
    """``KEY=SIGMA`` (a normal 1-sigma, SI) -> (key, sigma)."""
    key, sep, value = text.partition('=')
    try:
        sigma = float(value)
        if not sep or not key or not math.isfinite(sigma) or sigma < 0:
            raise ValueError
    except ValueError:
        raise InputError(f'--tolerance {text[:60]!r}: expected KEY=SIGMA with a finite SIGMA >= 0 (SI)') from None
    return key, sigma


def factorial(varies: Sequence[Vary]) -> list[dict]:
    """Every combination, the last key varying fastest."""
    return [dict(zip([v.key for v in varies], combo, strict=True))
            for combo in itertools.product(*[v.values for v in varies])]


def latin_hypercube(varies: Sequence[Vary], size: int, seed: int = 0) -> list[dict]:
    """``size`` designs on a Latin hypercube over [START, STOP] of each key (scipy.stats.qmc, seeded)."""
    from scipy.stats import qmc

    sample = qmc.LatinHypercube(d=len(varies), seed=np.random.default_rng(seed)).random(size)
    lo = np.array([v.start for v in varies])
    hi = np.array([v.stop for v in varies])
    pts = qmc.scale(sample, np.minimum(lo, hi), np.maximum(lo, hi)) if np.any(lo != hi) else np.tile(lo, (size, 1))
    return [dict(zip([v.key for v in varies], map(float, row), strict=True)) for row in pts]


def sections_for(metrics: Sequence[str]) -> tuple[tuple[str, ...], bool, tuple[str, ...]]:
    """(report sections, whether the authority map is needed, experiments to run) for these metric names."""
    sections, experiments = set(), set()
    need_map = False
    for m in metrics:
        top = m.split('.')[0]
        sec = next((s for p, s in _SECTION_OF.items() if top == p or top.startswith(p)), 'missing')
        if sec == 'missing':
            raise InputError(f'--metric {m}: unknown; expected a name of msbs design --json (authority, capacity, '
                             'holding, power_at_1N_drag_W, dynamic.step..., stability..., step_rmse, ...)')
        if sec:
            sections.add(sec)
        need_map |= top.startswith('authority_map')
        if top == 'step_rmse' or m.startswith('dynamic.step'):
            experiments.add('step')
        elif m.startswith('dynamic.drag'):
            experiments.add('drag')
        elif top == 'dynamic':
            experiments |= {'step', 'drag'}
    return tuple(sorted(sections)), need_map, tuple(sorted(experiments))


def _flatten(value, prefix: str, out: dict) -> None:
    if isinstance(value, dict):
        for k, v in value.items():
            if not str(k).startswith('_') and k != 'supply_power_W':
                _flatten(v, f'{prefix}.{k}', out)
    elif isinstance(value, (list, tuple, np.ndarray)):
        for n, v in enumerate(value):
            _flatten(v, f'{prefix}[{n}]', out)
    elif isinstance(value, (bool, np.bool_)):
        out[prefix] = float(value)
    elif isinstance(value, (int, float, np.integer, np.floating)):
        out[prefix] = float(value)


def metric_columns(report: dict, metrics: Sequence[str]) -> dict:
    """The numeric leaves of ``report`` under each dotted metric name, as {column: value}."""
    out: dict = {}
    for m in metrics:
        node = report
        for part in m.split('.'):
            if not isinstance(node, dict) or part not in node:
                raise InputError(f'--metric {m}: not in the report (no {part!r}); see msbs design --json')
            node = node[part]
        _flatten(node, m, out)
    return out


@dataclass(frozen=True)
class Task:
    """One design of a sweep: the base design, the values of this row, what to compute (picklable)."""

    index: int
    base: Design
    values: dict
    add: dict
    metrics: tuple[str, ...]


def run_task(task: Task) -> dict:
    """Evaluate one row: the varied values, the metric columns, status and reason (never raises for a design)."""
    row = {'index': task.index, 'values': dict(task.values), 'add': dict(task.add), 'metrics': {}, 'status': 'ok',
           'reason': ''}
    sections, need_map, experiments = sections_for(task.metrics)
    rig = {k: v for k, v in task.values.items() if keys.is_rig_key(k)}
    cfg = {k: v for k, v in task.values.items() if not keys.is_rig_key(k)}
    design = replace(task.base, rig_values={**task.base.rig_values, **rig},
                     config_values={**task.base.config_values, **cfg}, rig_add={**task.base.rig_add, **task.add})
    try:
        report = evaluate(design, sections, with_map=need_map, experiments=experiments)
        row['metrics'] = metric_columns(report, task.metrics)
    except MsbsError as exc:
        row['status'], row['reason'] = 'failed', ' '.join(str(exc).split())
    except (ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
        row['status'], row['reason'] = 'failed', f'{type(exc).__name__}: {" ".join(str(exc).split())}'
    return row


def progress_bar(total: int, label: str = 'sweep') -> Callable[[int], None]:
    """A progress callback(done): a bar rewritten in place on a terminal, one line per design otherwise."""
    t0 = time.perf_counter()
    tty = sys.stderr.isatty()

    def show(done: int) -> None:
        rate = done / max(time.perf_counter() - t0, 1e-9)
        if tty:
            bar = '#' * int(30 * done / total)
            print(f'\r{label} [{bar:<30}] {done}/{total} designs ({rate:.2f}/s)', end='' if done < total else '\n',
                  file=sys.stderr, flush=True)
        else:
            print(f'{label}: {done}/{total} designs ({rate:.2f}/s)', file=sys.stderr, flush=True)
    return show


def run_chunk(tasks: Sequence[Task]) -> list[dict]:
    """:func:`run_task` for several tasks in one worker call (one transfer, one start-up for the chunk)."""
    return [run_task(t) for t in tasks]


def warm_up() -> str:
    """A worker's start-up, paid once per process: the evaluation's modules imported and the compiled loop
    loaded from its cache by a run of two periods of the shipped configuration; returns the engine that will
    run the closed-loop experiments ('python' where numba is missing)."""
    from msbs_core.kernel import compiled
    from msbs_core.sim.simulation import Schedule, Simulation

    try:
        sim = Simulation()
        sim.run(Schedule(2 * sim.dt))
    except MsbsError:  # the shipped configuration does not build here: the designs will say why, one by one
        return compiled.resolve('kernel')
    return sim.engine


def chunks(n_tasks: int, workers: int, per_worker: int = 4, largest: int = 16) -> list[range]:
    """Task index ranges: about ``per_worker`` chunks per worker (so a slow design does not leave the others
    idle at the end) of at most ``largest`` tasks (so progress is reported often)."""
    size = max(1, min(largest, -(-n_tasks // max(1, workers * per_worker))))
    return [range(a, min(a + size, n_tasks)) for a in range(0, n_tasks, size)]


def run_sweep(tasks: Sequence[Task], workers: int | None = None, scheduler: str | None = None,
              progress: Callable[[int], None] | None = None) -> list[dict]:
    """Rows in task order: serially (``workers == 0``), on a process pool of ``workers`` (default: the CPUs), or
    on the Dask cluster at ``scheduler`` (``tcp://HOST:PORT``; each chunk retried up to 3 times if its worker
    dies).  Pool and cluster get the tasks in chunks (:func:`chunks`) and load the compiled loop once per
    worker (:func:`warm_up`)."""
    rows: list[dict | None] = [None] * len(tasks)
    done = 0
    tasks = list(tasks)

    def finished(part: range, chunk_rows: list[dict]) -> None:
        nonlocal done
        for i, row in zip(part, chunk_rows, strict=True):
            rows[i] = row
        done += len(part)
        if progress is not None:
            progress(done)

    if scheduler is not None:
        from distributed import Client, as_completed

        try:
            client = Client(scheduler, timeout='30s')
        except (OSError, TimeoutError) as exc:
            raise InputError(f'--scheduler {scheduler}: cannot connect ({exc}); expected a running dask '
                             'scheduler') from None
        try:
            client.run(warm_up)
            parts = chunks(len(tasks), max(1, len(client.scheduler_info()['workers'])))
            futures = [client.submit(run_chunk, [tasks[i] for i in part], pure=False, retries=3) for part in parts]
            position = {f.key: part for part, f in zip(parts, futures, strict=True)}
            for fut in as_completed(futures):
                finished(position[fut.key], fut.result())
        finally:
            client.close()
    elif workers == 0:
        for n, t in enumerate(tasks):
            finished(range(n, n + 1), [run_task(t)])
    else:
        # fresh (spawned) workers with one BLAS thread each: n processes on n cores, not n x the BLAS's threads
        workers = workers or os.cpu_count() or 1
        saved = {k: os.environ.get(k) for k in _THREAD_VARIABLES}
        os.environ.update(dict.fromkeys(_THREAD_VARIABLES, '1'))
        try:
            with cf.ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context('spawn'),
                                        initializer=warm_up) as pool:
                futs = {pool.submit(run_chunk, [tasks[i] for i in part]): part
                        for part in chunks(len(tasks), workers)}
                for fut in cf.as_completed(futs):
                    finished(futs[fut], fut.result())
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v
    return [r for r in rows if r is not None]


def table(rows: Sequence[dict], varied: Sequence[str]) -> tuple[list[str], list[list]]:
    """(header, rows) of the sweep table: index, varied values, every metric column (union, first-seen order),
    status, reason; a failed row has empty metric cells."""
    cols: list[str] = []
    for r in rows:
        cols.extend(c for c in r['metrics'] if c not in cols)
    header = ['design', *varied, *cols, 'status', 'reason']
    body = [[r['index'], *[r['values'].get(k, r['add'].get(k)) for k in varied], *[r['metrics'].get(c) for c in cols],
             r['status'], r['reason']] for r in rows]
    return header, body


def write_csv(path, header: list[str], body: list[list]) -> None:
    """The table as CSV; floats as repr (exact round trip), missing as empty."""
    import csv

    with open(path, 'w', newline='') as f:
        w = csv.writer(f)
        w.writerow(header)
        for row in body:
            w.writerow(['' if v is None else (repr(v) if isinstance(v, float) else v) for v in row])


def spread(header: list[str], body: list[list], varied: Sequence[str] = ()) -> dict:
    """Mean, standard deviation (ddof 1), min and max of every metric column over the rows that succeeded."""
    ok = [r for r in body if r[-2] == 'ok']
    out = {}
    for n, h in enumerate(header[:-2]):
        if h == 'design' or h in varied:
            continue
        v = np.array([r[n] for r in ok if r[n] is not None], float)
        if v.size:
            out[h] = {'mean': float(v.mean()), 'std': float(v.std(ddof=1)) if v.size > 1 else 0.0,
                      'min': float(v.min()), 'max': float(v.max()), 'n': int(v.size)}
    return out


def tolerance_tasks(base: Design, tolerances: Sequence[tuple[str, float]], samples: int, seed: int,
                    metrics: tuple[str, ...], template: dict) -> list[Task]:
    """``samples`` Monte Carlo designs: each item a rig key selects gets its own normal draw (sigma, SI) added to
    the file's value (a run-configuration key is drawn once per sample); seeded."""
    rng = np.random.default_rng(seed)
    doc = keys.load_rig_doc(base.rig_file) if base.rig_file else None
    tasks = []
    for n in range(samples):
        add: dict = {}
        values: dict = {}
        for key, sigma in tolerances:
            if keys.is_rig_key(key):
                for item_key in expand_selection(doc, key, base.rig_file):
                    add[item_key] = float(rng.normal(0.0, sigma))
            else:
                values[key] = float(template.get(key, 0.0)) + float(rng.normal(0.0, sigma))
        tasks.append(Task(n, base, values, add, metrics))
    return tasks


def expand_selection(doc: dict | None, key: str, rig_file: str | None) -> list[str]:
    """A rig key with selections ``[*]``/``[a:b]`` as one key per selected item (``coils[*].turns`` ->
    ``coils[0].turns``, ``coils[1].turns``, ...)."""
    from msbs_core.paths import default_rig_file

    if doc is None:
        doc = keys.load_rig_doc(rig_file or default_rig_file())
    parts = key.split('.')
    out = ['rig']
    node_sets: list[tuple[str, object]] = [('rig', doc['rig'])]
    for part in parts[1:]:
        m = keys.PART.match(part)
        if not m:
            raise InputError(f'--tolerance {key}: {part!r} is not a name or name[selection]')
        name, sel = m.group(1), m.group(2)
        nxt = []
        for prefix, node in node_sets:
            child = node.get(name) if isinstance(node, dict) else None
            if sel is not None and isinstance(child, list):
                for i in keys.select(child, sel, key):
                    nxt.append((f'{prefix}.{name}[{i}]', child[i]))
            else:
                nxt.append((f'{prefix}.{name}' + (f'[{sel}]' if sel is not None else ''), child))
        node_sets = nxt
    out = [p for p, _ in node_sets]
    return out
