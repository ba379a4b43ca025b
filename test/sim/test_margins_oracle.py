"""The PD loops' margins (msbs_core.control.pd.axis_margins) against python-control's ``stability_margins`` on
the same loop L(s) (``docs/pd_design.md``): the rational part built with python-control's transfer functions,
the delays exp(-s T) and exp(-s dt/2) applied to its frequency response, the margins found by python-control
from that response (an FRD).  Lower gain margin: against python-control's DC gain of the rational part."""
from __future__ import annotations

import math

import numpy as np
import pytest
from msbs_core.control.pd import design_pd
from msbs_core.rig.paper import MODEL_INERTIA, MODEL_MASS, load_table3

control = pytest.importorskip('control')

TABLE = load_table3()
DESIGNS = {
    'paper': {'bandwidth_hz': 10.0, 'damping': 0.7, 'dt': 1e-3, 'loop_delay': 2e-3, 'current_lag': 1e-3,
              'derivative_filter_hz': 100.0},
    'slow, long delays': {'bandwidth_hz': 5.0, 'damping': 1.0, 'dt': 2e-3, 'loop_delay': 5e-3, 'current_lag': 3e-3,
                          'derivative_filter_hz': 60.0},
}


@pytest.mark.parametrize('name', sorted(DESIGNS))
def test_margins_equal_python_controls_on_every_axis(name):
    d = design_pd(TABLE.stiffness, MODEL_MASS, MODEL_INERTIA, **DESIGNS[name])
    w = np.logspace(-2, math.log10(20 * math.pi / d.dt), 3000)
    s = 1j * w
    worst = {'pm [deg]': 0.0, 'fc [rel]': 0.0, 'gm+ [dB]': 0.0, 'gm- [dB]': 0.0}
    for j, m in enumerate(d.margins):
        M, k, kp, kd = d.inertia6[j], TABLE.stiffness[j, j], d.kp[j], d.kd[j]
        plant = control.tf([1.0], np.polymul([d.current_lag, 1.0], [M, 0.0, -k]))
        derivative = control.tf([kd, 0.0], [d.tau_d, 1.0])
        response = (kp + derivative(s) * np.exp(-s * d.dt / 2)) * plant(s) * np.exp(-s * d.loop_delay)
        gm, pm, _sm, _wpc, wgc, _wms = control.stability_margins(control.frd(response, w), returnall=True)
        assert len(pm) >= 1, m.axis
        i = int(np.argmin(pm))
        worst['pm [deg]'] = max(worst['pm [deg]'], abs(m.phase_margin_deg - pm[i]))
        worst['fc [rel]'] = max(worst['fc [rel]'], abs(m.crossover_hz * 2 * math.pi / wgc[i] - 1.0))
        upper = [20 * math.log10(g) for g in np.atleast_1d(gm) if g > 1.0]
        worst['gm+ [dB]'] = max(worst['gm+ [dB]'], abs(m.gain_margin_upper_db - min(upper)))
        if k > 0:  # open-loop unstable: L(0) = -kp / k; the gain may shrink by |L(0)| at most
            dc = abs(control.dcgain(kp * plant))
            worst['gm- [dB]'] = max(worst['gm- [dB]'], abs(m.gain_margin_lower_db + 20 * math.log10(dc)))
        else:
            assert m.gain_margin_lower_db == float('-inf'), m.axis
    print(f'\n{name}: max |ours - python-control| over the six axes: '
          + ', '.join(f'{key} {value:.2g}' for key, value in worst.items()))
    assert worst['pm [deg]'] <= 1e-3 and worst['fc [rel]'] <= 1e-5
    assert worst['gm+ [dB]'] <= 0.01 and worst['gm- [dB]'] <= 1e-9
