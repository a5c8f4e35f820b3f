"""The simulated experimenter's per-physics-step work as one compiled kernel
(`Experimenter(fast=True)`): the effort update, the path point, both hands' spring-damper
wrench with the grip blend and clip, the ground-truth record and J^T of the wrench into
`qfrc_applied`.

It repeats the reference's arithmetic (experimenter.py, effort.py, and the MuJoCo functions
they call: mj_objectVelocity, mj_applyFT, mju_mat2Quat, mju_quat2Vel, mju_axisAngle2Quat,
mju_quat2Mat) operation for operation, so float64 results are equal bit for bit. Two of the
reference's operations are not plain arithmetic: numpy's small matrix products, which OpenBLAS
evaluates as chains of fused multiply-adds (`_fma` here, in the same order), and `math.dist`,
CPython's compensated `vector_norm` (`_dist`, of the running CPython's version). MuJoCo's own
functions are plain C without fused operations; numba fuses none without fast math.
"""

from __future__ import annotations

import math
import sys

import numpy as np
from numba import njit, types
from numba.extending import intrinsic

_OLD_NORM = sys.version_info < (3, 12)  # CPython 3.12 changed math.dist's algorithm
_T27 = 134217729.0  # Veltkamp's splitting constant, 2**27 + 1
_MINVAL = 1e-15  # MuJoCo's mjMINVAL
_inline = njit(inline="always")

# the ground-truth record, in `SIGNALS` column order (what `Experimenter.values()` returns)
FORCE, TORQUE, ANCHOR, HAND, SATURATED, GRIP, MODE, STIFFNESS = 0, 6, 12, 18, 24, 26, 27, 28
RECORD = 30  # its length
# rows of the (4, 2, 3) per-hand state besides the record
VELOCITY, TARGET, TARGET_VELOCITY, TARGET_SPIN = 0, 1, 2, 3
# the scalars: effort time, ring index, lag per hand [m], mean hand force [N]
EFFORT_TIME, RING, LAG, MEAN_FORCE = 0, 1, 2, 4


@intrinsic
def _fma(typingctx, a, b, c):
    """a * b + c rounded once (what OpenBLAS's small products use)."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        return builder.fma(*args)

    return sig, codegen


@_inline
def _product3(a, b, out, transposed):
    """out = a @ b (3 x 3), or a @ b.T, as OpenBLAS rounds it (an fma chain per element)."""
    for r in range(3):
        for c in range(3):
            if transposed:
                acc = a[r, 0] * b[c, 0]
                acc = _fma(a[r, 1], b[c, 1], acc)
                out[r, c] = _fma(a[r, 2], b[c, 2], acc)
            else:
                acc = a[r, 0] * b[0, c]
                acc = _fma(a[r, 1], b[1, c], acc)
                out[r, c] = _fma(a[r, 2], b[2, c], acc)


@_inline
def _norm3(x0, x1, x2):
    return math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)


@_inline
def _dist(p, q):
    """math.dist(p, q) of two 3-vectors, as CPython computes it."""
    d0, d1, d2 = abs(p[0] - q[0]), abs(p[1] - q[1]), abs(p[2] - q[2])
    top = max(d0, max(d1, d2))
    if math.isinf(top) or top == 0.0:
        return top
    if math.isnan(d0) or math.isnan(d1) or math.isnan(d2):
        return math.nan
    _, e = math.frexp(top)
    scale = math.ldexp(1.0, -e)
    csum, frac1, frac2, frac3 = 1.0, 0.0, 0.0, 0.0
    for x in (d0 * scale, d1 * scale, d2 * scale):
        if _OLD_NORM:
            t = x * _T27
            hi = t - (t - x)
            lo = x - hi
            x = hi * hi
            old = csum
            csum += x
            frac1 += (old - csum) + x
            x = 2.0 * hi * lo
            old = csum
            csum += x
            frac2 += (old - csum) + x
            frac3 += lo * lo
        else:
            z = x * x
            zz = _fma(x, x, -z)
            s = csum + z
            frac1 += zz
            frac2 += (csum - s) + z
            csum = s
    if _OLD_NORM:
        h = math.sqrt(csum - 1.0 + (frac1 + frac2 + frac3))
        t = h * _T27
        hi = t - (t - h)
        lo = h - hi
        x = -hi * hi
        old = csum
        csum += x
        frac1 += (old - csum) + x
        x = -2.0 * hi * lo
        old = csum
        csum += x
        frac2 += (old - csum) + x
        x = -lo * lo
        old = csum
        csum += x
        frac3 += (old - csum) + x
        x = csum - 1.0 + (frac1 + frac2 + frac3)
        return (h + x / (2.0 * h)) / scale
    h = math.sqrt(csum - 1.0 + (frac1 + frac2))
    z = -h * h
    zz = _fma(-h, h, -z)
    s = csum + z
    frac1 += zz
    frac2 += (csum - s) + z
    csum = s
    x = csum - 1.0 + (frac1 + frac2)
    h += x / (2.0 * h)
    return h / scale


@_inline
def rotation_vector(m, out):
    """`rotations.rotation_vector` of a 3 x 3 rotation matrix into `out` (3,)."""
    q = np.empty(4)
    if m[0, 0] + m[1, 1] + m[2, 2] > 0:  # mju_mat2Quat
        q[0] = 0.5 * math.sqrt(1 + m[0, 0] + m[1, 1] + m[2, 2])
        q[1] = 0.25 * (m[2, 1] - m[1, 2]) / q[0]
        q[2] = 0.25 * (m[0, 2] - m[2, 0]) / q[0]
        q[3] = 0.25 * (m[1, 0] - m[0, 1]) / q[0]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        q[1] = 0.5 * math.sqrt(1 + m[0, 0] - m[1, 1] - m[2, 2])
        q[0] = 0.25 * (m[2, 1] - m[1, 2]) / q[1]
        q[2] = 0.25 * (m[0, 1] + m[1, 0]) / q[1]
        q[3] = 0.25 * (m[0, 2] + m[2, 0]) / q[1]
    elif m[1, 1] > m[2, 2]:
        q[2] = 0.5 * math.sqrt(1 - m[0, 0] + m[1, 1] - m[2, 2])
        q[0] = 0.25 * (m[0, 2] - m[2, 0]) / q[2]
        q[1] = 0.25 * (m[0, 1] + m[1, 0]) / q[2]
        q[3] = 0.25 * (m[1, 2] + m[2, 1]) / q[2]
    else:
        q[3] = 0.5 * math.sqrt(1 - m[0, 0] - m[1, 1] + m[2, 2])
        q[0] = 0.25 * (m[1, 0] - m[0, 1]) / q[3]
        q[1] = 0.25 * (m[0, 2] + m[2, 0]) / q[3]
        q[2] = 0.25 * (m[1, 2] + m[2, 1]) / q[3]
    norm = math.sqrt((q[0] * q[0] + q[1] * q[1]) + (q[2] * q[2] + q[3] * q[3]))  # mju_normalize4
    if norm < _MINVAL:
        q[0], q[1], q[2], q[3] = 1.0, 0.0, 0.0, 0.0
    elif abs(norm - 1) > _MINVAL:
        inverse = 1 / norm
        for j in range(4):
            q[j] *= inverse
    a0, a1, a2 = q[1], q[2], q[3]  # mju_quat2Vel with dt = 1
    sin_half = _norm3(a0, a1, a2)
    if sin_half < _MINVAL:
        a0, a1, a2 = 1.0, 0.0, 0.0
    else:
        inverse = 1 / sin_half
        a0, a1, a2 = a0 * inverse, a1 * inverse, a2 * inverse
    speed = 2 * math.atan2(sin_half, q[0])
    if speed > math.pi:
        speed -= 2 * math.pi
    out[0], out[1], out[2] = a0 * speed, a1 * speed, a2 * speed


@_inline
def rotation_matrix(v0, v1, v2, out):
    """`rotations.rotation_matrix` of the rotation vector (v0, v1, v2) into `out` (3, 3)."""
    angle = _norm3(v0, v1, v2)
    if angle > 0:
        x, y, z = v0 / angle, v1 / angle, v2 / angle
    else:
        x, y, z = 1.0, 0.0, 0.0
    if angle == 0:  # mju_axisAngle2Quat
        q0, q1, q2, q3 = 1.0, 0.0, 0.0, 0.0
    else:
        s = math.sin(angle * 0.5)
        q0, q1, q2, q3 = math.cos(angle * 0.5), x * s, y * s, z * s
    if q0 == 1 and q1 == 0 and q2 == 0 and q3 == 0:  # mju_quat2Mat
        for r in range(3):
            for c in range(3):
                out[r, c] = 1.0 if r == c else 0.0
        return
    q00, q01, q02, q03 = q0 * q0, q0 * q1, q0 * q2, q0 * q3
    q11, q12, q13, q22, q23, q33 = q1 * q1, q1 * q2, q1 * q3, q2 * q2, q2 * q3, q3 * q3
    out[0, 0] = (q00 - q22) + (q11 - q33)  # the association of MuJoCo 4.2's mju_quat2Mat
    out[1, 1] = (q00 + q22) - (q11 + q33)
    out[2, 2] = (q00 - q22) + (q33 - q11)
    out[0, 1] = 2 * (q12 - q03)
    out[0, 2] = 2 * (q13 + q02)
    out[1, 0] = 2 * (q12 + q03)
    out[1, 2] = 2 * (q23 - q01)
    out[2, 0] = 2 * (q13 - q02)
    out[2, 1] = 2 * (q23 + q01)


@_inline
def _advance_effort(stiffness, relaxed, ring, filters, power, scalars, velocity, effort):
    """`Cocontraction.advance` with the lags in `scalars[LAG:]` and the hands' velocities."""
    b0, b1, b2, a0, a1, smooth = effort[0], effort[1], effort[2], effort[3], effort[4], effort[5]
    rate, relax, shaking_relax, share = effort[6], effort[7], effort[8], effort[9]
    floor, ratio, dt = effort[10], effort[11], effort[12]
    k = int(scalars[RING]) + 1
    k = 0 if k == ring.shape[0] else k
    scalars[RING] = k
    for i in range(2):
        delayed = ring[k, i]
        ring[k, i] = scalars[LAG + i]
        high_power = 0.0
        total = 0.0
        for j in range(3):
            v = velocity[i, j]
            x0, x1, y0, y1 = filters[0, i, j], filters[1, i, j], filters[2, i, j], filters[3, i, j]
            high = b0 * v + b1 * x0 + b2 * x1 - a0 * y0 - a1 * y1
            filters[1, i, j], filters[0, i, j] = x0, v
            filters[3, i, j], filters[2, i, j] = y0, high
            if j == 0:
                high_power, total = high * high, v * v
            else:
                high_power, total = high_power + high * high, total + v * v
        power[i, 0] += smooth * (high_power - power[i, 0])
        power[i, 1] += smooth * (total - power[i, 1])
        shaking = (power[i, 0] > share * power[i, 1]) and (power[i, 0] > floor)
        grow = rate * delayed - (shaking_relax if shaking else relax) * (stiffness[i] - relaxed[i])
        value = stiffness[i] + dt * grow
        stiffness[i] = min(max(value, relaxed[i]), ratio * relaxed[i])


@_inline
def _path_point(t, start, period, coefficients, samples, target, target_velocity):
    """`CartesianPath.at(t)` into target, target_velocity (2, 3)."""
    u = (t - start) / period
    last = samples.shape[0] - 1
    if u <= 0.0 or u >= last:
        n = 0 if u <= 0.0 else last
        for h in range(2):
            for j in range(3):
                target[h, j] = samples[n, h, j]
                target_velocity[h, j] = 0.0
        return
    k = min(int(u), last - 1)
    s = u - k
    p1, p2, p3 = s, s * s, s * s * s
    d2, d3 = 2.0 * s, 3.0 * s * s
    c = coefficients[k]
    for h in range(2):
        for j in range(3):
            col = 3 * h + j
            acc = 1.0 * c[0, col]
            acc = _fma(p1, c[1, col], acc)
            acc = _fma(p2, c[2, col], acc)
            target[h, j] = _fma(p3, c[3, col], acc)
            acc = 0.0 * c[0, col]
            acc = _fma(1.0, c[1, col], acc)
            acc = _fma(d2, c[2, col], acc)
            target_velocity[h, j] = _fma(d3, c[3, col], acc) / period


@_inline
def _path_turn(t, start, period, orientations, turns, frames, spin):
    """`CartesianPath.turn_at(t)` into frames (2, 3, 3), spin (2, 3)."""
    u = (t - start) / period
    last = orientations.shape[0] - 1
    if u <= 0.0 or u >= last:
        n = 0 if u <= 0.0 else last
        frames[:] = orientations[n]
        spin[:] = 0.0
        return
    k = min(int(u), last - 1)
    f = u - k
    turn = np.empty((3, 3))
    for h in range(2):
        rotation_matrix(f * turns[k, h, 0], f * turns[k, h, 1], f * turns[k, h, 2], turn)
        _product3(turn, orientations[k, h], frames[h], False)
        for j in range(3):
            spin[h, j] = turns[k, h, j] / period


@_inline
def _clip(v, limit):
    """`reference_grip.clip_norm` in place; whether it clipped."""
    norm = _norm3(v[0], v[1], v[2])
    if norm > limit:
        scale = limit / norm
        for j in range(3):
            v[j] *= scale
        return True
    return False


@njit(cache=True, nogil=True)
def grip_step(
    t,
    w,
    mode,
    begin,
    qfrc,
    turning,
    start,
    period,
    cvel,
    site_xpos,
    cdof,
    subtree_com,
    site_xmat,
    ids,
    gains,
    record,
    saturated,
    state,
    frames,
    scalars,
    coefficients,
    samples,
    orientations,
    turns,
    stiffness,
    relaxed,
    ring,
    filters,
    power,
    effort,
):
    """One physics step of both hands at sim time t with grip weight w and mode code `mode`
    (`begin`: the first call of this step; `turning`: the path has orientations), adding
    the hands' J^T wrench to `qfrc`. Returns 1 when a wrench was applied, 0 when none, -1
    when it was not finite (nothing applied). `effort` empty: a constant impedance."""
    forces = record[FORCE:TORQUE].reshape(2, 3)
    torques = record[TORQUE:ANCHOR].reshape(2, 3)
    anchors = record[ANCHOR:HAND].reshape(2, 3)
    hands = record[HAND:SATURATED].reshape(2, 3)
    velocities = state[VELOCITY]
    targets, target_velocities = state[TARGET], state[TARGET_VELOCITY]
    target_spins = state[TARGET_SPIN]
    has_effort = effort.shape[0] > 0
    if begin:
        if has_effort and t != scalars[EFFORT_TIME]:
            if not math.isnan(scalars[EFFORT_TIME]):
                _advance_effort(
                    stiffness, relaxed, ring, filters, power, scalars, velocities, effort
                )
                record[STIFFNESS], record[STIFFNESS + 1] = stiffness[0], stiffness[1]
            scalars[EFFORT_TIME] = t
            scalars[LAG], scalars[LAG + 1] = 0.0, 0.0
        if w != 0.0:
            _path_point(t, start, period, coefficients, samples, targets, target_velocities)
            if turning:
                _path_turn(t, start, period, orientations, turns, frames, target_spins)
    record[GRIP], record[MODE] = w, mode
    relative = np.empty((3, 3))
    turn = np.empty(3)
    for i in range(2):
        site, body, root = ids[i, 0], ids[i, 1], ids[i, 2]
        x = site_xpos[site]
        # mj_objectVelocity, world orientation: the body's com-based velocity moved to the site
        c = subtree_com[root]
        d0, d1, d2 = x[0] - c[0], x[1] - c[1], x[2] - c[2]
        w0, w1, w2 = cvel[body, 0], cvel[body, 1], cvel[body, 2]
        velocities[i, 0] = cvel[body, 3] - (d1 * w2 - d2 * w1)
        velocities[i, 1] = cvel[body, 4] - (d2 * w0 - d0 * w2)
        velocities[i, 2] = cvel[body, 5] - (d0 * w1 - d1 * w0)
        for j in range(3):
            hands[i, j] = x[j]
        if w == 0.0:
            for j in range(3):
                forces[i, j] = 0.0
                torques[i, j] = 0.0
                anchors[i, j] = x[j]
            saturated[i] = False
            record[SATURATED + i] = 0.0
            continue
        k, d, force_limit, kr, dr, torque_limit = gains[i]
        scale = 1.0
        if has_effort:
            scale = stiffness[i] / relaxed[i] if relaxed[i] > 0 else 1.0
            scalars[LAG + i] = w * _dist(targets[i], x)
        ws = w * scale
        for j in range(3):  # Eq. HandCoupling
            spring = k * (targets[i, j] - x[j])
            forces[i, j] = ws * (spring + d * (target_velocities[i, j] - velocities[i, j]))
            anchors[i, j] = x[j] + w * (targets[i, j] - x[j])
        saturated[i] = _clip(forces[i], force_limit)
        record[SATURATED + i] = 1.0 if saturated[i] else 0.0
        if turning:  # Eq. HandCoupling, rotational
            _product3(frames[i], site_xmat[site].reshape(3, 3), relative, True)
            rotation_vector(relative, turn)
            for j in range(3):
                torques[i, j] = ws * (kr * turn[j] + dr * (target_spins[i, j] - cvel[body, j]))
            _clip(torques[i], torque_limit)
        else:
            for j in range(3):
                torques[i, j] = 0.0
    n0 = _norm3(forces[0, 0], forces[0, 1], forces[0, 2])
    scalars[MEAN_FORCE] = (n0 + _norm3(forces[1, 0], forces[1, 1], forces[1, 2])) / 2.0
    if w == 0.0:
        return 0
    for i in range(2):
        for j in range(3):
            if not (math.isfinite(forces[i, j]) and math.isfinite(torques[i, j])):
                return -1
    for i in range(2):  # mj_applyFT: qfrc += J^T force, then += J^T torque, at the site
        x, root = site_xpos[ids[i, 0]], ids[i, 2]
        c = subtree_com[root]
        o0, o1, o2 = x[0] - c[0], x[1] - c[1], x[2] - c[2]
        f, tq = forces[i], torques[i]
        for n in range(ids[i, 3]):
            dof = ids[i, 4 + n]
            r0, r1, r2 = cdof[dof, 0], cdof[dof, 1], cdof[dof, 2]
            p0 = cdof[dof, 3] + (r1 * o2 - r2 * o1)
            p1 = cdof[dof, 4] + (r2 * o0 - r0 * o2)
            p2 = cdof[dof, 5] + (r0 * o1 - r1 * o0)
            qfrc[dof] += _skip_zero_dot(p0, p1, p2, f)
        for n in range(ids[i, 3]):
            dof = ids[i, 4 + n]
            qfrc[dof] += _skip_zero_dot(cdof[dof, 0], cdof[dof, 1], cdof[dof, 2], tq)
    return 1


@_inline
def _skip_zero_dot(a0, a1, a2, v):
    """One element of mju_mulMatTVec: rows whose factor is zero are skipped."""
    acc = 0.0
    if v[0] != 0.0:
        acc += a0 * v[0]
    if v[1] != 0.0:
        acc += a1 * v[1]
    if v[2] != 0.0:
        acc += a2 * v[2]
    return acc
