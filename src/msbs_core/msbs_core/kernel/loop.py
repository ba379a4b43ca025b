"""The closed loop as numba-compiled functions: plant (linear force model), sensor, six PD loops, allocation,
amplifiers and the touchdown rule, one control period after another, for one run or a batch of runs.

Every function repeats the operations of the Python reference (``components/``, ``control/``,
``sim/simulation.py``) in the same order on the same float64 values, so a run equals the reference bit for bit
where the operations allow it: the current-to-wrench product ``B @ i`` is numpy's ``dot`` here as there (the same
BLAS call), the explicit sums are written in the reference's order, and rounding is ``rint`` with the reference's
sign of zero.  Inputs are packed by :mod:`msbs_core.kernel.pack` (the index constants below name the slots of
the parameter vectors); ``docs/kernel.md`` has the packing and what is and is not compiled.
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
    wx, wy, wz = s[10], s[11], s[12]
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
def plant_period(x, currents, ext, w0, gain, inertia, inv_inertia, stiff, plant_p, lin_p, work):
    """One control period of the plant (``Plant.step`` with the linear model): x (13,) in place from the coil
    currents (n_coils,) A and the external wrench ext (6,) held; ``work`` (8, 13) scratch."""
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
                dt, stop, P, Y, R, W, E, U, I, X, S, ev_k, ev_s, ev_p):
    """One run of ``P.shape[0]`` control periods (``Simulation.run``: sensor, control law, amplifier, plant),
    recording into P, Y, R, W, E, X (K, 6), U, I (K, n_coils), S (K,); returns (periods run, events).

    Parameter vectors as the ``*_p`` slots above; ``noise`` (>= K, 6) the sensor's noise stream (m, rad);
    setpoints ``sp_t`` (Ns,) s with pose6 ``sp_r`` and feed-forward ``sp_ff`` (Ns, 6), in queue order;
    external wrenches ``ext_t`` (Ne,) s, ``ext_w`` (Ne, 6); ``stop`` ends the run at the first touchdown.
    The LQG law (``ctl_p[C_LAW]`` 1): its matrices ``lq_*`` (``LQGDesign`` A, B, C, Kf, F and the stationary
    selectors S_r, S_w), the disturbance states' indices ``lq_dist`` (6,), each setpoint's offset from the
    equilibrium ``sp_dr`` (Ns, 6) and the first ``dr0`` (6,); the PD law ignores them.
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
    work = np.empty((8, 13))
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
        plant_period(x, cur, ext, w0, gain, inertia, inv_inertia, stiff, plant_p, lin_p, work)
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
                      dr0, dt, stop, P, Y, R, W, E, U, I, X, S, ev_k, ev_s, ev_p, used, n_ev):
    """:func:`closed_loop` for N runs at once (seeds or designs), every argument with a leading axis N (the
    parameter vectors too, so each run may be another design); ``used`` and ``n_ev`` (N,) receive the counts.
    Runs are independent and spread over the CPUs (``numba.prange``)."""
    for n in prange(x0.shape[0]):
        used[n], n_ev[n] = closed_loop(
            x0[n], plant_p[n], inertia[n], inv_inertia[n], bounds[n], clear_box[n], w0[n], gain[n], stiff[n],
            lin_p[n], noise[n], sens_p[n], kp[n], kd[n], inertia6[n], ctl_eq[n], pinv[n], bias[n], ctl_p[n],
            sp_t[n], sp_r[n], sp_ff[n], r0[n], ff0[n], ext_t[n], ext_w[n], amp_p[n], vc[n], vreach[n], lq_A[n],
            lq_B[n], lq_C[n], lq_Kf[n], lq_F[n], lq_Sr[n], lq_Sw[n], lq_dist[n], sp_dr[n], dr0[n], dt, stop,
            P[n], Y[n], R[n], W[n], E[n], U[n], I[n], X[n], S[n], ev_k[n], ev_s[n], ev_p[n])
