"""The topic contract of the emulated rig: names, types, units, frames, rates and QoS.

The single source of truth for the README's interface table (``python -m msbs_ros.topics`` prints it) and for the
conformance tests.  SI units, REP 103 frames.  Stamps are period-indexed simulated time in both modes (t_k = k dt;
the plant publishes /clock): true pose of t_k; the measured pose delivered in period k; the command and the
currents of the period they are for; setpoints and external wrenches "effective at" their stamp, published ahead.
QoS names are profiles of :mod:`msbs_ros.qos`.
"""
from __future__ import annotations

from dataclasses import dataclass

#: frame ids
RIG_FRAME = 'msbs_rig'  #: REP 103 rig frame: origin at the rig centre, x along the tunnel flow, z up
BODY_FRAME = 'msbs_model'  #: body frame of the suspended model: origin at its centre of mass, x along its axis

#: coil names of the paper's rig, in the order of Table 3's current rows dI0..dI7 (JointState.name carries them)
COIL_NAMES = tuple(f'coil{i}' for i in range(8))


def coil_names(cfg) -> tuple[str, ...]:
    """The coil names of the run's rig file (``plant.rig_file`` of the run configuration ``cfg``), in current order:
    the one source of every node's JointState names and sizes."""
    from msbs_core.sim.builders import rig_spec

    return tuple(c.name for c in rig_spec(cfg).coils)


@dataclass(frozen=True)
class Topic:
    name: str
    type: str  #: ROS interface type, pkg/msg/Name
    publisher: str  #: node that publishes it
    subscribers: tuple[str, ...]
    rate: str  #: nominal rate
    units: str
    qos: str  #: 'stream' | 'batch' | 'sample' | 'commands' | 'clock' | 'diagnostics' | 'events' | 'scene'
    description: str
    frame: str = ''  #: header.frame_id ('' if the message has no header frame)


CLOCK = '/clock'
TRUE_POSE = '/msbs/plant/pose'
TRUE_TWIST = '/msbs/plant/twist'
PLANT_EVENTS = '/msbs/plant/events'
EXTERNAL_WRENCH = '/msbs/plant/external_wrench'
PLANT_READY = '/msbs/plant/ready'
PLANT_PAUSED = '/msbs/plant/paused'
PLANT_EPOCH = '/msbs/plant/epoch'
RESET_ACK = '/msbs/plant/epoch_ack'
EXPERIMENT_DONE = '/msbs/experiment/done'
MEASURED_POSE = '/msbs/sensor/pose'
SENSOR_NO_SAMPLE = '/msbs/sensor/no_sample'
SETPOINT = '/msbs/controller/setpoint'
CURRENT_COMMAND = '/msbs/controller/current_command'
WRENCH_DEMAND = '/msbs/controller/wrench_demand'
WRENCH_ESTIMATE = '/msbs/controller/wrench_estimate'
COIL_CURRENTS = '/msbs/amplifier/currents'
CURRENT_LIMIT = '/msbs/amplifier/current_limit'
DIAGNOSTICS = '/diagnostics'
SCENE = '/msbs/scene'
POSE_BATCH = '/msbs/plant/pose_batch'

#: suffix of a stream's sampled copy (its publisher publishes every n-th message there: see :func:`sampled`)
SAMPLED_SUFFIX = '/sampled'


def sampled(name: str) -> str:
    """The topic on which the publisher of stream ``name`` publishes a sample of it at display rate (the
    ``sample_rate`` parameter of the chain nodes), for viewers: the scene, the live view, a tool's plot."""
    return name + SAMPLED_SUFFIX


#: node names (the default __node names; the launcher and the params files use them)
PLANT = 'plant'
LASER_SENSOR = 'laser_sensor'
CONTROLLER = 'controller'
AMPLIFIER = 'amplifier'
EXPERIMENT_DRIVER = 'experiment_driver'
SCENE_NODE = 'scene'
RIG_NODE = 'rig'  #: the hardware interface's rig node (stands for plant, laser_sensor and amplifier)
NODE_NAMES = (PLANT, LASER_SENSOR, CONTROLLER, AMPLIFIER, EXPERIMENT_DRIVER)
#: every node of the per-period chain, whatever the topology (the rig node in place of plant, sensor, amplifier)
CHAIN_NODES = (PLANT, LASER_SENSOR, CONTROLLER, AMPLIFIER, RIG_NODE)

_PERIOD = 'control rate (1 kHz default), one per period'

TOPICS: tuple[Topic, ...] = (
    Topic(CLOCK, 'rosgraph_msgs/msg/Clock', PLANT, ('all (use_sim_time)',),
          'both modes: every `clock_every` periods (plant or rig node parameter, default 10)',
          's', 'clock', 'simulated time t_k; every node runs on it (use_sim_time) in both modes: paced by the chain '
          'in lockstep, by the wall clock in realtime'),
    Topic(TRUE_POSE, 'geometry_msgs/msg/PoseStamped', PLANT, (LASER_SENSOR,), _PERIOD,
          'm; unit quaternion (x, y, z, w)', 'stream',
          'ground truth: CoM position in the rig frame, attitude of the body frame w.r.t. the rig frame',
          RIG_FRAME),
    Topic(TRUE_TWIST, 'geometry_msgs/msg/TwistStamped', PLANT, ('any',), _PERIOD + ', while subscribed', 'm/s; rad/s',
          'stream', 'ground truth: CoM velocity and angular velocity, both expressed in the rig frame', RIG_FRAME),
    Topic(PLANT_EVENTS, 'diagnostic_msgs/msg/DiagnosticArray', PLANT, ('any',), 'on event',
          'event time s; contact point m', 'events',
          "touchdown on a wall or the floor: status name 'touchdown', message = surface, values surface, t, x, y, "
          "z; the model out of the rig file's operating range (once): status name 'lost', message = the DOF, "
          'value and limit, values dof, value, centre, limit (m, rad), t', RIG_FRAME),
    Topic(PLANT_READY, 'std_msgs/msg/String', PLANT, (EXPERIMENT_DRIVER,), 'once, at start', '-', 'events',
          'the plant found no other graph on the domain and waits for its driver: data = the launch\'s run id'),
    Topic(PLANT_PAUSED, 'std_msgs/msg/Bool', PLANT, ('every node',), 'on each pause and resume', '-', 'events',
          'the simulation is paused (data true) or runs: wall-clock watchdogs hold while paused'),
    Topic(PLANT_EPOCH, 'std_msgs/msg/UInt32', PLANT, ('every node that resets',), 'on each reset', '-', 'events',
          'the simulation\'s epoch: 0 at start, n after the n-th reset (simulated time back to 0); each node '
          'resets its component and acknowledges on the ack topic'),
    Topic(RESET_ACK, 'diagnostic_msgs/msg/KeyValue', 'every node that resets', (PLANT,), 'once per reset', '-',
          'events', 'a node has reset for an epoch: key = its fully qualified name, value = the epoch; the plant '
          'runs the new epoch once every such node acknowledged'),
    Topic(EXPERIMENT_DONE, 'std_msgs/msg/String', EXPERIMENT_DRIVER, ('peer_watch',), 'once, at the end', '-',
          'events', 'the experiment is over (result written): the other side of a partial launch ends cleanly; '
          'data = the driver\'s run id'),
    Topic(EXTERNAL_WRENCH, 'geometry_msgs/msg/WrenchStamped', EXPERIMENT_DRIVER, (PLANT,), 'on change (ahead)',
          'N; N m about the CoM', 'commands',
          'external (e.g. aerodynamic) wrench on the model, effective from header.stamp, rig-frame axes', RIG_FRAME),
    Topic(MEASURED_POSE, 'geometry_msgs/msg/PoseWithCovarianceStamped', LASER_SENSOR, (CONTROLLER,),
          'sensor rate (1 kHz default)', 'm; unit quaternion; covariance m^2, rad^2 (x, y, z, rot X, rot Y, rot Z)',
          'stream', 'laser-sensor pose of the model: noisy, quantised, delayed; covariance = diag(noise_std^2)',
          RIG_FRAME),
    Topic(SENSOR_NO_SAMPLE, 'std_msgs/msg/Header', LASER_SENSOR, (CONTROLLER,),
          'lockstep only: in periods without a due sample', 's', 'stream',
          'lockstep sync: "no sample in period t_k" so the controller steps with no new measurement', RIG_FRAME),
    Topic(SETPOINT, 'geometry_msgs/msg/PoseStamped', EXPERIMENT_DRIVER, (CONTROLLER,), 'on change (ahead)',
          'm; unit quaternion', 'commands', 'demanded pose of the model, effective from header.stamp', RIG_FRAME),
    Topic(CURRENT_COMMAND, 'sensor_msgs/msg/JointState', CONTROLLER, (AMPLIFIER,), _PERIOD,
          "effort = A (name = the rig file's coils, coil0..coil7 on the paper rig)", 'stream',
          'commanded coil currents (allocation of the PD wrench demand)'),
    Topic(WRENCH_DEMAND, 'geometry_msgs/msg/WrenchStamped', CONTROLLER, ('any',), _PERIOD + ', while subscribed',
          'N; N m about the CoM',
          'stream', 'magnetic wrench the six PD loops demand', RIG_FRAME),
    Topic(WRENCH_ESTIMATE, 'geometry_msgs/msg/WrenchStamped', CONTROLLER, ('any',), _PERIOD + ', while subscribed',
          'N; N m about the CoM', 'stream', 'estimated external wrench (Eq. 13): the rig as a balance', RIG_FRAME),
    Topic(COIL_CURRENTS, 'sensor_msgs/msg/JointState', AMPLIFIER, (PLANT,), _PERIOD,
          "effort = A (the rig file's coils, coil0..coil7 on the paper rig)", 'stream',
          'actual coil currents after delay, L/R lag and saturation; held over the period'),
    Topic(CURRENT_LIMIT, 'std_msgs/msg/Float64', AMPLIFIER, (CONTROLLER,), 'at start and on each change', 'A',
          'events', 'the amplifiers\' current limit per coil (rig file max_current, or the run-time parameter); '
          'the controller\'s allocation follows it'),
    Topic(SCENE, 'visualization_msgs/msg/MarkerArray', SCENE_NODE, ('any (RViz, Foxglove)',),
          '`display_rate` (scene parameter, default 30 Hz, wall clock)', 'm', 'scene',
          'the rig for a viewer: test section, coils (coloured by current), large magnets, the model at its true '
          'pose, the measured pose as a ghost, touchdowns; each message the whole scene', RIG_FRAME),
    Topic(POSE_BATCH, 'geometry_msgs/msg/PoseArray', PLANT, (EXPERIMENT_DRIVER, 'recorder (--record)'),
          '`batch_periods` (plant parameter, default 10) periods per message, at least every 20 ms of wall clock',
          'm; unit quaternion (x, y, z, w)', 'batch',
          'the true pose of consecutive periods for observers that need every period (the experiment driver\'s '
          'result, a --record bag\'s analysis): header.stamp = the stamp of poses[0], poses[i] that of t + i dt',
          RIG_FRAME),
    *(Topic(sampled(name), type_, pub, (f'{SCENE_NODE}, live view, recorder (--record), any viewer',),
            '`sample_rate` (chain node parameter, default 50 Hz of simulated time)', units, 'sample',
            f'every n-th message of {name}, for viewers: a reader here costs the 1 kHz chain nothing per period',
            frame)
      for name, type_, pub, units, frame in (
          (TRUE_POSE, 'geometry_msgs/msg/PoseStamped', PLANT, 'm; unit quaternion (x, y, z, w)', RIG_FRAME),
          (MEASURED_POSE, 'geometry_msgs/msg/PoseWithCovarianceStamped', LASER_SENSOR, 'm; unit quaternion',
           RIG_FRAME),
          (COIL_CURRENTS, 'sensor_msgs/msg/JointState', AMPLIFIER, 'effort = A', ''),
          (WRENCH_ESTIMATE, 'geometry_msgs/msg/WrenchStamped', CONTROLLER, 'N; N m about the CoM', RIG_FRAME))),
    Topic(DIAGNOSTICS, 'diagnostic_msgs/msg/DiagnosticArray', 'every node', ('any',), '1 Hz (wall clock)', '-',
          'diagnostics', "health: status name '<node>: <what>', level OK/WARN/ERROR/STALE, counters as values"),
)

TOPIC_BY_NAME = {t.name: t for t in TOPICS}

#: names that stay global in a namespaced graph, as ROS expects (the launcher moves /clock into a namespace it
#: starts: two simulated clocks cannot share one topic); /rosout is rclpy's own
GLOBAL_NAMES = (CLOCK, DIAGNOSTICS)


def absolute_namespace(namespace: str | None) -> str:
    """'rig2', '/rig2/' -> '/rig2'; '', '/' or None -> '' (the root graph): the prefix a namespaced graph's topics
    carry (``/rig2/msbs/plant/pose``)."""
    stripped = (namespace or '').strip('/')
    return '/' + stripped if stripped else ''


def relative(name: str) -> str:
    """The name a node creates for ``name``: relative to its namespace (``/msbs/plant/pose`` -> ``msbs/plant/pose``,
    so ``-r __ns:=/rig2`` moves it to ``/rig2/msbs/plant/pose``), except :data:`GLOBAL_NAMES` and names outside
    ``/msbs/``.  The names in this module are those of the root namespace, as bags and the interface table show."""
    return name[1:] if name.startswith('/msbs/') else name

#: simulation controls: services of the plant (std_srvs; the simulation_interfaces mapping is in nodes/README.md)
PAUSE = '/msbs/plant/pause'  #: std_srvs/srv/SetBool: data true pauses, false resumes
STEP = '/msbs/plant/step'  #: std_srvs/srv/Trigger: while paused, run the plant's ``step_periods`` periods
RESET = '/msbs/plant/reset'  #: std_srvs/srv/Trigger: back to t = 0 and the initial state, every node reset
SERVICES = (
    (PAUSE, 'std_srvs/srv/SetBool', 'data true: pause (lockstep: simulated time stops; realtime: the model is held '
     'where it is), false: resume where it stopped'),
    (STEP, 'std_srvs/srv/Trigger', 'while paused: run `step_periods` (plant parameter, settable) periods, then hold'),
    (RESET, 'std_srvs/srv/Trigger', 'back to the initial state at t = 0 (epoch + 1): plant, sensor (noise re-seeded), '
     'controller, amplifier and experiment driver reset; answers once every node acknowledged (`reset_timeout`, '
     'plant parameter); paused or running as before'),
)


def run_tag(run_id: str, epoch: int) -> str:
    """The currents' ``frame_id``: the launch's run id, and after the n-th reset ``<run id>#<n>``, so the plant
    never takes a current of another run or of an epoch before its reset."""
    return run_id if epoch == 0 else f'{run_id}#{epoch}'


def markdown_table() -> str:
    """The interface table for the README, as Markdown."""
    rows = ['| topic | type | publisher -> subscribers | rate | units | QoS | frame | meaning |',
            '|---|---|---|---|---|---|---|---|']
    for t in TOPICS:
        rows.append(f'| `{t.name}` | `{t.type}` | {t.publisher} -> {", ".join(t.subscribers)} | {t.rate} | '
                    f'{t.units} | {t.qos} | {t.frame or "-"} | {t.description} |')
    return '\n'.join(rows)


if __name__ == '__main__':
    print(markdown_table())


def message_class(msgtype: str) -> type:
    """The rclpy message class of ``pkg/msg/Name``; ``LookupError`` if that package is not installed."""
    parts = msgtype.split('/')
    if len(parts) != 3 or not all(parts):
        raise LookupError(f'{msgtype!r} is not a pkg/msg/Name type')
    import importlib

    try:
        return getattr(importlib.import_module(f'{parts[0]}.{parts[1]}'), parts[2])
    except (ImportError, AttributeError):
        raise LookupError(f'message type {msgtype} is not installed') from None
