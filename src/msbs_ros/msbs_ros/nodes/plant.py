"""plant node: msbs_core's Plant behind ROS topics, and the clock of the graph (/clock, simulated time).

Period k integrates [t_k, t_k+1) with the currents stamped t_k and then publishes the pose stamped t_k+1.
lockstep: period k runs once its currents have arrived (``rtf`` > 0 also paces it by the wall clock);
realtime: period k runs at wall time start + (k+1) dt whatever has arrived; currents that miss that deadline are
replaced by the newest ones that did arrive (an amplifier's DAC holds its output) and counted.  See
``nodes/README.md`` for the budget and what the plant reports.
"""
from __future__ import annotations

import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, KeyValue
from geometry_msgs.msg import WrenchStamped
from msbs_core.errors import InputError
from msbs_core.sim.builders import build_operating_range, build_plant
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from msbs_ros import conversions as cv
from msbs_ros import qos, topics
from msbs_ros.diagnostics import FIRST_PERIOD, OK, WARN, Window, status_values
from msbs_ros.node_defaults import component_defaults
from msbs_ros.nodes.base import IDLE_POLL, GraphNode, conclude_preflight, preflight_specs
from msbs_ros.nodes.reset_protocol import ResetProtocol
from msbs_ros.nodes.rig_outputs import RigOutputs
from msbs_ros.nodes.schedule import PeriodSchedule, PeriodTicker
from msbs_ros.nodes.sim_controls import SimControls
from msbs_ros.nodes.spin import run_node
from msbs_ros.nodes.stall import CHAIN, UPSTREAM_NODES, report_stall, stall_limit
from msbs_ros.nodes.start_checks import StartChecks
from msbs_ros.params import ParamSpec

#: realtime: the first periods run as in lockstep (each waits for its currents) while the chain's first
#: messages set up their connections; the wall-clock schedule starts after them (the physics is the same)
WARMUP_PERIODS = 20
#: s of wall clock after a resume before the next realtime deadline (the chain's first pass after the pause)
RESUME_SLACK = 0.02
#: the emulated rig's hardware id in its events and /diagnostics
HARDWARE_ID = 'msbs_emulated_rig'


def specs() -> tuple[ParamSpec, ...]:
    d = component_defaults('plant')
    return (
        ParamSpec('substeps', int(d['substeps']), 'RK4 sub-steps per control period', '', bounds=(1, 1000)),
        ParamSpec('initial_pose', [float(v) for v in d['initial_pose']],
                  'pose at start x, y, z (m), roll, pitch, yaw (rad), rig frame', 'm, rad', bounds=(-1.0, 1.0),
                  length=6),
        ParamSpec('wait_for_driver', False, 'start once the experiment driver\'s first external wrench has arrived'),
        ParamSpec('run_id', '', 'the launch\'s run id, announced on the ready topic once the domain is ours'),
        ParamSpec('clock_every', 10, 'publish /clock every this many periods', 'periods', bounds=(1, 1000)),
        ParamSpec('start_timeout', 30.0, 'give up waiting for the graph to match after this long', 's',
                  bounds=(0.1, 3600.0)),
        ParamSpec('rtf', 0.0, 'lockstep: real-time factor to pace at (0: as fast as the graph can)', '',
                  bounds=(0.0, 1000.0)),
        ParamSpec('max_catch_up', 5, 'realtime: a plant later than this many periods on its own schedule slips the '
                  'schedule by the excess instead of integrating a burst of periods no feedback can follow',
                  'periods', bounds=(0, 100000)),
        ParamSpec('start_paused', False, 'start paused: the first period runs on resume or step'),
        ParamSpec('step_periods', 1, 'periods the step service runs while paused', 'periods', bounds=(1, 10_000_000),
                  runtime=True),
        ParamSpec('reset_timeout', 5.0, 'the reset service fails if a node has not acknowledged the new epoch after '
                  'this long', 's', bounds=(0.1, 3600.0), runtime=True),
        ParamSpec('batch_periods', 10, f'periods per message of the pose batch ({topics.POSE_BATCH}, for observers '
                  'that need every period)', 'periods', bounds=(1, 1000)),
        *preflight_specs(),
        ParamSpec('stall_timeout', 2.0, 'lockstep: simulated time standing still this long (wall clock) is a stall',
                  's', bounds=(0.1, 3600.0)),
    )


class PlantNode(GraphNode):
    """The emulated rig's physics and clock; its parts: the period schedule (nodes/schedule.py), the start checks
    (nodes/start_checks.py), the reset protocol (nodes/reset_protocol.py), pause and step
    (nodes/sim_controls.py), its outputs (nodes/rig_outputs.py) and the stall report (nodes/stall.py)."""

    follows_pause = False

    def __init__(self, **kwargs) -> None:
        super().__init__(topics.PLANT, specs(), **kwargs)
        p = self.params
        cfg = self.node_config('plant', {'substeps': p['substeps']})
        self.plant = build_plant(cfg)
        self.envelope = build_operating_range(cfg)
        self._coils = list(topics.coil_names(cfg))
        self.plant.reset(np.array(p['initial_pose']))
        self.out = RigOutputs(self, p['batch_periods'], p['clock_every'], HARDWARE_ID)
        self._created = time.monotonic()
        self.checks = StartChecks(self, self._created)
        self._run_id = p['run_id']
        self._tag = topics.run_tag(self._run_id, 0)  #: the currents' frame_id of this epoch (see topics.run_tag)
        self.currents_sub = self.create_chain_subscription(JointState, topics.COIL_CURRENTS, self.on_currents,
                                                     self.input_qos())
        self.create_subscription(WrenchStamped, topics.EXTERNAL_WRENCH, self.on_wrench, qos.COMMANDS)
        self.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self.on_diagnostics, qos.DIAGNOSTICS)
        self.guard(topics.COIL_CURRENTS, 'amplifier')
        self.guard(topics.TRUE_POSE, topics.PLANT)
        self.k = 0  #: the period to integrate next (the state published last is t_k)
        #: which currents each period integrates, and when (lockstep: once they are in; realtime: at its deadline)
        self.periods = PeriodSchedule(self.dt, len(self._coils), p['max_catch_up'])
        self._last_in: int | None = None  #: period of the last currents taken
        self.started = False
        self.wrench_commands = 0
        self._t_wall_start = time.monotonic()
        self._last_advance_wall = time.monotonic()
        self.lateness = Window()  #: realtime: currents arrival - deadline, s (negative: in time)
        self.tick_late = Window()  #: realtime: how late the plant ran a period after its tick, s
        self.peers: dict[str, tuple[float, dict[str, str]]] = {}  #: node -> (monotonic time, last report values)
        self._rtf = float(p['rtf'])
        self.controls = SimControls(self, p['start_paused'])
        self._initial_pose = np.array(p['initial_pose'])
        self._wrench_log: list[tuple[np.ndarray, float]] = []  #: every external wrench command, in arrival order
        self.resets = 0
        service = self.create_service(Trigger, topics.RESET, lambda _request, response: self.reset.request(response))
        self.reset = ResetProtocol(self, service, CHAIN, UPSTREAM_NODES)
        self.ack_sub = self.create_subscription(KeyValue, topics.RESET_ACK, self.reset.on_ack, qos.EVENTS)

    # -- simulation controls (nodes/sim_controls.py; the plant's part here) ----------------------------------
    def resume_clock(self) -> None:
        """After a pause: the stall timer and the schedule start from now, so no period is due at once."""
        now = time.monotonic()
        self._last_advance_wall = now
        ticker = self.periods.ticker
        if ticker is not None:
            ticker.start = now - self.k * ticker.dt + (RESUME_SLACK if not self.lockstep else 0.0)

    # -- reset (the protocol: nodes/reset_protocol.py; the plant's part here) ----------------------------------
    def reset_state(self, epoch: int) -> None:
        """The plant's part: the initial pose at rest, period 0, the external-wrench schedule queued again, no
        currents, no touchdown, the realtime figures and schedule afresh."""
        self.epoch = epoch
        self._tag = topics.run_tag(self._run_id, epoch)
        self.plant.reset(self._initial_pose)
        for w, t_eff in self._wrench_log:
            self.plant.set_external_wrench(w, t_eff)
        self.k = 0
        self.periods.restart()
        self._last_in = None
        self.out.reset()
        self.lateness, self.tick_late = Window(), Window()
        self._newest_ns = 0
        self.resets += 1

    def resume_after_reset(self, epoch: int, was_paused: bool) -> str:
        """Every node has reset: the state and /clock of t = 0, then run (or stay paused) as before; 'running' or
        'paused'."""
        now = time.monotonic()
        self._t_wall_start = self._last_advance_wall = now
        if self.lockstep and self._rtf > 0:
            self.periods.ticker = PeriodTicker(self.dt / self._rtf, now)
        self.health.set_level(OK, f'reset to t = 0 (epoch {epoch})')
        self.publish_state()  # the pose and /clock of t = 0: the chain's first period of the new epoch
        if not was_paused:
            self.controls.release()
        return 'paused' if self.paused else 'running'

    def mark_progress(self) -> None:
        """Standing still on purpose (paused, waiting for a reset's acknowledgements) is no stall."""
        self._last_advance_wall = time.monotonic()

    # -- start ----------------------------------------------------------------------------------------------
    def start(self, executor, stopped=lambda: False) -> None:
        """Wait for the graph (:class:`~msbs_ros.nodes.start_checks.StartChecks`), then the first period."""
        self.health.set_level(WARN, 'waiting for the graph to match')
        if not self.checks.run(executor, stopped):
            return
        self.started = True
        self.health.set_level(OK, f'running ({self.mode})')
        now = time.monotonic()
        self._t_wall_start = self._last_advance_wall = now
        # lockstep with rtf: the pace; realtime: the deadlines, set when the warm-up periods are done
        self.periods.ticker = PeriodTicker(self.dt / self._rtf, now) if self.lockstep and self._rtf > 0 else None
        self.publish_state()
        self._cpu_start = time.process_time()
        self.startup_s = now - self._created
        self.get_logger().info(f'{FIRST_PERIOD} {self.startup_s:.2f} s after the plant node was created')

    # -- inputs ---------------------------------------------------------------------------------------------
    def on_wrench(self, msg: WrenchStamped) -> None:
        command = self.external_wrench(msg)
        if command is None:
            return
        w, t_eff = command
        if self.started and t_eff < self.plant.t - 1e-9:
            self.health.count('wrench commands late')  # applied now: the run is no longer reproducible
        self.plant.set_external_wrench(w, t_eff)
        self._wrench_log.append((w, t_eff))
        self.wrench_commands += 1

    def on_diagnostics(self, msg: DiagnosticArray) -> None:
        now = time.monotonic()
        for status in msg.status:
            node = status.name.split(':')[0]
            self.peers[node] = (now, status_values(status))

    def on_currents(self, msg: JointState) -> None:
        st = msg.header.stamp
        ns = st.sec * cv.NS + st.nanosec
        arrived = time.monotonic()
        if msg.header.frame_id != self._tag and (self._run_id or self.epoch):
            self.health.count('currents of another run')  # a stray publisher's: never parsed, never used
            return
        try:
            currents = cv.currents_list(msg, topics.COIL_CURRENTS, self._coils)
        except InputError as exc:
            self.reject('currents rejected', str(exc))
            return
        k = self.period_of(ns)
        if k is None:
            self.reject('currents rejected', f'{topics.COIL_CURRENTS}: stamp {ns * 1e-9:.9f} s is not on the period '
                        'grid')
            return
        if not self.in_sequence(self._last_in, k):
            self.health.count('currents out of sequence')  # a duplicate, a jump ahead or a stray: never used
            return
        self.count_skipped(self._last_in, k)
        self._last_in = k
        late = self.periods.arrive(k, currents, arrived, self.k)
        if late is not None:  # realtime: too late for its period, yet the newest value the DAC has seen
            self.lateness.add(late)
            return
        if self.started and self.lockstep:
            self.run_lockstep()
        elif self.started and self.periods.ticker is None:
            periods = self.periods
            periods.max_lead = max(periods.max_lead, k - self.k)  # the budget's fallback figure (nodes/preflight.py)
            self._run_warmup()

    # -- lockstep ---------------------------------------------------------------------------------------------
    def run_lockstep(self) -> float:
        """Run every period whose currents are in (and, with rtf, whose wall time has come); seconds to wait."""
        periods = self.periods
        while self.exit_code is None and periods.has(self.k) and self.reset.pending is None:
            if self.controls.held():
                return 0.1
            if periods.ticker is not None and not self.paused:
                wait = periods.ticker.due(self.k + 1) - time.monotonic()
                if wait > 0:
                    return wait
            self.controls.may_advance()
            self.advance(periods.take(self.k))  # realtime warm-up: also the value a later miss holds
        return 0.1

    def _run_warmup(self) -> float:
        """Realtime warm-up: the lockstep periods; a period whose currents a later period's overtook on the way
        (the chain's inputs keep the newest only) holds the newest currents, as at a missed deadline.  Seconds to
        wait."""
        wait = self.run_lockstep()
        later = self.periods.overtaken(self.k)
        if later is not None and self.reset.pending is None and not self.paused:
            while self.exit_code is None and self.k < later:
                self.periods.deadlines.miss(self.k * self.dt)
                self.health.count('warm-up periods held')
                self.advance(self.periods.dac)
            wait = self.run_lockstep()
        return wait

    def _end_preflight(self) -> None:
        """The verdict (refused: exit 2, unless ``force``), with the budget the sensor and the amplifier report."""
        preflight = self.periods.preflight
        reported = [self.peers.get(name, (0.0, {}))[1].get(key) for name, key in
                    ((topics.LASER_SENSOR, 'latency periods'), (topics.AMPLIFIER, 'delay periods'))]
        if all(v is not None and v.isdigit() for v in reported):
            preflight.chain_periods = 1 + sum(int(v) for v in reported)
        conclude_preflight(self, preflight)

    def poll(self) -> float:
        """Once started: the lockstep or the realtime schedule (and a reset in progress)."""
        if not self.started:
            return IDLE_POLL
        if self.checks.watch_until is not None and not self.checks.watch():
            return IDLE_POLL
        return self._poll_lockstep() if self.lockstep else self._poll_realtime()

    def _poll_lockstep(self) -> float:
        if self.reset.pending is not None:
            return self.reset.poll()
        wait = self.run_lockstep()
        if self.controls.held():
            self._last_advance_wall = time.monotonic()  # standing still on purpose is no stall
            return wait
        idle = time.monotonic() - self._last_advance_wall
        limit = stall_limit(self.params, self.k == 0 and self.epoch == 0)
        if self.exit_code is None and idle > limit:
            report_stall(self, idle)
        return min(wait, max(0.0, limit - idle))

    # -- realtime -------------------------------------------------------------------------------------------
    def _poll_realtime(self) -> float:
        """Run every period whose deadline has passed (each a whole dt, never a jittered one); seconds to wait."""
        if self.reset.pending is not None:
            return self.reset.poll()
        periods = self.periods
        if self.paused:  # the model is held; a step runs each period once its currents are in
            while self.exit_code is None and periods.has(self.k) and self.controls.may_advance():
                self.advance(periods.take(self.k))
            return 0.01 if self.controls.step_budget else 0.1
        if periods.ticker is None:  # warm-up: lockstep periods, then the schedule starts one period from now
            self._run_warmup()
            if self.k < WARMUP_PERIODS and time.monotonic() - self._t_wall_start < self.params['stall_timeout']:
                return 0.001
            periods.start_clock(self.k, time.monotonic(), self.params['preflight'], self.params['preflight_slack'])
        now = time.monotonic()
        periods.catch_up(self.k, now)
        while self.exit_code is None and periods.due(self.k, now):
            currents, late, tick_late, first_miss = periods.run_due(self.k, now)
            self.tick_late.add(tick_late)
            if late is not None:
                self.lateness.add(late)
            elif first_miss:
                self.get_logger().warning(f'deadline missed: no currents for period t = {self.k * self.dt:.3f} s at '
                                          'its deadline; holding the newest currents')
                self.publish_health()  # the first miss is known at once (the run equals lockstep up to it)
            self.advance(currents)
            now = time.monotonic()
        periods.drop_stale(self.k)
        if periods.preflight_over(self.k):
            self._end_preflight()  # its periods are done, or its verdict known early
            if self.exit_code is not None:
                return IDLE_POLL
        return periods.wait(self.k, time.monotonic())

    # -- integration ----------------------------------------------------------------------------------------
    def advance(self, currents: list[float]) -> None:
        """Integrate period k with ``currents``, publish the state of k + 1."""
        events = self.plant.step(self.dt, currents)
        self.k += 1
        self._last_advance_wall = time.monotonic()
        for event in events:
            self.out.touchdown(self.period_ns(event.t), event.surface, event.t, event.position)
        if not self.out.lost:
            excursion = self.envelope.check(self.plant.t, self.plant.pose_tuple())
            if excursion is not None:
                self.out.left_range(self.period_ns(excursion.t), excursion)
        self.publish_state()

    def publish_state(self) -> None:
        """The state of t_k (nodes/rig_outputs.py)."""
        x = self.plant.state_tuple()
        ns = self.k * self.dt_ns
        self.out.publish(self.k, ns, x[0:7])
        self.out.publish_twist(ns, lambda: rig_twist(x))

    def update_health(self) -> None:
        h = self.health
        h.values['t [s]'] = f'{self.plant.t:.6f}'
        h.values['periods'] = str(self.k)
        h.values.update(self.out.health_values())
        h.values['wrench commands'] = str(self.wrench_commands)
        h.values['paused'] = str(self.paused).lower()
        h.values['pauses'] = str(self.controls.pauses)
        h.values['epoch'] = str(self.epoch)
        h.values['resets'] = str(self.resets)
        if self.started:
            h.values['start-up to first period [s]'] = f'{self.startup_s:.3f}'
            if self.k:
                cpu = (time.process_time() - self._cpu_start) / self.k
                h.values['process cpu per period [ms]'] = f'{cpu * 1e3:.4f}'
            wall = time.monotonic() - self._t_wall_start
            h.values['real-time factor'] = f'{self.plant.t / wall:.4g}' if wall > 0 else 'nan'
        if not self.lockstep:
            h.values.update(self.periods.values())
            h.values.update(self.lateness.summary('currents lateness', 1e3, 'ms'))
            h.values.update(self.tick_late.summary('tick lateness', 1e3, 'ms'))
        if self.out.touchdowns == 0 and not self.out.lost and self.started:
            self.finish_health(f'running ({self.mode})')


def rig_twist(x) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """The twist of the state ``x`` (13,) in the rig frame: its linear velocity as it is, its angular velocity
    turned from the body frame, w' = w + qw t + q x t with t = 2 q x w (q the quaternion's vector part)."""
    qx, qy, qz, qw = x[3:7]
    wx, wy, wz = x[10:13]
    tx, ty, tz = 2.0 * (qy * wz - qz * wy), 2.0 * (qz * wx - qx * wz), 2.0 * (qx * wy - qy * wx)
    return ((x[7], x[8], x[9]), (wx + qw * tx + (qy * tz - qz * ty), wy + qw * ty + (qz * tx - qx * tz),
                                 wz + qw * tz + (qx * ty - qy * tx)))


def main(args=None) -> int:
    return run_node(PlantNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
