"""The paper's published numbers (Tables 1-3, the step RMSEs), loaded once and converted to SI at the edge."""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from msbs_core import units
from msbs_core.errors import ConfigError
from msbs_core.paths import config_dir
from msbs_core.yaml_input import load_yaml, preview

#: Table 1: mass 886.47 g; Ixx, Iyy, Izz in g*mm^2 (body frame, x along the cylinder axis)
MODEL_MASS = units.grams(886.47)
MODEL_INERTIA = np.diag([units.gram_mm2(335569.75), units.gram_mm2(1220414.71), units.gram_mm2(1189679.71)])

#: Section 3.2 / Table 2.  Table 2 prints 1.35 T for the small magnet, but its current 4.4245e4 A follows
#: from Eq. 12 with the 1.39 T of section 3.1 (1.35 T would give 4.2972e4 A): 1.35 is a misprint.
LARGE_MAGNET = {'outer_diameter': 0.150, 'inner_diameter': 0.050, 'thickness': 0.025, 'remanence': 1.066,
                'coil_diameter': 0.100, 'turns': 1, 'current': 2.1207e4}
SMALL_MAGNET = {'outer_diameter': 0.035, 'inner_diameter': 0.0, 'thickness': 0.040, 'remanence': 1.39,
                'coil_diameter': 0.035, 'turns': 1, 'current': 4.4245e4}
ELECTROMAGNET = {'outer_diameter': 0.180, 'inner_diameter': 0.140, 'thickness': 0.020, 'turns': 255,
                 'mean_diameter': 0.160}

#: Section 3.3: the zero-current weight equilibrium is 40 mm below the rig centre
EQUILIBRIUM_DEPTH = 0.040

#: Section 3.4: step-response RMSEs, SI (m, rad), REP 103 names
STEP_RMSE = {'x': 0.0851e-3, 'y': 0.0842e-3, 'z': 0.1146e-3,
             'roll': 0.0911 * units.DEG, 'pitch': 0.1411 * units.DEG, 'yaw': 0.0975 * units.DEG}


@dataclass(frozen=True)
class DerivativeTable:
    """A derivative table: 6 + n_coils rows (6 pose, then the coil currents) by 6 wrench columns."""

    paper: np.ndarray | None  #: Table 3's layout (8 coils only): paper frame, gf or gf*cm per 10 mm / 10 deg / 20 A
    si: np.ndarray  #: REP 103 rig frame, SI per metre / radian / ampere

    @property
    def stiffness(self) -> np.ndarray:
        """6x6 K with wrench = K @ d_pose (K[f, q] = d wrench_f / d q), SI, REP 103."""
        return self.si[:6].T.copy()

    @property
    def current_gain(self) -> np.ndarray:
        """6 x n_coils B with wrench = B @ currents, SI, REP 103."""
        return self.si[6:].T.copy()


#: largest magnitude of a derivative-table entry (paper units; Table 3's largest is about 1.3e3)
TABLE_LIMIT = 1e7


def _plausible(v: object) -> bool:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return False
    try:
        return math.isfinite(v) and abs(v) <= TABLE_LIMIT
    except OverflowError:
        return False


def load_table3(path: Path | None = None) -> DerivativeTable:
    """Load the paper's Table 3 exactly as printed (``config/paper_table3.yaml``)."""
    path = Path(path) if path is not None else config_dir() / 'paper_table3.yaml'
    doc = load_yaml(path, 'Table-3-format YAML file (e.g. config/paper_table3.yaml)')
    rows = doc.get('rows') if isinstance(doc, dict) else None
    if not isinstance(rows, dict):
        raise ConfigError(path, 'rows', 'missing', 'a mapping of the 14 Table 3 rows')
    n_current = sum(1 for k in rows if re.fullmatch(r'dI\d+', str(k)))
    if n_current != 8:
        raise ConfigError(path, 'rows', f'{n_current} current rows (dI0, dI1, ...)',
                          "the 8 rows dI0..dI7 of the paper's 8-coil table (msbs identify fits the paper's symmetric "
                          "layout of two mirror-symmetric groups of 4 coils; for another rig, msbs model --config RIG "
                          "computes its (6 + n) x 6 table)")
    unknown = sorted(str(k) for k in rows if k not in units.PAPER_ROWS)
    if unknown:
        raise ConfigError(path, f'rows.{unknown[0][:40]}', 'unknown row', f'the rows {", ".join(units.PAPER_ROWS)}')
    table = np.zeros((14, 6))
    for i, name in enumerate(units.PAPER_ROWS):
        row = rows.get(name)
        if not isinstance(row, list) or len(row) != 6 or not all(_plausible(v) for v in row):
            raise ConfigError(path, f'rows.{name}', f'got {preview(row)}',
                              f'a list of 6 finite numbers within +-{TABLE_LIMIT:g} (gf, gf*cm)')
        table[i] = row
    return DerivativeTable(paper=table, si=units.paper_table_to_si(table))
