"""The closed loop as numba-compiled functions: plant (linear or coil force model), sensor, six PD loops,
allocation, amplifiers and the touchdown rule, one control period after another, for one run or a batch of runs.

Every function repeats the operations of the Python reference (``components/``, ``control/``,
``sim/simulation.py``) in the same order on the same float64 values, so a run equals the reference bit for bit
where the operations allow it: the current-to-wrench product ``B @ i`` is numpy's ``dot`` here as there (the same
BLAS call), the explicit sums are written in the reference's order, and rounding is ``rint`` with the reference's
sign of zero.  The coil model is the exception: its elliptic integrals are the AGM's here and scipy's there, and
its sums run in another order, so it agrees to about 1e-14 of the wrench, not bit for bit.  Inputs are packed
by :mod:`msbs_core.kernel.pack` (the index constants below name the slots of the parameter vectors);
``docs/kernel.md`` has the packing and what is and is not compiled.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

#: ``plant_p`` slots: 1/m (1/kg), weight (N), h = dt / substeps (s), substeps, bounds given (0/1),
#: body length (m), body radius (m), diagonal inertia (0/1)
P_INV_M, P_WEIGHT, P_H, P_SUBSTEPS, P_BOUNDS, P_LENGTH, P_RADIUS, P_DIAGONAL = range(8)
#: ``lin_p`` slots: equilibrium position (m), conjugate equilibrium quaternion [x, y, z, w], identity (0/1)
L_EX, L_EY, L_EZ, L_CX, L_CY, L_CZ, L_CW, L_IDENTITY = range(8)
#: ``sens_p`` slots: rate (Hz), latency in samples, resolution (6,) m and rad
S_RATE, S_DELAY, S_RES = 0, 1, 2
#: ``ctl_p`` slots: derivative filter tau_d (s), allocation current limit (A), bias currents given (0/1),
#: law (0 the six PD loops, 1 LQG)
C_TAU_D, C_LIMIT, C_BIAS, C_LAW = range(4)
#: ``amp_p`` slots: lag factor a = exp(-dt / tau), current limit (A), transport delay (periods), voltage limit (0/1)
A_LAG, A_LIMIT, A_DELAY, A_VOLTAGE = range(4)
#: ``co_p`` slots: coil model on (0/1), exact at every stage (0/1; else once per period), coils among the sources,
#: the field's small-m branch threshold (``loop_force.FAST_SMALL_M``)
CO_ON, CO_EXACT, CO_COILS, CO_SMALL_M = range(4)
#: mu0 / (2 pi), T m / A (``loop_field.MU0_OVER_2PI``)
MU0_OVER_2PI = 2e-7
#: a touchdown is recorded as its period index + 1 (``ev_k``), surface axis * 2 + side (``ev_s``,
#: ``plant.SURFACES``) and the centre of mass x, y, z (m, ``ev_p``); as many as ``ev_k`` has rows


@njit(cache=True)
def rpy_from_quat(qx, qy, qz, qw):
    """``rotation.rpy_from_quat_s``: roll, pitch, yaw (rad) of a unit quaternion [x, y, z, w]."""
    roll = math.atan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
    sp = 2.0 * (qw * qy - qz * qx)
    if sp > 1.0:
        sp = 1.0
    elif -1.0 > sp:
        sp = -1.0
    pitch = math.asin(sp)
    yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    return roll, pitch, yaw


@njit(cache=True)
def quat_from_rpy(roll, pitch, yaw, out, at):
    """``rotation.quat_from_rpy_s`` written into ``out[at:at + 4]`` ([x, y, z, w])."""
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    out[at] = sr * cp * cy - cr * sp * sy
    out[at + 1] = cr * sp * cy + sr * cp * sy
    out[at + 2] = cr * cp * sy - sr * sp * cy
    out[at + 3] = cr * cp * cy + sr * sp * sy


@njit(cache=True)
def force_row(acc, stiff, j, dvec):
    """``c_j + sum_q K[j, q] d_q`` over the nonzero K[j, q] in column order (the generated code drops the zero
    entries; a row without any adds 0.0)."""
    terms = 0
    for q in range(6):
        kq = stiff[j, q]
        if kq != 0.0:
            acc = acc + kq * dvec[q]
            terms += 1
    return acc if terms else acc + 0.0


@njit(cache=True)
def derivative(s, c, inertia, inv_inertia, stiff, plant_p, lin_p, k, dvec):
    """The 13-state derivative of the generated RK4 code (``rk4_code._derivative`` with the linear model's
    ``inline_source``) into ``k`` (13,); ``s`` the stage state, ``c`` (6,) the period's constant wrench;
    ``dvec`` (>= 6,) scratch for the pose deviation."""
    px, py, pz, qx, qy, qz, qw = s[0], s[1], s[2], s[3], s[4], s[5], s[6]
    dvec[0] = px - lin_p[L_EX]
    dvec[1] = py - lin_p[L_EY]
    dvec[2] = pz - lin_p[L_EZ]
    if lin_p[L_IDENTITY] != 0.0:
        lx, ly, lz, lw = qx, qy, qz, qw
    else:
        ax, ay, az, aw = lin_p[L_CX], lin_p[L_CY], lin_p[L_CZ], lin_p[L_CW]
        lx = qw * ax + qx * aw + qy * az - qz * ay
        ly = qw * ay - qx * az + qy * aw + qz * ax
        lz = qw * az + qx * ay - qy * ax + qz * aw
        lw = qw * aw - qx * ax - qy * ay - qz * az
    if lw < 0.0:
        lx, ly, lz, lw = -lx, -ly, -lz, -lw
    ls = math.sqrt(lx * lx + ly * ly + lz * lz)
    lf = 2.0 / lw if ls < 1e-8 else 2.0 * math.atan2(ls, lw) / ls
    dvec[3], dvec[4], dvec[5] = lx * lf, ly * lf, lz * lf
    fx = force_row(c[0], stiff, 0, dvec)
    fy = force_row(c[1], stiff, 1, dvec)
    fz = force_row(c[2], stiff, 2, dvec)
    mx = force_row(c[3], stiff, 3, dvec)
    my = force_row(c[4], stiff, 4, dvec)
    mz = force_row(c[5], stiff, 5, dvec)
    body_derivative(s, fx, fy, fz, mx, my, mz, inertia, inv_inertia, plant_p, k)


@njit(cache=True)
def body_derivative(s, fx, fy, fz, mx, my, mz, inertia, inv_inertia, plant_p, k):
    """The rigid body's 13-state derivative (paper Eqs. 1-2, ``rk4_code._derivative`` after the force lines) into
    ``k`` from the stage state ``s`` and the stage's wrench (N, N m, rig frame, about the CoM)."""
    qx, qy, qz, qw = s[3], s[4], s[5], s[6]
    wx, wy, wz = s[10], s[11], s[12]
    tx = 2.0 * (qz * my - qy * mz)
    ty = 2.0 * (qx * mz - qz * mx)
    tz = 2.0 * (qy * mx - qx * my)
    bx = mx + qw * tx + (qz * ty - qy * tz)
    by = my + qw * ty + (qx * tz - qz * tx)
    bz = mz + qw * tz + (qy * tx - qx * ty)
    if plant_p[P_DIAGONAL] != 0.0:
        hx = inertia[0, 0] * wx
        hy = inertia[1, 1] * wy
        hz = inertia[2, 2] * wz
        rx = bx - (wy * hz - wz * hy)
        ry = by - (wz * hx - wx * hz)
        rz = bz - (wx * hy - wy * hx)
        dwx = inv_inertia[0, 0] * rx
        dwy = inv_inertia[1, 1] * ry
        dwz = inv_inertia[2, 2] * rz
    else:
        hx = inertia[0, 0] * wx + inertia[0, 1] * wy + inertia[0, 2] * wz
        hy = inertia[1, 0] * wx + inertia[1, 1] * wy + inertia[1, 2] * wz
        hz = inertia[2, 0] * wx + inertia[2, 1] * wy + inertia[2, 2] * wz
        rx = bx - (wy * hz - wz * hy)
        ry = by - (wz * hx - wx * hz)
        rz = bz - (wx * hy - wy * hx)
        dwx = inv_inertia[0, 0] * rx + inv_inertia[0, 1] * ry + inv_inertia[0, 2] * rz
        dwy = inv_inertia[1, 0] * rx + inv_inertia[1, 1] * ry + inv_inertia[1, 2] * rz
        dwz = inv_inertia[2, 0] * rx + inv_inertia[2, 1] * ry + inv_inertia[2, 2] * rz
    inv_m = plant_p[P_INV_M]
    k[0], k[1], k[2] = s[7], s[8], s[9]
    k[3] = 0.5 * (qw * wx + qy * wz - qz * wy)
    k[4] = 0.5 * (qw * wy - qx * wz + qz * wx)
    k[5] = 0.5 * (qw * wz + qx * wy - qy * wx)
    k[6] = (-0.5) * (qx * wx + qy * wy + qz * wz)
    k[7], k[8], k[9] = fx * inv_m, fy * inv_m, fz * inv_m
    k[10], k[11], k[12] = dwx, dwy, dwz


@njit(cache=True)
def rk4(x, c, inertia, inv_inertia, stiff, plant_p, lin_p, work):
    """``substeps`` classical RK4 steps of h (``plant_p``) on the 13-state x in place, the constant wrench c (6,)
    held (``rk4_code.rk4_source``: the same stage order and the quaternion renormalised after each step);
    ``work`` (>= 7, 13) scratch."""
    h = plant_p[P_H]
    hh = 0.5 * h
    h6 = h / 6.0
    k0, k1, k2, k3, s, dvec = work[0], work[1], work[2], work[3], work[4], work[6]
    for _ in range(int(plant_p[P_SUBSTEPS])):
        derivative(x, c, inertia, inv_inertia, stiff, plant_p, lin_p, k0, dvec)
        for n in range(13):
            s[n] = x[n] + hh * k0[n]
        derivative(s, c, inertia, inv_inertia, stiff, plant_p, lin_p, k1, dvec)
        for n in range(13):
            s[n] = x[n] + hh * k1[n]
        derivative(s, c, inertia, inv_inertia, stiff, plant_p, lin_p, k2, dvec)
        for n in range(13):
            s[n] = x[n] + h * k2[n]
        derivative(s, c, inertia, inv_inertia, stiff, plant_p, lin_p, k3, dvec)
        for n in range(13):
            x[n] = x[n] + h6 * (k0[n] + 2.0 * (k1[n] + k2[n]) + k3[n])
        norm = 1.0 / math.sqrt(x[3] * x[3] + x[4] * x[4] + x[5] * x[5] + x[6] * x[6])
        for n in range(3, 7):
            x[n] = x[n] * norm


# -- the coil model (``components.force_models.CoilForceModel`` with a ``rig.model.Rig``) ----------------------
def _e_series(n_terms: int) -> np.ndarray:
    """E(m) = pi/2 sum_n e_n m^n (Abramowitz and Stegun 17.3.12), highest power first, for Horner: e_n =
    -((2n-1)!! / (2n)!!)^2 / (2n - 1)."""
    c, ratio = [], 1.0
    for n in range(n_terms):
        if n:
            ratio *= (2 * n - 1) / (2 * n)
        c.append(0.5 * math.pi * -(ratio * ratio) / (2 * n - 1))
    return np.array(c[::-1])


#: E(m) below the field's small-m threshold (m < 0.05: the 14th term is below 1e-20 of E)
E_SERIES = _e_series(14)


@njit(cache=True, error_model='numpy')
def elliptic_ke(m, kc):
    """Complete elliptic integrals K(m) and E(m) of parameter m (= k^2), given also kc = sqrt(1 - m), by the
    arithmetic-geometric mean: K = pi / (2 AGM(1, kc)), E = K (1 - sum_n 2^(n-1) c_n^2) with c_0^2 = m (Abramowitz
    and Stegun 17.6).  Quadratic convergence: once c_n < 1e-8 a_n the next round leaves a within 3e-17."""
    a, b = 1.0, kc
    total = 0.5 * m
    power = 0.5
    for _ in range(40):
        c = 0.5 * (a - b)
        a, b = 0.5 * (a + b), math.sqrt(a * b)
        power = power * 2.0
        total = total + power * c * c
        if c <= 1e-8 * a:
            break
    k = 0.5 * math.pi / a
    return k, k * (1.0 - total)


@njit(cache=True, error_model='numpy')
def loop_field_at(rho, z, a, c0, small_m, j_coeffs):
    """``loop_field.components_flat`` at one point: (B_rho / rho in T/m, B_z in T) of a loop of radius a (m),
    c0 = mu0 I / (2 pi) (T m); below ``small_m`` the cancellation-free form with the J series (``j_coeffs``,
    highest power first) and E's series, else K and E by the AGM."""
    z2 = z * z
    am, ap = a - rho, a + rho
    alpha2 = am * am + z2
    beta2 = ap * ap + z2
    inv_b2 = 1.0 / beta2
    m = 4.0 * a * rho * inv_b2
    beta = math.sqrt(beta2)
    if m < small_m:
        j = j_coeffs[0]
        for n in range(1, j_coeffs.shape[0]):
            j = j * m + j_coeffs[n]
        e = E_SERIES[0]
        for n in range(1, E_SERIES.shape[0]):
            e = e * m + E_SERIES[n]
        common = c0 * 2.0 * (a * a) / (beta * alpha2)
        return common * 4.0 * z * j * inv_b2, common * (e - 4.0 * rho * rho * j * inv_b2)
    kk, e = elliptic_ke(m if m < 1.0 else 1.0, math.sqrt(alpha2 * inv_b2))
    s2 = rho * rho + z2
    inv_a2 = 1.0 / alpha2
    br_rho = c0 * z / (rho * rho * beta) * (-kk + ((a * a) + s2) * inv_a2 * e)
    bz = c0 / beta * (kk + (am * ap - z2) * inv_a2 * e)
    return br_rho, bz


@njit(cache=True)
def agm_rounds(kc):
    """Rounds of :func:`elliptic_ke` for the smallest kc of a set: enough for every larger one too."""
    a, b = 1.0, kc
    for n in range(40):
        c = 0.5 * (a - b)
        a, b = 0.5 * (a + b), math.sqrt(a * b)
        if c <= 1e-8 * a:
            return n + 1
    return 40


@njit(cache=True, error_model='numpy')
def source_fields(nodes, cx, cy, cz, nx, ny, nz, radius, small_m, j_coeffs, f):
    """The field of one source loop (centre c, axis n, body frame; ``radius`` m, one ampere-turn) at every
    quadrature node: f[0] = B_rho / rho (T/m), f[1] = g = B_z - (B_rho / rho) z (T), as ``WrenchEvaluator.matrix``
    takes them; ``f`` (>= 8, P) scratch.  The AGM runs over all nodes at once (vectorised, the rounds the
    worst node needs); a node below ``small_m`` is then redone with the series (:func:`loop_field_at`)."""
    n_nodes = nodes.shape[0]
    cn = cx * nx + cy * ny + cz * nz
    cc = cx * cx + cy * cy + cz * cz
    sr, g, zs, rhos, ms, ka, kb, tot = f[0], f[1], f[2], f[3], f[4], f[5], f[6], f[7]
    kc_min = 1.0
    for p in range(n_nodes):
        px, py, pz = nodes[p, 0], nodes[p, 1], nodes[p, 2]
        z = px * nx + py * ny + pz * nz - cn
        rho2 = (nodes[p, 3] - 2.0 * (px * cx + py * cy + pz * cz) + cc) - z * z
        rho = math.sqrt(rho2 if rho2 > 0.0 else 0.0)
        z2 = z * z
        alpha2 = (radius - rho) * (radius - rho) + z2
        beta2 = (radius + rho) * (radius + rho) + z2
        m = 4.0 * radius * rho / beta2
        kc = math.sqrt(alpha2 / beta2)
        zs[p], rhos[p], ms[p] = z, rho, (m if m < 1.0 else 1.0)
        ka[p], kb[p], tot[p] = 1.0, kc, 0.5 * ms[p]
        kc_min = kc if kc < kc_min else kc_min
    power = 0.5
    for _ in range(agm_rounds(kc_min)):
        power = power * 2.0
        for p in range(n_nodes):
            a, b = ka[p], kb[p]
            c = 0.5 * (a - b)
            ka[p] = 0.5 * (a + b)
            kb[p] = math.sqrt(a * b)
            tot[p] = tot[p] + power * c * c
    c0 = MU0_OVER_2PI
    a2 = radius * radius
    for p in range(n_nodes):
        z, rho = zs[p], rhos[p]
        kk = 0.5 * math.pi / ka[p]
        e = kk * (1.0 - tot[p])
        z2 = z * z
        am, ap = radius - rho, radius + rho
        alpha2 = am * am + z2
        beta = math.sqrt(ap * ap + z2)
        inv_a2 = 1.0 / alpha2
        br_rho = c0 * z / (rho * rho * beta) * (-kk + (a2 + (rho * rho + z2)) * inv_a2 * e)
        bz = c0 / beta * (kk + (am * ap - z2) * inv_a2 * e)
        sr[p], g[p] = br_rho, bz - br_rho * z
    for p in range(n_nodes):
        if ms[p] < small_m:
            br_rho, bz = loop_field_at(rhos[p], zs[p], radius, c0, small_m, j_coeffs)
            sr[p], g[p] = br_rho, bz - br_rho * zs[p]


@njit(cache=True, error_model='numpy')
def coil_wrench(x, currents, co_p, co_node, co_src, j_coeffs, out):
    """``Rig.wrench`` at the pose of state x (its quaternion as it is, as ``quat_to_matrix`` takes it) with the
    coil currents (n_coils,) A into ``out`` (6,): N and N m about the CoM, rig frame, magnets included.

    ``co_node`` (P, 28): the body's quadrature nodes, body frame (``WrenchEvaluator``): arm (3), |arm|^2, Op arm
    (6), Op (18); ``co_src`` (L, 8): each source loop's centre (3), axis (3), radius (m) and scale (ampere-turns
    per ampere, or the magnet's equivalent current); the first ``co_p[CO_COILS]`` sources are the coils."""
    qx, qy, qz, qw = x[3], x[4], x[5], x[6]
    r00, r01, r02 = 1.0 - 2.0 * (qy * qy + qz * qz), 2.0 * (qx * qy - qz * qw), 2.0 * (qx * qz + qy * qw)
    r10, r11, r12 = 2.0 * (qx * qy + qz * qw), 1.0 - 2.0 * (qx * qx + qz * qz), 2.0 * (qy * qz - qx * qw)
    r20, r21, r22 = 2.0 * (qx * qz - qy * qw), 2.0 * (qy * qz + qx * qw), 1.0 - 2.0 * (qx * qx + qy * qy)
    n_coils = int(co_p[CO_COILS])
    small_m = co_p[CO_SMALL_M]
    coils = np.zeros(6)
    magnets = np.zeros(6)
    acc = np.empty(42)
    f = np.empty((8, co_node.shape[0]))
    for l in range(co_src.shape[0]):
        # the source seen from the body frame: c = R^T (centre - t), n = R^T axis
        dx, dy, dz = co_src[l, 0] - x[0], co_src[l, 1] - x[1], co_src[l, 2] - x[2]
        cx = dx * r00 + dy * r10 + dz * r20
        cy = dx * r01 + dy * r11 + dz * r21
        cz = dx * r02 + dy * r12 + dz * r22
        ax, ay, az = co_src[l, 3], co_src[l, 4], co_src[l, 5]
        nx = ax * r00 + ay * r10 + az * r20
        ny = ax * r01 + ay * r11 + az * r21
        nz = ax * r02 + ay * r12 + az * r22
        source_fields(co_node, cx, cy, cz, nx, ny, nz, co_src[l, 6], small_m, j_coeffs, f)
        for q in range(42):
            acc[q] = 0.0
        for p in range(co_node.shape[0]):
            sr, g = f[0, p], f[1, p]
            for q in range(6):
                acc[q] += sr * co_node[p, 4 + q]
            for q in range(18):
                op = co_node[p, 10 + q]
                acc[6 + q] += g * op
                acc[24 + q] += sr * op
        scale = co_src[l, 7] * (currents[l] if l < n_coils else 1.0)
        target = coils if l < n_coils else magnets
        for half in range(2):  # force, then moment: body-frame w, rotated to the rig frame
            b = 3 * half
            row = 6 + 3 * b
            w0 = (acc[b] + (acc[row] * nx + acc[row + 1] * ny + acc[row + 2] * nz)
                  - (acc[18 + row] * cx + acc[18 + row + 1] * cy + acc[18 + row + 2] * cz))
            row += 3
            w1 = (acc[b + 1] + (acc[row] * nx + acc[row + 1] * ny + acc[row + 2] * nz)
                  - (acc[18 + row] * cx + acc[18 + row + 1] * cy + acc[18 + row + 2] * cz))
            row += 3
            w2 = (acc[b + 2] + (acc[row] * nx + acc[row + 1] * ny + acc[row + 2] * nz)
                  - (acc[18 + row] * cx + acc[18 + row + 1] * cy + acc[18 + row + 2] * cz))
            target[b] += scale * (r00 * w0 + r01 * w1 + r02 * w2)
            target[b + 1] += scale * (r10 * w0 + r11 * w1 + r12 * w2)
            target[b + 2] += scale * (r20 * w0 + r21 * w1 + r22 * w2)
    for i in range(6):
        out[i] = coils[i] + magnets[i]


@njit(cache=True)
def coil_derivative(s, c, currents, inertia, inv_inertia, stiff, plant_p, co_p, co_node, co_src, j_coeffs,
                    anchor, k, dvec):
    """The 13-state derivative with the coil model's stage wrench (``CoilForceModel.prepare``) plus the period's
    constant wrench c: exact at every stage (``co_p[CO_EXACT]``) or, by default, exact at the period's first
    stage (``anchor``: its state (13) and wrench (6), anchor[19] = 0 until set) and carried through the other
    stages with the stiffness K."""
    w = dvec[6:12]
    if co_p[CO_EXACT] != 0.0:
        coil_wrench(s, currents, co_p, co_node, co_src, j_coeffs, w)
    elif anchor[19] == 0.0:
        coil_wrench(s, currents, co_p, co_node, co_src, j_coeffs, w)
        anchor[:13] = s
        anchor[13:19] = w
        anchor[19] = 1.0
    else:
        bx, by, bz, bw = anchor[3], anchor[4], anchor[5], anchor[6]
        qx, qy, qz, qw = s[3], s[4], s[5], s[6]
        # the small rotation from the anchor attitude, rig axes: the vector part of q * conj(q0), doubled
        rx = 2.0 * (bw * qx - qw * bx - (qy * bz - qz * by))
        ry = 2.0 * (bw * qy - qw * by - (qz * bx - qx * bz))
        rz = 2.0 * (bw * qz - qw * bz - (qx * by - qy * bx))
        if bw * qw + bx * qx + by * qy + bz * qz < 0.0:
            rx, ry, rz = -rx, -ry, -rz
        d = dvec[:6]
        d[0], d[1], d[2] = s[0] - anchor[0], s[1] - anchor[1], s[2] - anchor[2]
        d[3], d[4], d[5] = rx, ry, rz
        kd = np.dot(stiff, d)
        for j in range(6):
            w[j] = anchor[13 + j] + kd[j]
    body_derivative(s, w[0] + c[0], w[1] + c[1], w[2] + c[2], w[3] + c[3], w[4] + c[4], w[5] + c[5], inertia,
                    inv_inertia, plant_p, k)


@njit(cache=True)
def rk4_coil(x, c, currents, inertia, inv_inertia, stiff, plant_p, co_p, co_node, co_src, j_coeffs, work):
    """:func:`rk4` with the coil model's stage wrench (:func:`coil_derivative`); ``work`` (9, 20) scratch."""
    h = plant_p[P_H]
    hh = 0.5 * h
    h6 = h / 6.0
    k0, k1, k2, k3, s, dvec, anchor = work[0, :13], work[1, :13], work[2, :13], work[3, :13], work[4, :13], \
        work[6, :12], work[8]
    anchor[19] = 0.0
    for _ in range(int(plant_p[P_SUBSTEPS])):
        for stage in range(4):
            kn = k0 if stage == 0 else (k1 if stage == 1 else (k2 if stage == 2 else k3))
            coil_derivative(x if stage == 0 else s, c, currents, inertia, inv_inertia, stiff, plant_p, co_p, co_node,
                            co_src, j_coeffs, anchor, kn, dvec)
            if stage < 3:
                f = hh if stage < 2 else h
                for n in range(13):
                    s[n] = x[n] + f * kn[n]
        for n in range(13):
            x[n] = x[n] + h6 * (k0[n] + 2.0 * (k1[n] + k2[n]) + k3[n])
        norm = 1.0 / math.sqrt(x[3] * x[3] + x[4] * x[4] + x[5] * x[5] + x[6] * x[6])
        for n in range(3, 7):
            x[n] = x[n] * norm

@njit(cache=True)
def touchdown(x, contact, bounds, clear_box, plant_p, k, ev_k, ev_s, ev_p, n_ev):
    """``Plant.check_bounds`` on x in place: returns (surfaces in contact as a bit mask, events recorded); a new
    contact is recorded as period k, surface index, position (rows ``n_ev``.. of ``ev_*``)."""
    if contact == 0:
        if (clear_box[0] < x[0] < clear_box[1] and clear_box[2] < x[1] < clear_box[3]
                and clear_box[4] < x[2] < clear_box[5]):
            return contact, n_ev
    qx, qy, qz, qw = x[3], x[4], x[5], x[6]
    axis = (1.0 - 2.0 * (qy * qy + qz * qz), 2.0 * (qx * qy + qz * qw), 2.0 * (qx * qz - qy * qw))
    length, radius = plant_p[P_LENGTH], plant_p[P_RADIUS]
    now = 0
    touched = False
    for j in range(3):
        a = abs(axis[j])
        rest = 1.0 - a * a
        extent = 0.5 * length * a + radius * math.sqrt(rest if rest > 0.0 else 0.0)
        lo, hi = bounds[j, 0], bounds[j, 1]
        pj = x[j]
        crossed = (pj - extent <= lo, pj + extent >= hi)
        limits = (lo + extent, hi - extent)
        for side in range(2):
            if not crossed[side]:
                continue
            bit = 1 << (2 * j + side)
            now |= bit
            touched = True
            x[j] = limits[side]
            if (side == 0 and x[7 + j] < 0.0) or (side == 1 and x[7 + j] > 0.0):
                x[7 + j] = 0.0
            if not contact & bit and n_ev < ev_k.shape[0]:
                ev_k[n_ev] = k
                ev_s[n_ev] = 2 * j + side
                ev_p[n_ev, 0], ev_p[n_ev, 1], ev_p[n_ev, 2] = x[0], x[1], x[2]
                n_ev += 1
    if touched:
        x[10] = 0.0
        x[11] = 0.0
        x[12] = 0.0
    return now, n_ev


@njit(cache=True)
def plant_period(x, currents, ext, w0, gain, inertia, inv_inertia, stiff, plant_p, lin_p, co_p, co_node, co_src,
                 j_coeffs, work):
    """One control period of the plant (``Plant.step``): x (13,) in place from the coil currents (n_coils,) A
    and the external wrench ext (6,) held, with the linear model or (``co_p[CO_ON]``) the coil model;
    ``work`` (9, 20) scratch."""
    if co_p[CO_ON] != 0.0:
        c = work[5]
        for j in range(6):  # the coil model's constant part is zero: the period's constants are ext - weight
            c[j] = 0.0 + ext[j]
        c[2] = c[2] - plant_p[P_WEIGHT]
        rk4_coil(x, c, currents, inertia, inv_inertia, stiff, plant_p, co_p, co_node, co_src, j_coeffs, work)
        return
    bi = work[7, :6]
    np.dot(gain, currents, bi)  # numpy's B @ i: the same BLAS call
    c = work[5]
    for j in range(6):
        c[j] = (w0[j] + bi[j]) + ext[j]
    c[2] = c[2] - plant_p[P_WEIGHT]
    rk4(x, c, inertia, inv_inertia, stiff, plant_p, lin_p, work)


@njit(cache=True)
def closed_loop(x0, plant_p, inertia, inv_inertia, bounds, clear_box, w0, gain, stiff, lin_p,
                noise, sens_p, kp, kd, inertia6, ctl_eq, pinv, bias, ctl_p, sp_t, sp_r, sp_ff, r0, ff0,
                ext_t, ext_w, amp_p, vc, vreach, lq_A, lq_B, lq_C, lq_Kf, lq_F, lq_Sr, lq_Sw, lq_dist, sp_dr, dr0,
                co_p, co_node, co_src, j_coeffs, dt, stop, P, Y, R, W, E, U, I, X, S, ev_k, ev_s, ev_p):
    """One run of ``P.shape[0]`` control periods (``Simulation.run``: sensor, control law, amplifier, plant),
    recording into P, Y, R, W, E, X (K, 6), U, I (K, n_coils), S (K,); returns (periods run, events).

    Parameter vectors as the ``*_p`` slots above; ``noise`` (>= K, 6) the sensor's noise stream (m, rad);
    setpoints ``sp_t`` (Ns,) s with pose6 ``sp_r`` and feed-forward ``sp_ff`` (Ns, 6), in queue order;
    external wrenches ``ext_t`` (Ne,) s, ``ext_w`` (Ne, 6); ``stop`` ends the run at the first touchdown.
    The LQG law (``ctl_p[C_LAW]`` 1): its matrices ``lq_*`` (``LQGDesign`` A, B, C, Kf, F and the stationary
    selectors S_r, S_w), the disturbance states' indices ``lq_dist`` (6,), each setpoint's offset from the
    equilibrium ``sp_dr`` (Ns, 6) and the first ``dr0`` (6,); the PD law ignores them.  The coil model
    (``co_p[CO_ON]`` 1, :func:`coil_wrench`): ``co_*`` and the field's J series ``j_coeffs``; w0, gain and lin_p
    are then unused (gain (6, n_coils) zeros) and ``stiff`` is the rig's K, for the stages and Eq. 13 alike.
    """
    n_periods = P.shape[0]
    nc = gain.shape[1]
    x = x0.copy()
    # sensor
    rate, delay = sens_p[S_RATE], int(sens_p[S_DELAY])
    taken = np.empty((n_periods, 7))
    n_taken = 0
    out = taken[0]
    # controller
    r = r0.copy()
    ff = ff0.copy()
    sp_next = 0
    tau_d, alloc_limit, biased = ctl_p[C_TAU_D], ctl_p[C_LIMIT], ctl_p[C_BIAS] != 0.0
    lqg = ctl_p[C_LAW] != 0.0
    dr = dr0.copy()
    est_s = np.zeros(lq_A.shape[0])
    u_prev = np.zeros(6)
    d_hat = np.zeros(6)
    started = False
    y = np.empty(6)
    y_last = np.empty(6)
    have_last = False
    d = np.zeros(6)
    acc = np.zeros(6)
    t_last = 0.0
    w = np.empty(6)
    cmd = np.empty(nc)
    # amplifier
    a, amp_limit, amp_delay = amp_p[A_LAG], amp_p[A_LIMIT], int(amp_p[A_DELAY])
    b = 1.0 - a
    line = np.zeros((amp_delay + 1, nc))
    head = 0
    cur = np.zeros(nc)
    # plant
    ext = np.zeros(6)
    ext_next = 0
    contact = 0
    n_ev = 0
    used = n_periods
    work = np.empty((9, 20))
    for k in range(n_periods):
        t = k * dt
        roll, pitch, yaw = rpy_from_quat(x[3], x[4], x[5], x[6])
        P[k, 0], P[k, 1], P[k, 2], P[k, 3], P[k, 4], P[k, 5] = x[0], x[1], x[2], roll, pitch, yaw
        pose = P[k]
        # -- sensor (LaserSensor.sample_tuple): a reading due at t, returned `delay` samples later
        sampled = not (t + 1e-9 < n_taken / rate)
        if sampled:
            for j in range(6):
                v = pose[j] + noise[n_taken, j]
                res = sens_p[S_RES + j]
                y[j] = v if res == 0.0 else (np.rint(v / res) + 0.0) * res
            taken[n_taken, 0], taken[n_taken, 1], taken[n_taken, 2] = y[0], y[1], y[2]
            quat_from_rpy(y[3], y[4], y[5], taken[n_taken], 3)
            out = taken[n_taken - delay if n_taken >= delay else 0]
            n_taken += 1
        # -- control law (PDController.step_tuple or LQGController.step_tuple): setpoints due at t
        if sp_next < sp_t.shape[0] and not sp_t[sp_next] > t + 1e-9:
            while sp_next < sp_t.shape[0] and sp_t[sp_next] <= t + 1e-9:
                sp_next += 1
            r[:] = sp_r[sp_next - 1]
            ff[:] = sp_ff[sp_next - 1]
            dr[:] = sp_dr[sp_next - 1]
        if sampled:
            y[0], y[1], y[2] = out[0], out[1], out[2]
            y[3], y[4], y[5] = rpy_from_quat(out[3], out[4], out[5], out[6])
            Y[k] = y
        else:
            for j in range(6):
                Y[k, j] = np.nan
        if lqg:
            # predict (not before the first period), correct with the new sample, the stationary target, the law
            if started:
                st = np.dot(lq_A, est_s) + np.dot(lq_B, u_prev)
            else:
                st = est_s.copy()
                started = True
            if sampled:
                innov = (y - ctl_eq) - np.dot(lq_C, st)
                st = st + np.dot(lq_Kf, innov)
            for j in range(6):
                d_hat[j] = st[lq_dist[j]]
            w_ss = ff - d_hat
            target = np.dot(lq_Sr, dr) + np.dot(lq_Sw, w_ss)
            w[:] = w_ss - np.dot(lq_F, st - target)
            est_s = st
        else:
            if sampled:
                if not have_last:
                    for j in range(6):
                        d[j] = 0.0
                        acc[j] = 0.0
                else:
                    h = t - t_last
                    g = 1.0 / (tau_d + h)
                    inv_h = 1.0 / h
                    for j in range(6):
                        dj = (tau_d * d[j] + (y[j] - y_last[j])) * g
                        acc[j] = (dj - d[j]) * inv_h
                        d[j] = dj
                y_last[:] = y
                have_last = True
                t_last = t
            else:
                if have_last:
                    y[:] = y_last
                else:
                    y[:] = ctl_eq
                for j in range(6):
                    acc[j] = 0.0
            for j in range(6):
                w[j] = kp[j] * (r[j] - y[j]) - kd[j] * d[j] + ff[j]
        # allocation (Allocator.allocate_list): minimum norm, scaled at the current limit
        for c_ in range(nc):
            cmd[c_] = (pinv[c_, 0] * w[0] + pinv[c_, 1] * w[1] + pinv[c_, 2] * w[2] + pinv[c_, 3] * w[3]
                       + pinv[c_, 4] * w[4] + pinv[c_, 5] * w[5])
        scale = 1.0
        if biased:
            for c_ in range(nc):
                bb, v = bias[c_], cmd[c_]
                if v > 0.0 and bb + v > alloc_limit:
                    q = (alloc_limit - bb) / v
                    q = q if q > 0.0 else 0.0
                    scale = q if q < scale else scale
                elif v < 0.0 and bb + v < -alloc_limit:
                    q = (alloc_limit + bb) / -v
                    q = q if q > 0.0 else 0.0
                    scale = q if q < scale else scale
            saturated = scale < 1.0
            for c_ in range(nc):
                cmd[c_] = bias[c_] + scale * cmd[c_]
        else:
            hi, lo = cmd[0], cmd[0]
            for c_ in range(1, nc):
                if cmd[c_] > hi:
                    hi = cmd[c_]
                if cmd[c_] < lo:
                    lo = cmd[c_]
            peak = -lo if -lo > hi else hi
            saturated = peak > alloc_limit
            if saturated:
                scale = alloc_limit / peak
                for c_ in range(nc):
                    cmd[c_] = cmd[c_] * scale
        if lqg:
            u_prev = w * scale  # what the coils will really produce
            E[k] = d_hat
        else:
            # Eq. 13 estimate (eq13_estimate)
            for j in range(6):
                kdy = 0.0
                for q in range(6):
                    if stiff[j, q] != 0.0:
                        kdy = kdy + stiff[j, q] * (y[q] - ctl_eq[q])
                E[k, j] = inertia6[j] * acc[j] - kdy - scale * w[j]
        R[k] = r
        W[k] = w
        U[k] = cmd
        S[k] = saturated
        # -- amplifier (Amplifier.step_list): transport delay, clip, first-order lag, supply-voltage reach
        line[(head + amp_delay) % (amp_delay + 1)] = cmd
        u = line[head]
        head = (head + 1) % (amp_delay + 1)
        for c_ in range(nc):
            uu = u[c_]
            clipped = amp_limit if uu > amp_limit else (-amp_limit if uu < -amp_limit else uu)
            want = a * cur[c_] + b * clipped
            if amp_p[A_VOLTAGE] != 0.0:
                kept = vc[c_] * cur[c_]
                low = kept - vreach[c_]
                want = low if low > want else want
                high = kept + vreach[c_]
                want = high if high < want else want
            I[k, c_] = want
        cur[:] = I[k]
        # -- plant (Plant.step): commands due at t, RK4 over the period, touchdown rule at t + dt
        if ext_next < ext_t.shape[0] and not ext_t[ext_next] > t + 1e-9:
            while ext_next < ext_t.shape[0] and ext_t[ext_next] <= t + 1e-9:
                ext_next += 1
            ext[:] = ext_w[ext_next - 1]
        plant_period(x, cur, ext, w0, gain, inertia, inv_inertia, stiff, plant_p, lin_p, co_p, co_node, co_src,
                     j_coeffs, work)
        X[k] = ext
        if plant_p[P_BOUNDS] != 0.0:
            before = n_ev
            contact, n_ev = touchdown(x, contact, bounds, clear_box, plant_p, k + 1, ev_k, ev_s, ev_p, n_ev)
            if stop and n_ev > before:
                used = k + 1
                break
    return used, n_ev


@njit(cache=True, parallel=True)
def closed_loop_batch(x0, plant_p, inertia, inv_inertia, bounds, clear_box, w0, gain, stiff, lin_p,
                      noise, sens_p, kp, kd, inertia6, ctl_eq, pinv, bias, ctl_p, sp_t, sp_r, sp_ff, r0, ff0,
                      ext_t, ext_w, amp_p, vc, vreach, lq_A, lq_B, lq_C, lq_Kf, lq_F, lq_Sr, lq_Sw, lq_dist, sp_dr,
                      dr0, co_p, co_node, co_src, j_coeffs, dt, stop, P, Y, R, W, E, U, I, X, S, ev_k, ev_s, ev_p,
                      used, n_ev):
    """:func:`closed_loop` for N runs at once (seeds or designs), every argument with a leading axis N (the
    parameter vectors too, so each run may be another design); ``used`` and ``n_ev`` (N,) receive the counts.
    Runs are independent and spread over the CPUs (``numba.prange``)."""
    for n in prange(x0.shape[0]):
        used[n], n_ev[n] = closed_loop(
            x0[n], plant_p[n], inertia[n], inv_inertia[n], bounds[n], clear_box[n], w0[n], gain[n], stiff[n],
            lin_p[n], noise[n], sens_p[n], kp[n], kd[n], inertia6[n], ctl_eq[n], pinv[n], bias[n], ctl_p[n],
            sp_t[n], sp_r[n], sp_ff[n], r0[n], ff0[n], ext_t[n], ext_w[n], amp_p[n], vc[n], vreach[n], lq_A[n],
            lq_B[n], lq_C[n], lq_Kf[n], lq_F[n], lq_Sr[n], lq_Sw[n], lq_dist[n], sp_dr[n], dr0[n], co_p[n],
            co_node[n], co_src[n], j_coeffs[n], dt, stop,
            P[n], Y[n], R[n], W[n], E[n], U[n], I[n], X[n], S[n], ev_k[n], ev_s[n], ev_p[n])
