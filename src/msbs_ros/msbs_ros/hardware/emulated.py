"""The emulated rig behind the hardware lifecycle: amplifier + plant + laser sensor of ``msbs_core.sim``.

The very components the in-process :class:`~msbs_core.sim.simulation.Simulation` builds (same configuration,
same seed), stepped in the core's order: ``read(t_k)`` samples the sensor on the plant's pose at t_k;
``write(t_k, u_k)`` steps the amplifier with u_k and integrates the plant over one period with the resulting
currents.  So the lockstep rig node reproduces the in-process run, and the device emulator (which runs this same
class behind UDP) behaves exactly like it.
"""
from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from msbs_core.components import rotation

from msbs_ros.hardware.interface import CallbackReturn, Reading, RigInterface


class EmulatedRig(RigInterface):
    hardware_id = 'msbs_emulated_rig'
    modes = ('realtime', 'lockstep')

    def __init__(self) -> None:
        self.sim = None
        self._events: list = []
        self._held: list[float] = []
        self.active = False

    def on_configure(self, config: dict[str, Any]) -> CallbackReturn:
        """``config``: {'seed': int, 'initial_pose': (6,) or None, 'run_config': RunConfig or None (the shipped one),
        'simulation': a prebuilt Simulation or None, 'start_with_bias': bool}.  ``start_with_bias``: a rig of coils
        alone starts with its bias currents flowing, so the model floats at its start pose until the loop closes
        (a free-running device; lockstep keeps the in-process start at zero current)."""
        from msbs_core.sim.simulation import Simulation

        self.sim = config.get('simulation') or Simulation(config.get('run_config'), seed=int(config.get('seed', 0)))
        pose = config.get('initial_pose')
        if pose is not None:
            import numpy as np
            self.sim.plant.reset(np.array(pose, dtype=float), t=float(config.get('t0', 0.0)))
        self.n_coils = self.sim.amplifier.n_coils  # the run configuration's rig
        if config.get('start_with_bias') and self.sim.spec.bias is not None:
            self.sim.amplifier.reset(self.sim.spec.bias.tolist())
        return CallbackReturn.SUCCESS

    def on_activate(self) -> CallbackReturn:
        # command = state: hold what the amplifiers deliver now
        self._held = [float(v) for v in self.sim.amplifier.currents]
        self.active = True
        return CallbackReturn.SUCCESS

    @property
    def dt(self) -> float:
        return self.sim.dt

    @property
    def t(self) -> float:
        return self.sim.plant.t

    def read(self, t: float) -> Reading:
        sim = self.sim
        s = sim.plant.state
        pose = sim.plant.pose_tuple()
        y = sim.sensor.sample_tuple(t, pose)
        omega_rig = rotation.quat_to_matrix(s.quaternion) @ s.angular_velocity
        events, self._events = self._events, []
        return Reading(t, y, tuple(sim.amplifier.currents.tolist()), (*s.position.tolist(), *s.quaternion.tolist()),
                       (*s.velocity.tolist(), *omega_rig.tolist()), events)

    def write(self, t: float, commands: Sequence[float]) -> None:
        self._held = list(commands)
        i = self.sim.amplifier.step_list(list(commands))
        for ev in self.sim.plant.step(self.sim.dt, i):
            self._events.append((ev.surface, float(ev.t), tuple(float(v) for v in ev.position)))

    def on_deactivate(self) -> CallbackReturn:
        self.active = False
        self.sim.amplifier.reset()  # zero currents, empty delay line
        return CallbackReturn.SUCCESS

    def set_external_wrench(self, wrench: Sequence[float], t_eff: float) -> None:
        import numpy as np
        self.sim.plant.set_external_wrench(np.asarray(wrench, dtype=float), t_eff)

    def currents(self) -> list[float]:
        return self.sim.amplifier.currents.tolist()
