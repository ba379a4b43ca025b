"""rig node: one :class:`~msbs_ros.hardware.interface.RigInterface` implementation behind the rig's topics.

``implementation``: 'emulated' (:class:`~msbs_ros.hardware.emulated.EmulatedRig`, realtime or lockstep) or
'device' (:class:`~msbs_ros.hardware.device.DeviceRig`, realtime).  It publishes and subscribes the topics the
plant, laser_sensor and amplifier nodes do, so the controller cannot tell which rig is behind them.  Per period
k (lockstep: when the command stamped t_k arrives; realtime: at wall time start + (k+1) dt with the newest
command, a miss counted when it is not the one of period k): ``write(t_k, u)``, publish the currents, ``read``
and publish the state of k + 1 (stamps are simulated time; the node publishes /clock).

It is a managed node (``rclpy.lifecycle``): the standard ``~/change_state``, ``~/get_state``,
``~/get_available_states``, ``~/get_available_transitions`` and ``~/transition_event`` drive the hardware
lifecycle (:class:`~msbs_ros.hardware.interface.Lifecycle`): configure connects (or builds the emulation),
activate holds the actual currents (command = state) and starts the periods, deactivate ramps the currents to zero
and stops them, cleanup disconnects, shutdown does what is left of those.  ``autostart`` (the default for ``msbs
run rig``) configures and activates at start; ``msbs launch`` sets it false and drives the transitions itself
(:mod:`msbs_ros.launch.lifecycle_manager`).  A device fault deactivates with ERROR: ``on_error`` (the hardware's
safe state, currents to zero) takes it to unconfigured, as ros2_control does, and the node ends with exit code 4.
The coils are the run configuration's rig file's (names and count on every message and packet); a device
driving another number of coils is refused at the handshake (exit 2).
"""
from __future__ import annotations

import functools
import ipaddress
import time

from geometry_msgs.msg import (
    PoseWithCovarianceStamped,
    WrenchStamped,
)
from msbs_core.components.watchdog import CommandWatchdog
from msbs_core.errors import ConfigError
from msbs_core.sim.builders import rig_spec
from rclpy.lifecycle import LifecycleNodeMixin, LifecycleState, TransitionCallbackReturn
from sensor_msgs.msg import JointState
from std_msgs.msg import Header

from msbs_ros import conversions as cv
from msbs_ros import qos, topics
from msbs_ros.diagnostics import ERROR, FIRST_PERIOD, OK, WARN
from msbs_ros.hardware.interface import CallbackReturn, Lifecycle, State
from msbs_ros.hardware.realtime import RealtimeRig
from msbs_ros.node_defaults import component_defaults, run_config
from msbs_ros.nodes.base import IDLE_POLL, GraphNode, preflight_specs, unmatched
from msbs_ros.nodes.rig_outputs import RigOutputs
from msbs_ros.nodes.schedule import PeriodSchedule
from msbs_ros.nodes.spin import run_node
from msbs_ros.params import ParamSpec
from msbs_ros.process import EXIT_MODEL_LOST, EXIT_OK, EXIT_REFUSED, EXIT_START

IMPLEMENTATIONS = ('emulated', 'device')
#: s a node finalized through its lifecycle service keeps spinning (its answer and last report go out), then exits 0
FINALIZED_LINGER = 0.5


def _ip_address(host: str) -> str | None:
    try:
        ipaddress.ip_address(host)
        return None
    except ValueError:
        return f'device_host: {host!r} is not an IP address; expected e.g. 127.0.0.1'


def specs() -> tuple[ParamSpec, ...]:
    d = component_defaults('plant')
    return (
        ParamSpec('implementation', 'emulated', 'rig implementation behind the topics', choices=IMPLEMENTATIONS),
        ParamSpec('seed', 0, 'emulated: run seed (the sensor noise is its share, as in the in-process run)', '',
                  bounds=(0, 2**31 - 1)),
        ParamSpec('initial_pose', [float(v) for v in d['initial_pose']], 'emulated: pose at start x, y, z (m), roll, '
                  'pitch, yaw (rad)', 'm, rad', bounds=(-1.0, 1.0), length=6),
        ParamSpec('wait_for_driver', False, 'lockstep: start once the experiment driver\'s first external wrench '
                  'command has arrived'),
        ParamSpec('start_timeout', 30.0, 'give up waiting for the graph / the device after this long', 's',
                  bounds=(0.1, 3600.0)),
        ParamSpec('device_host', '127.0.0.1', 'device: UDP address of the device (loopback unless device_remote)',
                  check=_ip_address),
        ParamSpec('device_remote', False, 'device: allow a device_host off this host (explicit only: the wire '
                  'protocol has no authentication; README security notes)'),
        ParamSpec('device_port', 47000, 'device: UDP port of the device', '', bounds=(1024, 65535)),
        ParamSpec('device_timeout', 0.05, 'device: no valid STATE for this long is a fault (on_error)', 's',
                  bounds=(1e-3, 10.0)),
        ParamSpec('watchdog_timeout', 0.05, 'realtime: no current command for this long trips the watchdog', 's',
                  bounds=(1e-3, 10.0)),
        ParamSpec('ramp_time', 0.05, 'ramp of the current commands to zero after a trip', 's', bounds=(0.0, 10.0)),
        ParamSpec('max_future', 1.0, 'reject a command stamped more than this ahead (at least 1000 periods)',
                  's', bounds=(0.0, 3600.0), runtime=True),
        ParamSpec('run_id', '', 'the launch\'s run id, announced on the ready topic at start'),
        ParamSpec('batch_periods', 10, f'periods per message of the pose batch ({topics.POSE_BATCH})', 'periods',
                  bounds=(1, 1000)),
        ParamSpec('clock_every', 10, 'publish /clock every this many periods', 'periods', bounds=(1, 1000)),
        ParamSpec('max_catch_up', 5, 'realtime: a rig node later than this many periods on its own schedule slips '
                  'the schedule by the excess instead of running a burst of periods no feedback can follow',
                  'periods', bounds=(0, 100000)),
        ParamSpec('autostart', True, 'configure and activate at start (false: wait unconfigured for the '
                  'lifecycle transitions, ~/change_state)'),
        ParamSpec('exit_on_error', False, 'a failed configure or activate ends the node (exit 2 refused, 4 no device), '
                  'as a launch wants; false: the node stays unconfigured or inactive for its manager to retry'),
        *preflight_specs(),
    )


def _rcl(result: CallbackReturn) -> TransitionCallbackReturn:
    return TransitionCallbackReturn.SUCCESS if result is CallbackReturn.SUCCESS else TransitionCallbackReturn.FAILURE


def _transition(callback):
    """A transition callback whose exception is an ERROR line naming it (rclpy would turn it into ERROR silently)."""
    @functools.wraps(callback)
    def run(self, state):
        try:
            return callback(self, state)
        except Exception as exc:  # noqa: BLE001 - the lifecycle's error processing takes over
            self.get_logger().error(f'{callback.__name__}: {type(exc).__name__}: {exc}')
            return TransitionCallbackReturn.ERROR
    return run


class RigNode(LifecycleNodeMixin, GraphNode):
    """The rig's topics in front of one :class:`~msbs_ros.hardware.interface.RigInterface`; a managed node."""

    def __init__(self, **kwargs) -> None:
        GraphNode.__init__(self, topics.RIG_NODE, specs(), **kwargs)
        self._created = time.monotonic()
        p = self.params
        kind = p['implementation']
        if kind == 'device':
            from msbs_ros.hardware.device import DeviceRig
            self.hw = DeviceRig()
        else:
            from msbs_ros.hardware.emulated import EmulatedRig
            self.hw = EmulatedRig()
        if self.mode not in self.hw.modes:
            raise ConfigError(f'node {self.get_name()}', 'mode', f'{kind} rig cannot run in {self.mode} mode',
                              ' or '.join(self.hw.modes))
        self.health.hardware_id = self.hw.hardware_id
        self.health.values['implementation'] = kind
        self.life = Lifecycle(self.hw)
        stream = self.stream_qos()
        self.out = RigOutputs(self, p['batch_periods'], p['clock_every'], self.hw.hardware_id)
        self.meas_pub = self.create_chain_publisher(PoseWithCovarianceStamped, topics.MEASURED_POSE, stream,
                                                   sampled=True)
        self.tick_pub = self.create_publisher(Header, topics.SENSOR_NO_SAMPLE, stream)
        self.currents_pub = self.create_chain_publisher(JointState, topics.COIL_CURRENTS, stream, sampled=True)
        self.guard(topics.CURRENT_COMMAND, topics.CONTROLLER)
        self.cmd_sub = self.create_subscription(JointState, topics.CURRENT_COMMAND, self.on_command,
                                                self.input_qos())
        self.create_subscription(WrenchStamped, topics.EXTERNAL_WRENCH, self.on_wrench, qos.COMMANDS)
        self.noise_std = run_config().vector('sensor.noise_std')
        self.watchdog = CommandWatchdog(p['watchdog_timeout'], p['ramp_time'])
        cfg = self.node_config('plant')
        self.coils = topics.coil_names(cfg)
        self._rig_file = str(rig_spec(cfg).path)
        self.held: list[float] = [0.0] * len(self.coils)
        #: realtime: the wall-clock schedule of the periods (the deadline tally and the slips)
        self.periods = PeriodSchedule(self.dt, len(self.coils), p['max_catch_up'])
        self.realtime = RealtimeRig(self, self.watchdog)  #: realtime: the newest command, the preflight
        self.k = 0
        self._pending_ns = 0
        self.started = False
        self.wrench_commands = 0
        self._rejected_since_report = 0
        self._fault = ''
        self._error = ''  #: a device fault: the deactivation it forces returns ERROR, so on_error runs
        self._refusal: tuple[int, str] | None = None  #: why the last configure failed (exit code, line)
        self._begun = False  #: the first activation's start (matching, ready, the driver) is done
        self._executor = None
        self._exit_at: float | None = None  #: finalized by ~/change_state: exit 0 at this monotonic time
        self._finalized = False
        self._stopped = lambda: False
        LifecycleNodeMixin.__init__(self, enable_communication_interface=True)

    # -- lifecycle (rcl_lifecycle's state machine; each transition drives the hardware's) --------------------
    def lifecycle_state(self) -> str:
        """The primary state's label: unconfigured, inactive, active or finalized.  Every rcl transition that
        succeeds drives the hardware's to the same state (on_error ends unconfigured in both), so the hardware's is
        the node's; finalized is the shutdown's."""
        return 'finalized' if self._finalized else self.life.state.value

    @_transition
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        p = self.params
        config = {'seed': p['seed'], 'initial_pose': p['initial_pose'], 'run_config': self.node_config('plant'),
                  'start_with_bias': not self.lockstep,
                  'host': p['device_host'], 'allow_remote': p['device_remote'],
                  'port': p['device_port'], 'device_timeout': p['device_timeout'],
                  'connect_timeout': p['start_timeout'], 'n_coils': len(self.coils), 'rig_file': self._rig_file}
        self.health.set_level(WARN, 'configuring')
        if self.life.configure(config) is CallbackReturn.SUCCESS:
            self.health.set_level(WARN, 'inactive (configured; activate starts the periods)')
            return TransitionCallbackReturn.SUCCESS
        refusal = getattr(self.hw, 'refusal', None)
        if refusal:
            self._refusal = (EXIT_REFUSED, f'{self.hw.hardware_id}: {refusal}')
        else:
            self._refusal = (EXIT_MODEL_LOST, f'on_configure failed ({self.hw.hardware_id}: no answer from the device '
                             f'within {p["start_timeout"]} s)' if p['implementation'] == 'device' else
                             'on_configure failed')
        if self.params['exit_on_error'] and not self.params['autostart']:
            self.fail(*self._refusal)  # the launch's manager asked: the node's exit code tells the launch why
        else:
            self.get_logger().error(self._refusal[1])
            self.health.set_level(ERROR, self._refusal[1])
        return TransitionCallbackReturn.FAILURE

    @_transition
    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        if self.life.activate() is not CallbackReturn.SUCCESS:
            if self.params['exit_on_error'] and not self.params['autostart']:
                self.fail(EXIT_MODEL_LOST, f'{self.hw.hardware_id}: on_activate failed')
            return TransitionCallbackReturn.FAILURE
        self.held = self.hw.currents()  # command = state
        self.get_logger().info(f'{self.hw.hardware_id}: configured and active; holding the actual currents '
                               f'{[round(v, 6) for v in self.held]} until the first command')
        return TransitionCallbackReturn.SUCCESS

    @_transition
    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.started = False
        if self._error:
            return TransitionCallbackReturn.ERROR  # a device fault: on_error takes the rig to its safe state
        self.health.set_level(WARN, 'inactive (deactivated: the currents ramped to zero)')
        return _rcl(self.life.deactivate())

    @_transition
    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.health.set_level(WARN, 'unconfigured (cleaned up)')
        return _rcl(self.life.cleanup())

    @_transition
    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        """What is left of deactivate and cleanup; finalized, the node then exits 0 (once its answer is out)."""
        self.started = False
        if self.life.state is State.ACTIVE:
            self.life.deactivate()
        if self.life.state is State.INACTIVE:
            self.life.cleanup()
        self._finalized = True
        self.health.set_level(WARN, 'finalized (shut down)')
        if self.exit_code is None and self._exit_at is None:
            self._exit_at = time.monotonic() + FINALIZED_LINGER
        return TransitionCallbackReturn.SUCCESS

    @_transition
    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        """From a failed transition (a device fault): the hardware's safe state, then unconfigured."""
        self.started = False
        self.life.fail(self._error or 'a lifecycle transition returned ERROR')
        return TransitionCallbackReturn.SUCCESS

    def start(self, executor, stopped=lambda: False) -> None:
        """``autostart``: configure and activate now; else wait (unconfigured) for the transitions.  The periods
        begin in :meth:`poll` once the node is active."""
        self._executor, self._stopped = executor, stopped
        if not self.params['autostart']:
            self.health.set_level(WARN, 'unconfigured (waiting for the lifecycle transitions)')
            where = f'{self.get_fully_qualified_name()}/change_state'
            self.get_logger().info(f'unconfigured: waiting for configure and activate on {where}')
            return
        if self.trigger_configure() != TransitionCallbackReturn.SUCCESS:
            self.fail(*(self._refusal or (EXIT_MODEL_LOST, 'on_configure failed')))
            return
        if self.trigger_activate() != TransitionCallbackReturn.SUCCESS:
            self.fail(EXIT_MODEL_LOST, f'{self.hw.hardware_id}: on_activate failed')
            return
        self._begin()

    def _begin(self) -> None:
        """Active: the periods start (the first activation: lockstep once the controller matched; the ready message;
        with ``wait_for_driver``, the driver's first wrench); a later activation resumes at period k."""
        p, executor, stopped = self.params, self._executor, self._stopped
        again = self._begun
        if not again:
            self._begun = True
            endpoints = [self.meas_pub, self.cmd_sub]
            if self.lockstep and not self.wait_matched(endpoints, p['start_timeout'], executor, stopped):
                self.fail(EXIT_START, f'lockstep start: no controller matched within {p["start_timeout"]} s: still '
                          f'unmatched {unmatched(endpoints)}')
                return
            self.out.ready(p['run_id'])
            deadline = time.monotonic() + p['start_timeout']
            while p['wait_for_driver'] and self.wrench_commands == 0 and time.monotonic() < deadline \
                    and not stopped():
                executor.spin_once(timeout_sec=0.02)
            if self.lockstep and p['wait_for_driver'] and self.wrench_commands == 0:
                self.fail(EXIT_START, f'lockstep start: no command on {topics.EXTERNAL_WRENCH} after '
                          f'{p["start_timeout"]} s')
                return
            self._first_period()
        if not self.lockstep:
            self.periods.start_clock(self.k, time.monotonic())
        self.started = True
        self.health.set_level(OK, f'running ({self.mode}' + (f', activated again at t = {self.k * self.dt:.3f} s)'
                                                             if again else ')'))
        self.publish_reading(self.life.read(self.k * self.dt), self.period_ns(self.k * self.dt))

    def _first_period(self) -> None:
        startup = time.monotonic() - self._created
        self.health.values['start-up to first period [s]'] = f'{startup:.3f}'
        self.get_logger().info(f'{FIRST_PERIOD} {startup:.2f} s after the rig node was created')

    def destroy_node(self) -> None:
        try:
            if self.lifecycle_state() in ('unconfigured', 'inactive', 'active'):
                self.trigger_shutdown()  # what is left of deactivate and cleanup; finalized
        finally:
            GraphNode.destroy_node(self)

    # -- inputs --------------------------------------------------------------------------------------------
    def on_wrench(self, msg: WrenchStamped) -> None:
        command = self.external_wrench(msg)
        if command is None:
            return
        w, t_eff = command
        if self.life.state.value == 'active' or self.lockstep:
            try:
                self.hw.set_external_wrench(w, t_eff)
            except Exception as exc:  # noqa: BLE001 - a rig that cannot apply loads must not die of one
                self.reject('wrench commands rejected', str(exc))
                return
        self.wrench_commands += 1

    def on_command(self, msg: JointState) -> None:
        ns = cv.stamp_to_ns(msg.header.stamp)
        u = self.checked_input(topics.CURRENT_COMMAND, ns, 'commands rejected',
                               lambda: cv.currents_list(msg, topics.CURRENT_COMMAND, self.coils))
        if u is None:
            return
        self.health.count('commands')
        if not self.lockstep:
            self.realtime.command(self.period_of(ns), u)
            return
        if not self.started or ns != self._pending_ns:
            self.health.count('commands out of step' if self.started else 'commands while not active')
            return
        self.period(self.core_time(ns), ns, u)
        self.publish_reading(self.life.read(self.k * self.dt), self.period_ns(self.k * self.dt))

    # -- the period ----------------------------------------------------------------------------------------
    def period(self, t: float, ns: int, u: list[float]) -> None:
        self.life.write(t, u)
        self.currents_pub.publish(cv.currents_msg(ns, self.hw.currents(), names=self.coils))
        self.k += 1

    def publish_reading(self, r, ns: int) -> None:
        self._pending_ns = ns
        self.out.publish(self.k, ns, None if r.true_pose is None else [float(v) for v in r.true_pose[:7]])
        if r.measured is not None:
            self.meas_pub.publish(cv.measurement_msg(ns, r.measured, self.noise_std))
            self.health.count('samples')
        elif self.lockstep:
            self.tick_pub.publish(cv.header(ns))
        if r.true_twist is not None:  # an observer's topic only
            twist = r.true_twist
            self.out.publish_twist(ns, lambda: (twist[:3], twist[3:]))
        for surface, t_ev, position in r.events:
            self.out.touchdown(ns, surface, t_ev, position)
        for fault in r.faults:
            self._on_fault(fault)

    def _on_fault(self, fault: str) -> None:
        if fault == 'device silent':
            self._error = fault
            self.trigger_deactivate()  # returns ERROR: on_error, the hardware's safe state, unconfigured
            self.fail(EXIT_MODEL_LOST, f'{self.hw.hardware_id}: {fault} for more than {self.params["device_timeout"]} '
                      's: on_error, currents commanded to zero')
        elif fault != self._fault:
            self._fault = fault
            self.health.set_level(ERROR, f'{self.hw.hardware_id}: {fault}')
            self.get_logger().error(f'{self.hw.hardware_id}: {fault}')

    def poll(self) -> float:
        if self._exit_at is not None:
            if time.monotonic() >= self._exit_at:
                self.request_exit(EXIT_OK)
            return 0.05
        if not self.started and self.life.state is State.ACTIVE and self.exit_code is None:
            self._begin()  # activated (at start or by ~/change_state): the periods begin
        if self.lockstep or not self.started:
            return IDLE_POLL  # lockstep: every period is driven by its command
        return self.realtime.poll()

    def update_health(self) -> None:
        h = self.health
        h.values['periods'] = str(self.k)
        h.values.update(self.out.health_values())
        h.values['lifecycle'] = self.lifecycle_state()
        h.values.update(self.hw.status())
        if not self.lockstep:
            h.values.update(self.periods.values())
        if self.out.touchdowns or self.watchdog.tripped_at is not None or self._fault:
            h.set_level(ERROR, h.message if h.level == ERROR else 'fault')
        elif self.started:
            self.finish_health(f'running ({self.hw.hardware_id}, {self.lifecycle_state()})')


def main(args=None) -> int:
    return run_node(RigNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
