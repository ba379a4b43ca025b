"""The plant's RK4 step written out as straight-line Python, in a scalar (Python floats) and an array form.

:func:`rk4_source` emits both from one template; a :class:`ScalarDialect` or :class:`ArrayDialect` decides
only how a constant, a branch and the step size are written, so both forms do the same operations in the same
order (the batch is bit-equal to the scalar plant).  Why generated code: ``docs/plant.md``.
"""
from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from msbs_core.components.rotation import vatan2

#: the 13 state names: position (m), quaternion [x, y, z, w], velocity (m/s, rig), angular velocity (rad/s, body)
STATE = ('px', 'py', 'pz', 'qx', 'qy', 'qz', 'qw', 'vx', 'vy', 'vz', 'wx', 'wy', 'wz')


class ScalarDialect:
    """Python floats: literals inline, ``if`` for branches (the in-process plant's hot loop)."""

    def num(self, value: float) -> str:
        text = repr(float(value))
        return f'({text})' if text.startswith('-') else text

    def select(self, target: str, cond: str, a: str, b: str) -> list[str]:
        """``target = a if cond else b``."""
        return [f'{target} = {a} if {cond} else {b}']

    def when(self, cond: str, targets: list[str], values: list[str]) -> list[str]:
        """``targets = values`` only where ``cond`` holds."""
        return [f'if {cond}:', f'    {", ".join(targets)} = {", ".join(values)}']

    def step_size(self, expr: str) -> str:
        return expr

    def namespace(self) -> dict:
        return {'sqrt': math.sqrt, 'atan2': math.atan2}


class ArrayDialect(ScalarDialect):
    """(N,) numpy arrays, one element per run: ``where`` for branches; literals as named 0-d arrays (numpy
    combines an array with a 0-d array faster than with a Python float; the values are the same)."""

    def __init__(self) -> None:
        self.constants: dict[str, np.ndarray] = {}
        self._names: dict[str, str] = {}

    def num(self, value: float) -> str:
        key = repr(float(value))
        if key not in self._names:
            self._names[key] = f'_k{len(self._names)}'
            self.constants[self._names[key]] = np.array(float(value))
        return self._names[key]

    def select(self, target: str, cond: str, a: str, b: str) -> list[str]:
        return [f'{target} = where({cond}, {a}, {b})']

    def when(self, cond: str, targets: list[str], values: list[str]) -> list[str]:
        return [f'_m = {cond}', f'{", ".join(targets)} = '
                + ', '.join(f'where(_m, {v}, {t})' for t, v in zip(targets, values, strict=True))]

    def step_size(self, expr: str) -> str:
        return f'_as0d({expr})'

    def namespace(self) -> dict:
        return {'sqrt': np.sqrt, 'atan2': vatan2, 'where': np.where, '_as0d': np.asarray, **self.constants}


def _derivative(d: ScalarDialect, force_lines: list[str], inertia: np.ndarray, mass: float
                ) -> tuple[list[str], list[str]]:
    """Lines computing the state derivative (paper Eqs. 1-2, ``docs/plant.md``) and its 13 expressions."""
    two, half = d.num(2.0), d.num(0.5)
    i = [[d.num(v) for v in row] for row in inertia]
    j = [[d.num(v) for v in row] for row in np.linalg.inv(inertia)]
    lines = [*force_lines,
             # body-frame moment R^T M: rotate by the conjugate quaternion u = -q_vec: t = 2 u x M, M' = M + w t + u x t
             f'tx = {two}*(qz*my - qy*mz)', f'ty = {two}*(qx*mz - qz*mx)', f'tz = {two}*(qy*mx - qx*my)',
             'bx = mx + qw*tx + (qz*ty - qy*tz)', 'by = my + qw*ty + (qx*tz - qz*tx)',
             'bz = mz + qw*tz + (qy*tx - qx*ty)']
    if not np.any(inertia - np.diag(np.diag(inertia))):
        lines += [f'hx = {i[0][0]}*wx', f'hy = {i[1][1]}*wy', f'hz = {i[2][2]}*wz',
                  'rx = bx - (wy*hz - wz*hy)', 'ry = by - (wz*hx - wx*hz)', 'rz = bz - (wx*hy - wy*hx)',
                  f'dwx = {j[0][0]}*rx', f'dwy = {j[1][1]}*ry', f'dwz = {j[2][2]}*rz']
    else:
        lines += [f'h{a} = {i[n][0]}*wx + {i[n][1]}*wy + {i[n][2]}*wz' for n, a in enumerate('xyz')]
        lines += ['rx = bx - (wy*hz - wz*hy)', 'ry = by - (wz*hx - wx*hz)', 'rz = bz - (wx*hy - wy*hx)']
        lines += [f'dw{a} = {j[n][0]}*rx + {j[n][1]}*ry + {j[n][2]}*rz' for n, a in enumerate('xyz')]
    inv_m = d.num(1.0 / mass)
    exprs = ['vx', 'vy', 'vz', f'{half}*(qw*wx + qy*wz - qz*wy)', f'{half}*(qw*wy - qx*wz + qz*wx)',
             f'{half}*(qw*wz + qx*wy - qy*wx)', f'{d.num(-0.5)}*(qx*wx + qy*wy + qz*wz)',
             f'fx*{inv_m}', f'fy*{inv_m}', f'fz*{inv_m}', 'dwx', 'dwy', 'dwz']
    return lines, exprs


def rk4_source(d: ScalarDialect, force_lines: list[str], inertia: np.ndarray, mass: float) -> str:
    """Source of ``rk4(x, h, n, c, stage) -> x``: n classical RK4 steps of h (s) from the 13-state x with the
    per-period wrench constants c (6,) held, the quaternion renormalised after each step.

    ``force_lines`` compute ``fx, fy, fz, mx, my, mz`` (rig frame, N, N m) from the state names and c0..c5
    (e.g. :meth:`~msbs_core.components.force_models.LinearForceModel.inline_source`).  The four stages are
    written out inline: a Python call per stage with 13 arguments costs about as much as the arithmetic.
    """
    body, exprs = _derivative(d, force_lines, np.asarray(inertia, dtype=float).reshape(3, 3), mass)
    k = [[f'k{s}_{n}' for n in range(13)] for s in range(4)]
    two, one = d.num(2.0), d.num(1.0)
    src = ['def rk4(x, h, n, c, stage):', '    c0, c1, c2, c3, c4, c5 = c', f'    {", ".join(STATE)} = x',
           f'    hh = {d.step_size(f"{d.num(0.5)}*h")}', f'    h6 = {d.step_size(f"h/{d.num(6.0)}")}',
           '    for _ in range(n):']
    src += [f'        _s_{v} = {v}' for v in STATE]  # the sub-step's start state; each stage reads the state names
    for s in range(4):
        if s:
            factor = 'h' if s == 3 else 'hh'
            src += [f'        {v} = _s_{v} + {factor}*{kk}' for v, kk in zip(STATE, k[s - 1], strict=True)]
        src += ['        ' + line for line in body]
        src += [f'        {kk} = {e}' for kk, e in zip(k[s], exprs, strict=True)]
    src += [f'        {v} = _s_{v} + h6*({k[0][n]} + {two}*({k[1][n]} + {k[2][n]}) + {k[3][n]})'
            for n, v in enumerate(STATE)]
    src += [f'        _n = {one}/sqrt(qx*qx + qy*qy + qz*qz + qw*qw)',
            '        qx = qx*_n', '        qy = qy*_n', '        qz = qz*_n', '        qw = qw*_n',
            f'    return ({", ".join(STATE)})']
    return '\n'.join(src)


def compile_rk4(d: ScalarDialect, source: str, name: str) -> Callable:
    """The ``rk4`` function of ``source`` (from :func:`rk4_source` with the same dialect)."""
    namespace = d.namespace()
    exec(compile(source, f'<{name}>', 'exec'), namespace)  # noqa: S102 - our own generated code
    return namespace['rk4']


SCALAR = ScalarDialect()
