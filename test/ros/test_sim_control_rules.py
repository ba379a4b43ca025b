"""The plant's pause and step rules (nodes/sim_controls.py) without a graph: what each service answers, what the
paused topic says, how many periods a step allows, how a reset holds and releases the run."""
from __future__ import annotations

from msbs_ros.nodes.sim_controls import SimControls
from std_srvs.srv import SetBool, Trigger


class _Publisher:
    def __init__(self) -> None:
        self.sent: list[bool] = []

    def publish(self, msg) -> None:
        self.sent.append(bool(msg.data))


class _Logger:
    def info(self, _line: str) -> None:
        pass


class _Reset:
    def __init__(self) -> None:
        self.why = ''

    def busy(self) -> str:
        return self.why


class _Plant:
    """What SimControls asks of its plant."""

    dt = 1e-3
    lockstep = True

    def __init__(self, started: bool = True) -> None:
        self.k, self.started, self.paused = 0, started, False
        self.params = {'step_periods': 3}
        self.reset = _Reset()
        self.pub = _Publisher()
        self.services: dict[str, object] = {}
        self.runs = self.resumes = self.progress = 0

    def create_publisher(self, *_args):
        return self.pub

    def create_service(self, _type, name, callback):
        self.services[name] = callback

    def get_logger(self):
        return _Logger()

    def run_lockstep(self) -> None:
        self.runs += 1

    def resume_clock(self) -> None:
        self.resumes += 1

    def mark_progress(self) -> None:
        self.progress += 1


def _pause(controls: SimControls, data: bool):
    return controls.on_pause(SetBool.Request(data=data), SetBool.Response())


def _step(controls: SimControls):
    return controls.on_step(Trigger.Request(), Trigger.Response())


def test_pause_holds_and_resume_reanchors_and_runs_on():
    plant = _Plant()
    controls = SimControls(plant, start_paused=False)
    assert plant.pub.sent == [] and not plant.paused and controls.may_advance()
    r = _pause(controls, True)
    assert r.success and r.message == 'paused at t = 0.000000 s (period 0)'
    assert plant.paused and plant.pub.sent == [True] and controls.pauses == 1
    assert controls.held() and not controls.may_advance()
    r = _pause(controls, True)  # pausing a paused run: success, nothing published, not counted again
    assert r.success and plant.pub.sent == [True] and controls.pauses == 1
    plant.k = 250
    r = _pause(controls, False)
    assert r.success and r.message == 'running at t = 0.250000 s (period 250)'
    assert not plant.paused and plant.pub.sent == [True, False]
    assert plant.resumes == 1 and plant.runs == 1  # the schedule re-anchored, the lockstep periods run at once
    assert controls.may_advance() and not controls.held()


def test_a_step_allows_step_periods_each_while_paused_only():
    plant = _Plant()
    controls = SimControls(plant, start_paused=True)
    assert plant.paused and plant.pub.sent == [True]  # the latched state of a run that starts paused
    plant.paused = False
    r = _step(controls)
    assert not r.success and r.message == 'not paused (t = 0.000000 s): pause first' and controls.step_budget == 0
    plant.paused = True
    r = _step(controls)
    assert r.success and r.message == 'stepping 3 periods from t = 0.000000 s (period 0)'
    assert plant.progress == 1 and plant.runs == 1
    _step(controls)
    allowed = sum(controls.may_advance() for _ in range(100))  # bounded: a budget that never runs out fails here
    assert allowed == 6 and controls.held()
    _step(controls)
    _pause(controls, False)  # a resume drops the steps left: the run goes on
    assert controls.step_budget == 0


def test_a_reset_in_progress_refuses_pause_and_step_and_holds_the_run():
    plant = _Plant()
    controls = SimControls(plant, start_paused=False)
    plant.reset.why = 'a reset to epoch 1 is in progress: try again once it is done'
    for r in (_pause(controls, True), _step(controls)):
        assert not r.success and r.message == plant.reset.why
    assert not plant.paused and plant.pub.sent == []
    plant.reset.why = ''
    assert controls.hold() is False  # it was running: held now, the watchdogs told
    assert plant.paused and plant.pub.sent == [True] and controls.pauses == 0  # a reset's hold is no pause
    controls.release()
    assert not plant.paused and plant.pub.sent == [True, False] and plant.resumes == 1
    _pause(controls, True)
    _step(controls)
    assert controls.hold() is True and controls.step_budget == 0  # paused before: stays paused, steps dropped
    assert plant.pub.sent == [True, False, True]


def test_before_the_start_a_resume_or_a_step_runs_nothing():
    plant = _Plant(started=False)
    controls = SimControls(plant, start_paused=True)
    _step(controls)
    _pause(controls, False)
    assert plant.runs == 0 and not plant.paused
