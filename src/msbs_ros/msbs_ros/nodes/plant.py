"""plant node: msbs_core's Plant behind ROS topics, and the clock of the graph (/clock, simulated time).

Period k integrates [t_k, t_k+1) with the currents stamped t_k and then publishes the pose stamped t_k+1.
lockstep: period k runs once its currents have arrived (``rtf`` > 0 also paces it by the wall clock);
realtime: period k runs at wall time start + (k+1) dt whatever has arrived; currents that miss that deadline are
replaced by the newest ones that did arrive (an amplifier's DAC holds its output) and counted.  See
``nodes/README.md`` for the budget and what the plant reports.
"""
from __future__ import annotations

import math
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, KeyValue
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from msbs_core.errors import InputError
from msbs_core.sim.builders import build_operating_range, build_plant
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, String
from std_srvs.srv import SetBool, Trigger

from msbs_ros import conversions as cv
from msbs_ros import qos, topics
from msbs_ros.diagnostics import ERROR, FIRST_PERIOD, OK, WARN, Window, status_values
from msbs_ros.node_defaults import component_defaults
from msbs_ros.nodes.base import IDLE_POLL, GraphNode, lost_msg, preflight_specs, touchdown_msg
from msbs_ros.nodes.batch import MAX_AGE, PoseBatcher
from msbs_ros.nodes.reset_protocol import ResetProtocol
from msbs_ros.nodes.schedule import PeriodSchedule, PeriodTicker
from msbs_ros.nodes.spin import run_node
from msbs_ros.nodes.stall import CHAIN, UPSTREAM_NODES, silent_upstream, stall_failure
from msbs_ros.nodes.start_checks import StartChecks
from msbs_ros.params import ParamSpec
from msbs_ros.process import EXIT_REFUSED

#: realtime: the first periods run as in lockstep (each waits for its currents) while the chain's first
#: messages set up their connections; the wall-clock schedule starts after them (the physics is the same)
WARMUP_PERIODS = 20
#: s of wall clock after a resume before the next realtime deadline (the chain's first pass after the pause)
RESUME_SLACK = 0.02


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
    follows_pause = False
    def __init__(self, **kwargs) -> None:
        super().__init__(topics.PLANT, specs(), **kwargs)
        p = self.params
        cfg = self.node_config('plant', {'substeps': p['substeps']})
        self.plant = build_plant(cfg)
        self.envelope = build_operating_range(cfg)
        self.lost = ''  #: the first excursion from the operating range (one line), '' while inside it
        self._coils = list(topics.coil_names(cfg))
        self.plant.reset(np.array(p['initial_pose']))
        stream = self.stream_qos()
        self.pose_pub = self.create_chain_publisher(
            PoseStamped, topics.TRUE_POSE, stream, lambda: cv.pose_stamped(0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)),
            sampled=True)
        self.twist_pub = self.create_publisher(TwistStamped, topics.TRUE_TWIST, stream)
        self.events_pub = self.create_publisher(DiagnosticArray, topics.PLANT_EVENTS, qos.EVENTS)
        self.clock_pub = self.create_publisher(Clock, topics.CLOCK, qos.CLOCK)
        self.ready_pub = self.create_publisher(String, topics.PLANT_READY, qos.EVENTS)
        self.batch = PoseBatcher(self, p['batch_periods'])
        self.create_timer(MAX_AGE, self.batch.flush_stale, clock=self.steady_clock)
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
        self.touchdowns = 0
        self.first_touchdown = ''
        self._t_wall_start = time.monotonic()
        self._last_advance_wall = time.monotonic()
        self.lateness = Window()  #: realtime: currents arrival - deadline, s (negative: in time)
        self.tick_late = Window()  #: realtime: how late the plant ran a period after its tick, s
        self.peers: dict[str, tuple[float, dict[str, str]]] = {}  #: node -> (monotonic time, last report values)
        self._clock_every = int(p['clock_every'])
        self._rtf = float(p['rtf'])
        self._twist_msg = cv.twist_stamped(0, (0.0,) * 3, (0.0,) * 3)
        self._clock_msg = Clock()
        self.paused_pub = self.create_publisher(Bool, topics.PLANT_PAUSED, qos.EVENTS)
        self.create_service(SetBool, topics.PAUSE, self.on_pause)
        self.create_service(Trigger, topics.STEP, self.on_step)
        self.step_budget = 0  #: periods the step service still allows while paused
        self.pauses = 0
        self.paused = bool(p['start_paused'])
        if self.paused:
            self.paused_pub.publish(Bool(data=True))
        self._initial_pose = np.array(p['initial_pose'])
        self._wrench_log: list[tuple[np.ndarray, float]] = []  #: every external wrench command, in arrival order
        self.resets = 0
        service = self.create_service(Trigger, topics.RESET, lambda _request, response: self.reset.request(response))
        self.reset = ResetProtocol(self, service, CHAIN, UPSTREAM_NODES)
        self.ack_sub = self.create_subscription(KeyValue, topics.RESET_ACK, self.reset.on_ack, qos.EVENTS)

    # -- simulation controls --------------------------------------------------------------------------------
    def on_pause(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        """data true: pause; false: resume where it stopped (the schedule re-anchored, so no period jumps)."""
        if self.reset.busy():
            response.success, response.message = False, self.reset.busy()
            return response
        pause = bool(request.data)
        if pause != self.paused:
            self.paused = pause
            self.step_budget = 0
            if pause:
                self.pauses += 1
            else:
                self._resume_clock()
            self.paused_pub.publish(Bool(data=pause))
            self.get_logger().info(f'{"paused" if pause else "resumed"} at t = {self.k * self.dt:.3f} s')
        response.success = True
        response.message = f'{"paused" if pause else "running"} at t = {self.k * self.dt:.6f} s (period {self.k})'
        if not pause and self.lockstep and self.started:
            self._run_lockstep()
        return response

    def on_step(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        if self.reset.busy():
            response.success, response.message = False, self.reset.busy()
            return response
        if not self.paused:
            response.success = False
            response.message = f'not paused (t = {self.k * self.dt:.6f} s): pause first'
            return response
        n = int(self.params['step_periods'])
        self.step_budget += n
        self._last_advance_wall = time.monotonic()
        response.success = True
        response.message = f'stepping {n} periods from t = {self.k * self.dt:.6f} s (period {self.k})'
        if self.started and self.lockstep:
            self._run_lockstep()
        return response

    def _may_advance(self) -> bool:
        """Whether the next period may run: not paused, or paused with steps left (one is used)."""
        if not self.paused:
            return True
        if self.step_budget > 0:
            self.step_budget -= 1
            return True
        return False

    def _resume_clock(self) -> None:
        """After a pause: the stall timer and the schedule start from now, so no period is due at once."""
        now = time.monotonic()
        self._last_advance_wall = now
        ticker = self.periods.ticker
        if ticker is not None:
            ticker.start = now - self.k * ticker.dt + (RESUME_SLACK if not self.lockstep else 0.0)

    # -- reset (the protocol: nodes/reset_protocol.py; the plant's part here) ----------------------------------
    def hold(self) -> bool:
        """Hold the run while the nodes reset (the wall-clock watchdogs hold as when paused); whether it was
        paused already."""
        was_paused = self.paused
        if not self.paused:
            self.paused = True
            self.paused_pub.publish(Bool(data=True))
        self.step_budget = 0
        return was_paused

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
        self.touchdowns, self.first_touchdown, self.lost = 0, '', ''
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
            self.paused = False
            self._resume_clock()
            self.paused_pub.publish(Bool(data=False))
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

    def _read_currents(self, msg: JointState) -> list[float]:
        """The currents in coil order; the fast path for the usual message, conversions for the rest."""
        e = msg.effort
        if len(e) == len(self._coils) and list(msg.name) == self._coils:
            c = e.tolist()
            if all(map(math.isfinite, c)):
                return c
        return cv.currents_from_msg(msg, topics.COIL_CURRENTS, self._coils).tolist()

    def on_currents(self, msg: JointState) -> None:
        st = msg.header.stamp
        ns = st.sec * cv.NS + st.nanosec
        arrived = time.monotonic()
        if msg.header.frame_id != self._tag and (self._run_id or self.epoch):
            self.health.count('currents of another run')  # a stray publisher's: never parsed, never used
            return
        try:
            currents = self._read_currents(msg)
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
            self._run_lockstep()
        elif self.started and self.periods.ticker is None:
            periods = self.periods
            periods.max_lead = max(periods.max_lead, k - self.k)  # the budget's fallback figure (nodes/preflight.py)
            self._run_warmup()

    # -- lockstep ---------------------------------------------------------------------------------------------
    def _run_lockstep(self) -> float:
        """Run every period whose currents are in (and, with rtf, whose wall time has come); seconds to wait."""
        periods = self.periods
        while self.exit_code is None and periods.has(self.k) and self.reset.pending is None:
            if self.paused and self.step_budget <= 0:
                return 0.1
            if periods.ticker is not None and not self.paused:
                wait = periods.ticker.due(self.k + 1) - time.monotonic()
                if wait > 0:
                    return wait
            self._may_advance()
            self.advance(periods.take(self.k))  # realtime warm-up: also the value a later miss holds
        return 0.1

    def _run_warmup(self) -> float:
        """Realtime warm-up: the lockstep periods; a period whose currents a later period's overtook on the way
        (the chain's inputs keep the newest only) holds the newest currents, as at a missed deadline.  Seconds to
        wait."""
        wait = self._run_lockstep()
        later = self.periods.overtaken(self.k)
        if later is not None and self.reset.pending is None and not self.paused:
            while self.exit_code is None and self.k < later:
                self.periods.deadlines.miss(self.k * self.dt)
                self.health.count('warm-up periods held')
                self.advance(self.periods.dac)
            wait = self._run_lockstep()
        return wait

    def _end_preflight(self) -> None:
        """The verdict: refuse (exit 2) when the round trip does not fit, unless ``force``."""
        preflight = self.periods.preflight
        preflight.done = True
        reported = [self.peers.get(name, (0.0, {}))[1].get(key) for name, key in
                    ((topics.LASER_SENSOR, 'latency periods'), (topics.AMPLIFIER, 'delay periods'))]
        if all(v is not None and v.isdigit() for v in reported):
            preflight.chain_periods = 1 + sum(int(v) for v in reported)
        verdict = preflight.verdict(force=self.params['force'])
        self.health.values.update(preflight.values())
        if preflight.passed():
            self.get_logger().info(verdict)
        elif self.params['force']:
            self.get_logger().warning(verdict)
            self.health.set_level(WARN, 'realtime preflight failed; running on (force)')
        else:
            self.fail(EXIT_REFUSED, verdict)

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
        wait = self._run_lockstep()
        if self.paused and self.step_budget <= 0:
            self._last_advance_wall = time.monotonic()  # standing still on purpose is no stall
            return wait
        idle = time.monotonic() - self._last_advance_wall
        limit = self._stall_limit()
        if self.exit_code is None and idle > limit:
            self._stall(idle)
        return min(wait, max(0.0, limit - idle))

    def _stall_limit(self) -> float:
        """s of standing still that is a stall: ``stall_timeout``; before the launch's first period
        ``start_timeout`` (the chain's first pass also waits for the links the plant cannot see match)."""
        if self.k == 0 and self.epoch == 0:
            return max(self.params['stall_timeout'], self.params['start_timeout'])
        return self.params['stall_timeout']

    def _stall(self, idle: float) -> None:
        """Simulated time stood still: name the first node of the chain that went silent (nodes/stall.py)."""
        culprit, topic = silent_upstream(self, self.peers, time.monotonic(), idle)
        first = self.k == 0 and self.epoch == 0
        self.fail(*stall_failure(self.k * self.dt, idle, culprit, topic, first,
                                 self.checks.silent_nodes() if first else ''))

    # -- realtime -------------------------------------------------------------------------------------------
    def _poll_realtime(self) -> float:
        """Run every period whose deadline has passed (each a whole dt, never a jittered one); seconds to wait."""
        if self.reset.pending is not None:
            return self.reset.poll()
        periods = self.periods
        if self.paused:  # the model is held; a step runs each period once its currents are in
            while self.exit_code is None and periods.has(self.k) and self._may_advance():
                self.advance(periods.take(self.k))
            return 0.01 if self.step_budget else 0.1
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
            self.touchdowns += 1
            if not self.first_touchdown:
                self.first_touchdown = f'{event.surface} at t = {event.t:.3f} s'
            self.health.set_level(ERROR, f'touchdown on the {event.surface} at t = {event.t:.4f} s')
            if self.touchdowns <= 3 or self.touchdowns % 1000 == 0:  # a model on the floor bounces at every step
                self.get_logger().error(f'touchdown on the {event.surface} at t = {event.t:.6f} s, '
                                        f'position {event.position} (touchdowns so far: {self.touchdowns})')
            self.events_pub.publish(touchdown_msg(self.period_ns(event.t), event.surface, event.t, event.position,
                                                  'msbs_emulated_rig'))
            if self.touchdowns == 1:
                self.publish_health()  # the ERROR is known at once, not at the next 1 Hz report
        if not self.lost:
            excursion = self.envelope.check(self.plant.t, self.plant.pose_tuple())
            if excursion is not None:
                self.on_excursion(excursion)
        self.publish_state()

    def on_excursion(self, excursion) -> None:
        """The model left the rig's operating range: ERROR, one log line and the 'lost' event, once."""
        self.lost = excursion.describe()
        self.health.set_level(ERROR, f'model lost: {self.lost}')
        self.get_logger().error(f'model lost: {self.lost}')
        self.events_pub.publish(lost_msg(self.period_ns(excursion.t), excursion, 'msbs_emulated_rig'))
        self.publish_health()

    def publish_state(self) -> None:
        x = self.plant.state_tuple()
        ns = self.k * self.dt_ns
        sec, nanosec = divmod(ns, cv.NS)
        m = self.pose_pub.loan()  # the pose first: it is the next link of the chain
        m.header.stamp.sec, m.header.stamp.nanosec = sec, nanosec
        p, o = m.pose.position, m.pose.orientation
        p.x, p.y, p.z, o.x, o.y, o.z, o.w = x[0:7]
        self.pose_pub.publish(m)
        self.batch.add(ns, x)
        if self.k % self._clock_every == 0:
            c = self._clock_msg.clock
            c.sec, c.nanosec = sec, nanosec
            self.clock_pub.publish(self._clock_msg)
        if self.twist_pub.get_subscription_count():
            # angular velocity body -> rig: w' = w + qw t + q x t, t = 2 q x w (q = vector part)
            qx, qy, qz, qw = x[3:7]
            wx, wy, wz = x[10:13]
            tx, ty, tz = 2.0 * (qy * wz - qz * wy), 2.0 * (qz * wx - qx * wz), 2.0 * (qx * wy - qy * wx)
            tw = self._twist_msg
            tw.header.stamp.sec, tw.header.stamp.nanosec = sec, nanosec
            lin, ang = tw.twist.linear, tw.twist.angular
            lin.x, lin.y, lin.z = x[7:10]
            ang.x = wx + qw * tx + (qy * tz - qz * ty)
            ang.y = wy + qw * ty + (qz * tx - qx * tz)
            ang.z = wz + qw * tz + (qx * ty - qy * tx)
            self.twist_pub.publish(tw)

    def update_health(self) -> None:
        h = self.health
        h.values['t [s]'] = f'{self.plant.t:.6f}'
        h.values['periods'] = str(self.k)
        h.values['touchdowns'] = str(self.touchdowns)
        if self.first_touchdown:
            h.values['first touchdown'] = self.first_touchdown
        if self.lost:
            h.values['model lost'] = self.lost
        h.values['wrench commands'] = str(self.wrench_commands)
        h.values['paused'] = str(self.paused).lower()
        h.values['pauses'] = str(self.pauses)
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
        if self.touchdowns == 0 and not self.lost and self.started:
            self.finish_health(f'running ({self.mode})')


def main(args=None) -> int:
    return run_node(PlantNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
