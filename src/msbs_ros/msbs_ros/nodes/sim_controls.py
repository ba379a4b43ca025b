"""The plant's simulation controls: pause, resume and step (services ``topics.PAUSE`` and ``topics.STEP``; the
state on ``topics.PLANT_PAUSED``, which the other nodes follow so that their wall-clock watchdogs hold).

A pause holds the model where it is; a resume re-anchors the plant's schedule so that no period is due at once;
while paused, each step allows ``step_periods`` more periods, each run once its currents are in.  A reset in
progress refuses both (it holds the run itself: :meth:`SimControls.hold`, :meth:`SimControls.release`).
"""
from __future__ import annotations

from std_msgs.msg import Bool
from std_srvs.srv import SetBool, Trigger

from msbs_ros import qos, topics


class SimControls:
    """The pause and step services of ``plant`` (a :class:`~msbs_ros.nodes.plant.PlantNode`: its ``paused``
    flag, ``k``, ``dt``, ``lockstep``, ``started``, ``reset``, ``run_lockstep()`` and ``resume_clock()``)."""

    def __init__(self, plant, start_paused: bool) -> None:
        self.plant = plant
        self.step_budget = 0  #: periods the step service still allows while paused
        self.pauses = 0
        self.paused_pub = plant.create_publisher(Bool, topics.PLANT_PAUSED, qos.EVENTS)
        plant.create_service(SetBool, topics.PAUSE, self.on_pause)
        plant.create_service(Trigger, topics.STEP, self.on_step)
        plant.paused = bool(start_paused)
        if plant.paused:
            self.paused_pub.publish(Bool(data=True))

    def _at(self) -> str:
        plant = self.plant
        return f't = {plant.k * plant.dt:.6f} s (period {plant.k})'

    def on_pause(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        """data true: pause; false: resume where it stopped (the schedule re-anchored, so no period jumps)."""
        plant = self.plant
        if plant.reset.busy():
            response.success, response.message = False, plant.reset.busy()
            return response
        pause = bool(request.data)
        if pause != plant.paused:
            self.step_budget = 0
            if pause:
                self.pauses += 1
                self._set(True)
            else:
                self._set(False)
                plant.resume_clock()
            plant.get_logger().info(f'{"paused" if pause else "resumed"} at t = {plant.k * plant.dt:.3f} s')
        response.success = True
        response.message = f'{"paused" if pause else "running"} at {self._at()}'
        if not pause and plant.lockstep and plant.started:
            plant.run_lockstep()
        return response

    def on_step(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        """Paused: allow ``step_periods`` more periods."""
        plant = self.plant
        if plant.reset.busy():
            response.success, response.message = False, plant.reset.busy()
            return response
        if not plant.paused:
            response.success = False
            response.message = f'not paused (t = {plant.k * plant.dt:.6f} s): pause first'
            return response
        n = int(plant.params['step_periods'])
        self.step_budget += n
        plant.mark_progress()
        response.success = True
        response.message = f'stepping {n} periods from {self._at()}'
        if plant.started and plant.lockstep:
            plant.run_lockstep()
        return response

    def held(self) -> bool:
        """Paused with no step left: the model stands still on purpose."""
        return self.plant.paused and self.step_budget <= 0

    def may_advance(self) -> bool:
        """Whether the next period may run: not paused, or paused with steps left (one is used)."""
        if not self.plant.paused:
            return True
        if self.step_budget > 0:
            self.step_budget -= 1
            return True
        return False

    def hold(self) -> bool:
        """A reset holds the run (the wall-clock watchdogs hold as when paused); whether it was paused already."""
        was_paused = self.plant.paused
        if not was_paused:
            self._set(True)
        self.step_budget = 0
        return was_paused

    def release(self) -> None:
        """The reset is done and the run was not paused before it: run on."""
        self._set(False)
        self.plant.resume_clock()

    def _set(self, paused: bool) -> None:
        self.plant.paused = paused
        self.paused_pub.publish(Bool(data=paused))
