"""Units and frames at the edge: the paper's gf, gf*cm, mm, deg and its Table 3 frame <-> SI, REP 103.

Inside: SI, REP 103 rig frame (x along the model's axis and the flow, y left, z up, origin at the rig centre).
Table 3's frame: z up, X/Y swapped with the body axes; ``x_rig = Y_paper, y_rig = -X_paper, z_rig = Z_paper``
(:data:`PAPER_TO_RIG`).  How the physics fixes that reading: ``src/msbs_core/docs/frames.md``.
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
#: a pose6 in the paper's display units: multiply SI (m, rad) by POSE_DISPLAY_SCALE for mm and degrees
POSE_DISPLAY_SCALE = (1 / MM,) * 3 + (1 / DEG,) * 3
POSE_DISPLAY_UNITS = ('mm',) * 3 + ('deg',) * 3
PAPER_ROWS = ('dX', 'dY', 'dZ', 'dthX', 'dthY', 'dthZ', *(f'dI{i}' for i in range(8)))
PAPER_COLUMNS = ('dFX', 'dFY', 'dFZ', 'dMX', 'dMY', 'dMZ')

#: paper Table 3 frame -> REP 103 rig frame: v_rig = PAPER_TO_RIG @ v_paper (for vectors and pseudo-vectors)
PAPER_TO_RIG = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
_P6 = np.kron(np.eye(2), PAPER_TO_RIG)

#: SI size of one paper unit per row (the step) and per column (gf or gf*cm)
ROW_STEP_SI = np.array([LENGTH_STEP] * 3 + [ANGLE_STEP] * 3 + [CURRENT_STEP] * 8)
COLUMN_UNIT_SI = np.array([GF] * 3 + [GF_CM] * 3)


def _check_table(t: np.ndarray) -> np.ndarray:
    t = np.asarray(t, dtype=float)
    if t.shape != (14, 6):
        msg = f'derivative table must be 14x6 (rows {PAPER_ROWS}, columns {PAPER_COLUMNS}), got {t.shape}'
        raise ValueError(msg)
    return t


def _change_frame(table: np.ndarray, p6: np.ndarray) -> np.ndarray:
    """Re-express a 14x6 table (rows: 6 pose then 8 currents; columns: wrench) under v' = p6 v."""
    out = np.empty_like(table)
    out[:6] = p6 @ table[:6] @ p6.T  # rows are pose derivatives: D'[q', f'] = P[q'q] D[q f] P[f'f]
    out[6:] = table[6:] @ p6.T
    return out


def paper_table_to_si(table_paper: np.ndarray) -> np.ndarray:
    """Table 3 (14x6, paper frame, gf or gf*cm per step) -> SI derivatives in the REP 103 rig frame.

    Returns a 14x6 array D with D[q, f] = d wrench_f / d q in N/m, N, N*m/m, N*m/rad, N/A, N*m/A, rows
    (x, y, z, roll, pitch, yaw, I0..I7) and columns (Fx, Fy, Fz, Mx, My, Mz) of the rig frame.
    """
    t = _check_table(table_paper) * COLUMN_UNIT_SI[None, :] / ROW_STEP_SI[:, None]
    return _change_frame(t, _P6)


def si_table_to_paper(table_si: np.ndarray) -> np.ndarray:
    """Inverse of :func:`paper_table_to_si`: SI REP 103 derivatives -> paper frame and units."""
    t = _change_frame(_check_table(table_si), _P6.T)
    return t * ROW_STEP_SI[:, None] / COLUMN_UNIT_SI[None, :]


def vector_paper_to_rig(v: np.ndarray) -> np.ndarray:
    """A 3-vector (or pseudo-vector) in the paper's Table 3 frame -> REP 103 rig frame."""
    return PAPER_TO_RIG @ np.asarray(v, dtype=float)


def vector_rig_to_paper(v: np.ndarray) -> np.ndarray:
    """A 3-vector (or pseudo-vector) in the REP 103 rig frame -> the paper's Table 3 frame."""
    return PAPER_TO_RIG.T @ np.asarray(v, dtype=float)


def grams(value_g: float) -> float:
    """Mass in grams -> kg."""
    return value_g * 1e-3


def gram_mm2(value: float) -> float:
    """Moment of inertia in g*mm^2 -> kg*m^2."""
    return value * 1e-9
