"""Units and frames at the edge: the paper's gf, gf*cm, mm, deg and its z-down table frame <-> SI, REP 103.

Everything inside the project is SI in the REP 103 rig frame (right-handed, x along the model's long axis and
the tunnel flow, y left, z up, origin at the rig centre midway between the two large permanent magnets).
The paper's Table 3 frame has z down (Eq. 2 writes gravity as +mg on z) and is right-handed; it is the
REP 103 frame turned 180 deg about x: x_paper = x, y_paper = -y, z_paper = -z.  Rotations about an axis flip
with that axis, so the sign of a Table 3 entry d(f)/d(q) changes by s_f * s_q with s = (+1, -1, -1) for
(x, y, z) and for (Mx|thX, My|thY, Mz|thZ).  Currents are scalars and keep their sign.
"""
from __future__ import annotations

import math

import numpy as np

G0 = 9.80665  # standard gravity, m/s^2 (the gram-force definition)
MU0 = 4e-7 * math.pi  # vacuum permeability as used by the paper (mu0/4pi = 1e-7), T*m/A

GF = G0 * 1e-3  # one gram-force in newtons
GF_CM = GF * 1e-2  # one gram-force centimetre in newton metres
MM = 1e-3
DEG = math.pi / 180.0

#: Table 3 row steps in SI: 10 mm, 10 deg, 20 A
LENGTH_STEP = 10 * MM
ANGLE_STEP = 10 * DEG
CURRENT_STEP = 20.0

POSE_NAMES = ('x', 'y', 'z', 'roll', 'pitch', 'yaw')
PAPER_ROWS = ('dX', 'dY', 'dZ', 'dthX', 'dthY', 'dthZ', *(f'dI{i}' for i in range(8)))
PAPER_COLUMNS = ('dFX', 'dFY', 'dFZ', 'dMX', 'dMY', 'dMZ')

#: sign of each pose / wrench component under the paper <-> REP 103 change of frame
FRAME_SIGN_6 = np.array([1.0, -1.0, -1.0, 1.0, -1.0, -1.0])
#: row signs of the 14-row table (6 pose rows, then 8 current rows)
FRAME_SIGN_ROWS = np.concatenate([FRAME_SIGN_6, np.ones(8)])

#: SI size of one paper unit per row (the step) and per column (gf or gf*cm)
ROW_STEP_SI = np.array([LENGTH_STEP] * 3 + [ANGLE_STEP] * 3 + [CURRENT_STEP] * 8)
COLUMN_UNIT_SI = np.array([GF] * 3 + [GF_CM] * 3)


def paper_table_to_si(table_paper: np.ndarray) -> np.ndarray:
    """Table 3 (14x6, paper frame, gf or gf*cm per step) -> SI derivatives in the REP 103 rig frame.

    Returns a 14x6 array D with D[q, f] = d wrench_f / d q in N/m, N, N*m/m, N*m/rad, N/A, N*m/A.
    """
    t = np.asarray(table_paper, dtype=float)
    if t.shape != (14, 6):
        msg = f'derivative table must be 14x6 (rows {PAPER_ROWS}, columns {PAPER_COLUMNS}), got {t.shape}'
        raise ValueError(msg)
    signs = np.outer(FRAME_SIGN_ROWS, FRAME_SIGN_6)
    return t * signs * COLUMN_UNIT_SI[None, :] / ROW_STEP_SI[:, None]


def si_table_to_paper(table_si: np.ndarray) -> np.ndarray:
    """Inverse of :func:`paper_table_to_si`: SI REP 103 derivatives -> paper frame and units."""
    t = np.asarray(table_si, dtype=float)
    if t.shape != (14, 6):
        msg = f'derivative table must be 14x6, got {t.shape}'
        raise ValueError(msg)
    signs = np.outer(FRAME_SIGN_ROWS, FRAME_SIGN_6)
    return t * signs * ROW_STEP_SI[:, None] / COLUMN_UNIT_SI[None, :]


def vector_paper_to_rep103(v: np.ndarray) -> np.ndarray:
    """A 3-vector (or pseudo-vector) in the paper frame -> REP 103 (the same map both ways)."""
    return np.asarray(v, dtype=float) * FRAME_SIGN_6[:3]


def grams(value_g: float) -> float:
    """Mass in grams -> kg."""
    return value_g * 1e-3


def gram_mm2(value: float) -> float:
    """Moment of inertia in g*mm^2 -> kg*m^2."""
    return value * 1e-9
