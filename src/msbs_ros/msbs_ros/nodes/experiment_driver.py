"""experiment_driver node: plays the paper's experiments (step sequence, drag sweep, hold) on the graph.

At start it waits until the controller and the plant subscribe, then publishes the whole schedule of
time-stamped commands at once (reliable, transient local), records the true pose of every period from the
plant's pose batch (and, for the drag sweep, the balance's inputs from their 1 kHz streams), and when the
experiment's time is over computes the RMSE per DOF with the core's analysis, writes the result file, logs the
table and exits 0.  A touchdown seen on the plant's events is part of the result.
"""
from __future__ import annotations

import json
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Pose, PoseArray, PoseStamped, PoseWithCovarianceStamped, WrenchStamped
from msbs_core.components import rotation
from msbs_core.sim import experiments
from msbs_core.sim.builders import build_operating_range
from msbs_core.sim.report import format_result, save_result
from rclpy.duration import Duration
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from msbs_ros import conversions as cv
from msbs_ros import qos, topics
from msbs_ros.diagnostics import status_values
from msbs_ros.nodes.base import GraphNode, unmatched
from msbs_ros.nodes.spin import run_node
from msbs_ros.params import ParamSpec
from msbs_ros.process import EXIT_STALL

#: s of wall clock with no pose recorded, the plant past the run's end, after which the recording is known broken
STUCK_AFTER = 5.0

SPECS = (
    ParamSpec('experiment', 'step', 'what to play: step (Fig. 14), drag (Fig. 15) or hold (equilibrium)',
              choices=('step', 'drag', 'hold')),
    ParamSpec('duration', 0.0, 'run length (simulated time in lockstep); 0 = the experiment\'s own length', 's',
              bounds=(0.0, 1e6)),
    ParamSpec('result_file', '', 'write the recorded trajectory and the RMSE table here (.npz); empty = do not'),
    ParamSpec('run_id', '', 'publish the schedule only once the plant of this run id is ready (empty: at once; '
              '"any": any plant\'s ready, for a partial launch whose plant is on another launch)'),
    ParamSpec('start_timeout', 30.0, 'give up waiting for the controller and the plant after this long', 's',
              bounds=(0.1, 3600.0)),
    ParamSpec('progress_period', 5.0, 'log a progress line (simulated time, real-time factor) this often of wall '
              'clock while the run goes (0: never; msbs launch --quiet)', 's', bounds=(0.0, 3600.0)),
)


def first_excursion(envelope, t: np.ndarray, pose: np.ndarray) -> str:
    """The first of the recorded poses ``pose`` (N, 6; m, rad) at times ``t`` (N,) outside ``envelope`` (an
    :class:`~msbs_core.components.envelope.OperatingRange`), described in one line; '' if none."""
    if not len(pose):
        return ''
    outside = ~np.all(np.abs(pose - envelope.centre) <= envelope.half_widths, axis=1)  # NaN counts as outside
    if not outside.any():
        return ''
    row = int(np.argmax(outside))
    return envelope.check(float(t[row]), pose[row]).describe()


class ExperimentDriverNode(GraphNode):
    follows_reset = True

    def __init__(self, **kwargs) -> None:
        super().__init__(topics.EXPERIMENT_DRIVER, SPECS, **kwargs)
        p = self.params
        self.cfg = self.node_config('experiment_driver')
        self.sched = experiments.named_schedule(self.cfg, p['experiment'], p['duration'] or None)
        self.coils = topics.coil_names(self.cfg)
        self.duration = self.sched.duration
        #: the rig's operating range, built now (a rig's model takes a few tenths of a second): the end of a run,
        #: which the other side of a partial launch waits for, pays nothing for it
        self.envelope = build_operating_range(self.cfg)
        self.setpoint_pub = self.create_publisher(PoseStamped, topics.SETPOINT, qos.COMMANDS)
        self.wrench_pub = self.create_publisher(WrenchStamped, topics.EXTERNAL_WRENCH, qos.COMMANDS)
        stream = self.stream_qos()
        # every period's true pose, ten at a time (nodes/batch.py): the driver costs the 1 kHz chain nothing per period
        self.pose_sub = self.create_subscription(PoseArray, topics.POSE_BATCH, self.on_pose_batch,
                                                 qos.profile('batch', self.mode))
        self.rec: dict[str, dict[int, tuple]] = {'measured': {}, 'currents': {}, 'demand': {}, 'estimate': {}}
        if p['experiment'] == 'drag':  # the balance analysis needs them; the others only the true pose
            self.create_subscription(PoseWithCovarianceStamped, topics.MEASURED_POSE, self._recorder(
                'measured', lambda m: cv.pose6_from_msg(m)), stream)
            self.create_subscription(JointState, topics.COIL_CURRENTS, self._recorder(
                'currents', lambda m: cv.currents_from_msg(m, topics.COIL_CURRENTS, self.coils)), stream)
            self.create_subscription(WrenchStamped, topics.WRENCH_DEMAND, self._recorder(
                'demand', lambda m: cv.wrench_from_msg(m)), stream)
        self.diagnostics: dict[str, dict[str, str]] = {}
        self.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self.on_diagnostics, qos.DIAGNOSTICS)
        self.touchdown = ''
        self.lost = ''  #: the first loss of the model: a touchdown or a 'lost' event (the operating range)
        self.plant_ready = not p['run_id']
        self.create_subscription(String, topics.PLANT_READY, self.on_ready, qos.EVENTS)
        self.done_pub = self.create_publisher(String, topics.EXPERIMENT_DONE, qos.EVENTS)
        self.create_subscription(DiagnosticArray, topics.PLANT_EVENTS, self.on_event, qos.EVENTS)
        self.t: list[float] = []
        self.poses: list[tuple] = []
        self.published = False
        self.done = False
        self._last_k: int | None = None  #: period of the last true pose recorded (checked after a reset)
        self._batches = 0  #: pose batches received
        self._first_refused = ''  #: the first pose refused as out of sequence this epoch (for the stall's line)
        self._last_record_wall = time.monotonic()  #: when the last pose was recorded
        if p['progress_period'] > 0:
            self.create_timer(p['progress_period'], self._report_progress, clock=self.steady_clock)

    def start(self, executor, stopped=lambda: False) -> None:
        timeout = self.params['start_timeout']
        endpoints = [self.setpoint_pub, self.wrench_pub, self.pose_sub]
        if not self.wait_matched(endpoints, timeout, executor, stopped):
            self.get_logger().error(f'no controller or no plant matched within {timeout} s: still unmatched '
                                    f'{unmatched(endpoints)}')
            self.request_exit(3)
            return
        deadline = time.monotonic() + timeout
        while not self.plant_ready and time.monotonic() < deadline and not stopped():
            executor.spin_once(timeout_sec=0.05)
        if not self.plant_ready:
            self.get_logger().error(f'no ready message of this run\'s plant on {topics.PLANT_READY} within {timeout} s')
            self.request_exit(3)
            return
        self.publish_schedule()

    def on_ready(self, msg: String) -> None:
        if msg.data == self.params['run_id'] or self.params['run_id'] == 'any':
            self.plant_ready = True

    def publish_schedule(self) -> None:
        # the wall clock starts before the plant can hear the first message: the run's real-time factor is
        # never overstated by a driver preempted between its publish and its clock read
        self._wall0 = time.monotonic()
        for t_eff, pose6 in self.sched.setpoints:
            self.setpoint_pub.publish(cv.setpoint_msg(cv.seconds_to_ns(t_eff), pose6))
        for t_eff, wrench in self.sched.wrenches:
            self.wrench_pub.publish(cv.wrench_stamped(cv.seconds_to_ns(t_eff), wrench))
        self.published = True
        self.get_logger().info(f'{self.params["experiment"]}: {len(self.sched.setpoints)} setpoints, '
                               f'{len(self.sched.wrenches)} external wrenches published; {self.duration:g} s')

    def on_reset(self) -> None:
        """A new epoch: the experiment again from t = 0 (the controller and the plant queue the schedule again, so it
        is not published twice): the recording and the touchdown dropped, the wall clock of the run restarted."""
        self.t, self.poses, self.touchdown, self.lost, self._last_k = [], [], '', '', None
        self._first_refused = ''
        for store in self.rec.values():
            store.clear()
        self._wall0 = self._last_record_wall = time.monotonic()

    def on_event(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name == 'touchdown' and not self.touchdown:
                v = status_values(status)
                surface, t = v.get('surface', status.message), float(v.get('t', 'nan'))
                self.touchdown = f'touchdown on {surface} at t = {t:.3f} s'
                self.lost = self.lost or self.touchdown
            elif status.name == 'lost' and not self.lost:
                self.lost = status.message

    def on_pose_batch(self, msg: PoseArray) -> None:
        self._batches += 1
        ns = cv.stamp_to_ns(msg.header.stamp)
        for pose in msg.poses:
            self.on_pose(ns, pose)
            ns += self.dt_ns

    def on_pose(self, ns: int, pose: Pose) -> None:
        """The true pose of the period stamped ``ns``."""
        if self.done or not self.published:
            return
        t = self.core_time(ns)
        if t < 0:
            return
        if self.epoch:  # after a reset: a pose of the epoch before, still in flight, is not of this run
            k = self.period_of(ns)
            if k is None or not self.in_sequence(self._last_k, k):
                self.health.count('poses of an earlier epoch')
                if not self._first_refused:
                    expected = 0 if self._last_k is None else self._last_k + 1
                    self._first_refused = (f' (the first: period {k if k is not None else ns} after '
                                           f'{self._last_k}, expected {expected})')
                return
            self._last_k = k
        if t >= self.duration - 1e-9:
            # periods k with k dt < duration, as the in-process run; this state's predecessors are all in by now
            self.finish()
            return
        p, q = pose.position, pose.orientation
        self._last_record_wall = time.monotonic()
        self.t.append(t)
        self.poses.append((p.x, p.y, p.z, *rotation.rpy_from_quat_s(q.x, q.y, q.z, q.w)))

    def on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            # merge: a figure a node reported once (e.g. its control rate) stays known if a later report lacks it
            self.diagnostics.setdefault(status.name, {}).update(
                {'level': str(status.level[0]), 'message': status.message, **status_values(status)})
            if status.name in (f'{topics.PLANT}: health', f'{topics.RIG_NODE}: health'):
                self._check_progress(self.diagnostics[status.name])

    def _report_progress(self) -> None:
        """Every ``progress_period`` s of wall clock: how far the recorded run is, and how fast it goes."""
        if self.done or not self.published:
            return
        now = time.monotonic()
        t = self.t[-1] + self.dt if self.t else 0.0
        wall = now - self._wall0
        share = 100 * t / self.duration
        self.get_logger().info(f'progress: t = {t:.2f} s of {self.duration:g} s recorded ({share:.0f} %) in '
                               f'{wall:.1f} s wall, {t / wall if wall > 0 else 0.0:.2f}x real time')

    def _check_progress(self, plant: dict[str, str]) -> None:
        """The plant (or rig) reports simulated time past the run's end, yet no pose has been recorded for
        :data:`STUCK_AFTER` s: a batch was lost (lockstep records every period in order), so the run can never end
        by itself: say what was recorded and end it (exit 5) instead of waiting for ever."""
        if self.done or not self.published or plant.get('epoch', '0') != str(self.epoch):
            return
        try:
            t = float(plant['t [s]']) if 't [s]' in plant else int(plant['periods']) * self.dt
        except (KeyError, ValueError):
            return
        idle = time.monotonic() - self._last_record_wall
        if t <= self.duration + self.dt or idle < STUCK_AFTER:
            return
        recorded = f'up to t = {self.t[-1]:.3f} s ({len(self.t)} periods)' if self.t else 'no period'
        self.fail(EXIT_STALL, f'the plant is at t = {t:.3f} s (epoch {self.epoch}), past the run\'s {self.duration:g} '
                  f's, and no pose was recorded for {idle:.1f} s: this run recorded {recorded}; '
                  f'{self.health.counters["poses of an earlier epoch"]} poses refused as out of sequence'
                  f'{self._first_refused}, '
                  f'{self._batches} batches received: a batch on {topics.POSE_BATCH} was lost; ending the run')

    def _recorder(self, key: str, read):
        store = self.rec[key]

        def callback(msg) -> None:
            try:
                store[cv.stamp_to_ns(msg.header.stamp)] = tuple(read(msg))
            except Exception:  # noqa: BLE001 - a bad message is not the driver's business
                self.health.count(f'{key} messages unreadable')
        return callback

    def finish(self) -> None:
        self.done = True
        t = np.array(self.t)
        if not len(t):
            self.get_logger().error(f'{self.params["experiment"]}: the run reached t = {self.duration:g} s but none '
                                    f'of its poses on {topics.POSE_BATCH} reached the driver (starved on a loaded '
                                    'machine?): no result')
            self.request_exit(1)
            return
        pose = np.array(self.poses)
        if not self.lost:  # the plant's 'lost' event or touchdown may have come after the run's last pose
            self.lost = first_excursion(self.envelope, t, pose)
        keys = [self.period_ns(v) for v in t]
        nan6, nan_n = (float('nan'),) * 6, (float('nan'),) * len(self.coils)
        arrays = {name: np.array([store.get(k, nan_n if name == 'currents' else nan6) for k in keys])
                  for name, store in self.rec.items()}
        traj = experiments.recorded_trajectory(self.cfg, self.sched, t, pose, arrays['measured'], arrays['currents'],
                                               arrays['demand'], arrays['estimate'])
        result = experiments.analyse(self.cfg, self.params['experiment'], self.sched, traj)
        wall = time.monotonic() - self._wall0
        result['real_time_factor'] = np.array(t[-1] / wall if wall > 0 else float('nan'))
        result['diagnostics'] = np.array(json.dumps(self.diagnostics))
        result['mode'] = np.array(self.mode)
        result['touchdown'] = np.array(self.touchdown)
        result['lost'] = np.array(self.lost)
        if self.params['result_file']:
            save_result(self.params['result_file'], **result)
        self.get_logger().info(f'done: {len(t)} periods, {t[-1]:.3f} s in {wall:.2f} s wall '
                               f'(real-time factor {float(result["real_time_factor"]):.2f})\n{format_result(result)}')
        # the other side of a partial launch ends on this (reliable): wait until it is delivered, or 2 s
        self.done_pub.publish(String(data=self.params['run_id']))
        self.done_pub.wait_for_all_acked(Duration(seconds=2.0))
        self.request_exit(0)


def main(args=None) -> int:
    return run_node(ExperimentDriverNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
