"""A node stopped during start-up: the launch ends with exit 3 naming it, within start_timeout, never hangs."""
from __future__ import annotations

import re
import signal

import pytest
from msbs_testing.graph import Launch

pytestmark = pytest.mark.graph

START_TIMEOUT = 12.0  #: s, the plant's and the driver's (default 30 s); generous for discovery on a loaded machine


def test_a_controller_stopped_before_the_loop_closed_is_named_exit_3(tmp_path, domain_id):
    params = tmp_path / 'start.yaml'
    params.write_text(''.join(f'{n}:\n  ros__parameters:\n    start_timeout: {START_TIMEOUT}\n'
                              for n in ('plant', 'experiment_driver')))
    launch = Launch('--mode', 'lockstep', '--experiment', 'hold', '--duration', '600', '--no-scene', '--params',
                    str(params), domain_id=domain_id, cwd=tmp_path / 'run')
    try:
        assert launch.wait_for(r'started controller \(pid \d+\)', 90), launch.text()[-3000:]
        launch.signal('controller', signal.SIGSTOP)  # before it could join the graph
        code, out = launch.wait(timeout=START_TIMEOUT + 120)
    finally:
        launch.close()
    assert code == 3, out[-3000:]
    last = [ln for ln in out.splitlines() if ln.startswith('msbs launch:')]
    assert last and re.search(r'did not start: .*controller', last[-1]), out[-3000:]
