"""The plant's compiled per-period step (``loop.rk4``) behind :class:`~msbs_core.components.plant.Plant`:
the graph's plant node and the in-process loop integrate with the same compiled code."""
from __future__ import annotations

import numpy as np

from msbs_core.kernel import compiled
from msbs_core.physics.loop_field import J_COEFFS
from msbs_core.physics.loop_force import FAST_SMALL_M


def plant_arrays(mass: float, weight: float, inertia: np.ndarray, substeps: int, bounds: np.ndarray | None,
                 body_length: float, body_radius: float, dt: float) -> dict:
    """The plant's slots of the kernel (``loop.P_*``) and its inertia (3, 3) kg m^2 and inverse."""
    inertia = np.ascontiguousarray(inertia, dtype=float)
    diagonal = not np.any(inertia - np.diag(np.diag(inertia)))
    return {'plant_p': np.array([1.0 / mass, weight, dt / substeps, substeps, bounds is not None, body_length,
                                 body_radius, diagonal], dtype=float),
            'inertia': inertia, 'inv_inertia': np.ascontiguousarray(np.linalg.inv(inertia))}


def compiles_coil_model(force_model) -> bool:
    """Whether ``force_model`` is the coil model of a rig the compiled loop can take (``Rig.kernel_tables``)."""
    return hasattr(force_model, 'stiffness') and hasattr(getattr(force_model, 'rig', None), 'kernel_tables')


def coil_arrays(force_model) -> dict:
    """The coil model's inputs (``loop.coil_wrench``, ``loop.rk4_coil``): ``co_p`` (``loop.CO_*``; its stages as
    they are set now), the node and source tables, the J series, and the model's K."""
    node, src = force_model.rig.kernel_tables()
    return {'stiff': np.ascontiguousarray(force_model.stiffness, dtype=float), 'co_node': node, 'co_src': src,
            'co_p': np.array([1.0, force_model.stages == 'exact', force_model.rig.n_coils, FAST_SMALL_M]),
            'j_coeffs': np.array(J_COEFFS, dtype=float)}


def linear_arrays(force_model) -> dict:
    """The linear force model's arrays: W0 (6,), B (6, n_coils), K (6, 6) and the equilibrium slots (``loop.L_*``)."""
    cq = np.asarray(force_model.equilibrium_conjugate, dtype=float)
    identity = abs(cq[3]) == 1.0 and cq[0] == cq[1] == cq[2] == 0.0
    return {'w0': np.array(force_model.offset, dtype=float),
            'gain': np.ascontiguousarray(force_model.B, dtype=float),
            'stiff': np.ascontiguousarray(force_model.K, dtype=float),
            'lin_p': np.array([*force_model.equilibrium[:3], *cq, identity], dtype=float)}


class CompiledStep:
    """``step(x (13,), dt (s), c (6,), currents) -> x``: the RK4 of one control period with the period's constant
    wrench c (the plant's ``period_constants``) held, compiled; the linear model: the same operations as the
    plant's generated code; the coil model (``currents`` (n_coils,) A): ``loop.rk4_coil``, the closed loop's.

    Args:
        plant: a :class:`~msbs_core.components.plant.Plant` with the linear force model or a compiled coil model
            (:func:`compiles_coil_model`).
        warm_up: load (or compile) the compiled code now, not at the first period (a realtime node's first
            period must not wait for it).
    """

    def __init__(self, plant, warm_up: bool = True) -> None:
        self.loop = compiled.loop_module()
        self.substeps = plant.substeps
        a = plant_arrays(plant.mass, plant.weight, plant.inertia, plant.substeps, plant.bounds, plant.body_length,
                         plant.body_radius, 1.0)
        self.plant_p, self.inertia, self.inv_inertia = a['plant_p'], a['inertia'], a['inv_inertia']
        self.force_model = plant.force_model
        self.coil = None if hasattr(plant.force_model, 'inline_source') else coil_arrays(plant.force_model)
        lin = self.coil or linear_arrays(plant.force_model)
        self.stiff, self.lin_p = lin['stiff'], lin.get('lin_p')
        self.work = np.empty((9, 20))
        self.h_slot = self.loop.P_H
        if warm_up:
            n = 0 if self.coil is None else int(self.coil['co_p'][self.loop.CO_COILS])
            self((0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0), 1e-3, (0.0,) * 6, (0.0,) * n)

    def __call__(self, x: tuple[float, ...], dt: float, c, currents=()) -> tuple[float, ...]:
        self.plant_p[self.h_slot] = dt / self.substeps
        s = np.array(x, dtype=float)
        if self.coil is None:
            compiled.announce('rk4')
            self.loop.rk4(s, np.array(c, dtype=float), self.inertia, self.inv_inertia, self.stiff, self.plant_p,
                          self.lin_p, self.work)
        else:
            compiled.announce('rk4_coil')
            co = self.coil
            co['co_p'][self.loop.CO_EXACT] = self.force_model.stages == 'exact'
            self.loop.rk4_coil(s, np.array(c, dtype=float), np.array(currents, dtype=float), self.inertia,
                               self.inv_inertia, self.stiff, self.plant_p, co['co_p'], co['co_node'], co['co_src'],
                               co['j_coeffs'], self.work)
        return tuple(s.tolist())
