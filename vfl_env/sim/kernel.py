"""The per-step hot path of every env kind, written once as scalar math over a struct-of-arrays state.

:class:`vfl_env.sim.World` owns the arrays (B envs x N followers, preallocated) and calls
:func:`step` and :func:`reset` here; both are compiled by numba (:mod:`vfl_env.sim.jit`) or run as
plain Python.  The formulas are those of the vectorised numpy modules, which stay the reference
(the tests check this kernel against them): leader maneuvers (:mod:`~vfl_env.sim.maneuvers`),
exact unicycle arcs (:func:`~vfl_env.sim.kinematics.unicycle_step`), the camera (eq. 1 and its
inverse, :mod:`~vfl_env.sim.camera`), sensing with noise and dropout (:mod:`~vfl_env.sim.sensing`),
counter-based random numbers (:mod:`~vfl_env.sim.noise`) and the relative state of eq. 19.

State arrays (``b`` env, ``i`` follower, robot ``k = i + 1``, robot 0 the leader): ``poses (B, N+1, 3)``,
``heading (B, N+1, 2)`` (cos and sin of each pose's heading), ``velocity (B, N+1, 2)`` (held over the
last step), ``steps (B,)``, ``params (B, P)`` (maneuver), ``keys (B,)`` uint64 (noise key of the
episode), ``raw (B, N, 2, 2)`` (measured raw image of both markers), ``seen (B, N)``, ``alive (B, N)``,
``cmd (B, 2)`` (the leader's command at the current time). Outputs: ``truth (B, N, T_SIZE)`` (ground
truth, columns ``T_*``), ``reason (B, N)`` (:class:`~vfl_env.sim.end_reason.EndReason` codes) and ``obs
(B, N, D)``. Static inputs: ``topo (2, N)`` (parents, -1 the leader; topological order), ``slots (N, 2)``
and ``static`` (the ``C_*`` config entries, then the maneuver constants from ``M_BASE`` on).

Noise stream: at step ``k`` (0 at reset) follower ``i`` uses counters ``c = (k N + i) 4 + m``:
``m = 0, 1`` one hash each, whose two 32-bit halves give the two uniforms of one Box-Muller pair,
i.e. the (u, v) pixel noise of marker ``m``; ``m = 2`` one hash whose halves decide the dropout
of the two markers (never at reset).

The reality gap (``docs/model.md``): its constants are ``static[C_LAT:C_FOCAL + 1]``, its state
``gap (B, N, G_SIZE)`` (actuator state, true camera) and ``ring (B, N, L + J + 1, R_SIZE)`` (the
latency's frames); its draws use counters from ``D_STEP`` on the noise key (slip, jitter) and from
``D_EPISODE`` on the episode key (the true cameras), apart from every counter above.  :func:`step`
is compiled without any of it (every option off), :func:`step_gap` with it; both inline ``_step``.

(Over ~400 lines: the fused step and reset and the scalar helpers they inline (each naming its numpy
oracle) are one numba unit and one job.)
"""

from __future__ import annotations

import math

import numpy as np

from vfl_env.sim.jit import jit, jit_helper, jit_parallel, prange
from vfl_env.sim.noise import ZIGGURAT

# ---------------------------------------------------------------- layout of the arrays
C_DT, C_DELTA, C_BASELINE, C_ZETA, C_XI, C_NOISE, C_DROPOUT = 0, 1, 2, 3, 4, 5, 6
C_RMIN, C_RMAX, C_VMAX, C_WMAX, C_ESCALE, C_EFFORT, C_LIMIT = 7, 8, 9, 10, 11, 12, 13
C_SX, C_SY, C_STH = 14, 15, 16  # start_spread
#: the reality gap (all 0 when off): latency L and jitter J (steps), the actuator lag's
#: e^(-dt / tau) and 1 - e^(-dt / tau) of v and w, the slew limits a_max dt, the slip stds, the
#: calibration half-width, and the nominal focal length
C_LAT, C_JIT, C_LAG_V, C_LAG_W, C_GAIN_V, C_GAIN_W = 17, 18, 19, 20, 21, 22
C_ACC_V, C_ACC_W, C_SLIP_V, C_SLIP_W, C_CALIB, C_FOCAL = 23, 24, 25, 26, 27, 28
#: the entries that are not 0 when an option is on (the gains are 1 and the focal length > 0 when off)
C_GAP = (C_LAT, C_JIT, C_LAG_V, C_LAG_W, C_ACC_V, C_ACC_W, C_SLIP_V, C_SLIP_W, C_CALIB)
M_BASE = 32  # maneuver constants start here
RESYNC = 64  # every RESYNC-th step recomputes the headings' (cos, sin) with libm (see ``arc``)
T_PARENT, T_POSE, T_PVEL, T_APPLIED, T_REL, T_ERROR, T_REWARD, T_SIZE = 0, 3, 6, 8, 10, 13, 14, 15
#: columns of ``gap (B, N, G_SIZE)``: the actuator state (v, w) (applied before slip) and the true
#: camera (xi, zeta, delta, marker baseline, focal_px, focal_px / nominal focal_px)
G_ACT, G_TRUE, G_SIZE = 0, 2, 8
#: ``ring (B, N, L + J + 1, R_SIZE)`` float32, slot ``k % (L + J + 1)`` for frame ``k``: the camera part
#: of the observation made from it (up to 4 entries), and in ``R_JITTER`` its extra delay ``j_k``
R_JITTER, R_SIZE = 4, 5
#: counters of the reality gap's draws, above every counter of the existing streams: per step on the
#: noise key, ``D_STEP + (k N + i) 4 + m`` (m = 0, 1 the slip of v, w; m = 2 the latency jitter);
#: per episode on the episode key, ``D_EPISODE + 8 r + d`` (robot r, 0 the leader; d = 0..3 its
#: camera's xi, zeta, delta, focal_px; d = 4 its markers' baseline)
D_STEP = 1 << 62
D_EPISODE = 1 << 62
_ZIG_W, _ZIG_K, _ZIG_F, _ZIG_R = ZIGGURAT  # numba freezes these global arrays into the code
_ZIG_INV_R = 1.0 / _ZIG_R

#: maneuver kind codes evaluated here; -1: any other maneuver, evaluated in Python (``cmd`` given)
K_PYTHON, K_PAPER, K_STRAIGHT, K_CIRCLE, K_WEAVE, K_FIGURE_EIGHT, K_STOP_AND_GO, K_RANDOM = range(-1, 7)
#: sensing codes
S_POSE, S_POSITION, S_PANORAMIC = 0, 1, 2
#: end reasons (the values of EndReason)
R_NONE, R_COLLISION, R_LOST_SIGHT, R_PARENT_LOST, R_TIME_LIMIT = 0, 1, 2, 3, 4

_MASK = 0xFFFFFFFFFFFFFFFF
_GOLDEN = 0x9E3779B97F4A7C15
_M1 = 0xBF58476D1CE4E5B9
_M2 = 0x94D049BB133111EB
_LOW32 = 0xFFFFFFFF
_TWO_PI = 2.0 * math.pi


# ------------------------------------------------------------------- random numbers
@jit_helper
def mix(x):
    """splitmix64's finaliser of a uint64 (the masks keep plain Python in 64 bits)."""
    x = (x + _GOLDEN) & _MASK
    x = ((x ^ (x >> 30)) * _M1) & _MASK
    x = ((x ^ (x >> 27)) * _M2) & _MASK
    return x ^ (x >> 31)


@jit_helper
def hash64(key, counter):
    """The uint64 hash of a uint64 ``key`` and an integer ``counter`` >= 0 (as :mod:`noise`)."""
    return mix(key ^ mix(np.uint64(counter)))


@jit_helper
def uniform53(h):
    """A uniform in (0, 1) from the top 53 bits of hash ``h``."""
    return ((h >> 11) + 0.5) * (1.0 / 9007199254740992.0)


@jit_helper
def uniform_pair(h):
    """Two uniforms in (0, 1) from the two 32-bit halves of hash ``h``."""
    return ((h >> 32) + 0.5) * (1.0 / 4294967296.0), ((h & _LOW32) + 0.5) * (1.0 / 4294967296.0)


@jit_helper
def normal_pair(h):
    """Two independent standard normals from one hash (both Box-Muller outputs)."""
    u1, u2 = uniform_pair(h)
    r = math.sqrt(-2.0 * math.log(u1))
    return r * math.cos(_TWO_PI * u2), r * math.sin(_TWO_PI * u2)


@jit_helper
def normal(h):
    """A standard normal from hash ``h`` by the ziggurat (:func:`vfl_env.sim.noise.normal`, the
    reference): about 99 % of draws return from the first test, with no libm call."""
    while True:
        idx = h & 0xFF
        rest = h >> 8
        rabs = (rest >> 1) & 0x000FFFFFFFFFFFFF
        x = np.int64(rabs) * _ZIG_W[idx]  # exact: 52 bits (a signed conversion is one instruction)
        if rest & 1:
            x = -x
        if rabs < _ZIG_K[idx]:
            return x
        if idx == 0:  # the tail beyond r
            while True:
                h = mix(h)
                xx = -_ZIG_INV_R * math.log1p(-uniform53(h))
                h = mix(h)
                yy = -math.log1p(-uniform53(h))
                if yy + yy > xx * xx:
                    return -(_ZIG_R + xx) if (rabs >> 8) & 1 else _ZIG_R + xx
        h = mix(h)
        if (_ZIG_F[idx - 1] - _ZIG_F[idx]) * uniform53(h) + _ZIG_F[idx] < math.exp(-0.5 * x * x):
            return x
        h = mix(h)


# ---------------------------------------------------------------------- small math
@jit_helper
def wrap(a):
    """Angle to [-pi, pi), as :func:`~vfl_env.sim.kinematics.wrap_angle` (an angle already in
    range is returned as it is, where the oracle's ``(a + pi) % 2 pi - pi`` may change its last bit).

    Kept apart from ``wrap_angle``, the one numpy form: this scalar form runs per robot and step in
    compiled code (a branch and no ``%`` for the usual in-range angle, no array made), and its
    in-range short cut is part of the kernel's results, bit for bit."""
    if -math.pi <= a < math.pi:
        return a
    return (a + math.pi) % _TWO_PI - math.pi


#: the built-in maneuvers' constants in ``static[M_BASE:]``: the names of each kind's fields, in that
#: order (``Maneuver.kernel_constants`` packs them so); ``leader_command`` reads them by the offsets below
MANEUVER_FIELDS = {
    K_PAPER: ("speed", "turn_rate", "turn_start", "turn_end"),
    K_STRAIGHT: ("speed",),
    K_CIRCLE: ("speed", "turn_rate"),
    K_WEAVE: ("speed", "amplitude", "period"),
    K_FIGURE_EIGHT: ("speed", "radius"),
    K_STOP_AND_GO: ("speed", "min_speed", "period"),
    K_RANDOM: ("n_modes",),
}
PAPER_SPEED, PAPER_TURN_RATE, PAPER_TURN_START, PAPER_TURN_END = range(M_BASE, M_BASE + 4)
STRAIGHT_SPEED = M_BASE
CIRCLE_SPEED, CIRCLE_TURN_RATE = range(M_BASE, M_BASE + 2)
WEAVE_SPEED, WEAVE_AMPLITUDE, WEAVE_PERIOD = range(M_BASE, M_BASE + 3)
EIGHT_SPEED, EIGHT_RADIUS = range(M_BASE, M_BASE + 2)
STOP_SPEED, STOP_MIN_SPEED, STOP_PERIOD = range(M_BASE, M_BASE + 3)
RANDOM_MODES = M_BASE


@jit_helper
def leader_command(kind, static, t, params, b):
    """The maneuver's ``(v, w)`` at time ``t`` for the built-in kinds (constants by the offsets
    above; the random maneuver's per-episode parameters are row ``b`` of ``params``)."""
    if kind == K_PAPER:
        w = static[PAPER_TURN_RATE] if static[PAPER_TURN_START] <= t < static[PAPER_TURN_END] else 0.0
        return static[PAPER_SPEED], w
    if kind == K_STRAIGHT:
        return static[STRAIGHT_SPEED], 0.0
    if kind == K_CIRCLE:
        return static[CIRCLE_SPEED], static[CIRCLE_TURN_RATE]
    if kind == K_WEAVE:
        return static[WEAVE_SPEED], static[WEAVE_AMPLITUDE] * math.sin(_TWO_PI * t / static[WEAVE_PERIOD])
    if kind == K_FIGURE_EIGHT:
        speed, radius = static[EIGHT_SPEED], static[EIGHT_RADIUS]
        loop = _TWO_PI * radius / speed
        sign = 1.0 if math.floor(t / loop) % 2 == 0 else -1.0
        return speed, sign * speed / radius
    if kind == K_STOP_AND_GO:
        mix_ = 0.5 * (1.0 + math.cos(_TWO_PI * t / static[STOP_PERIOD]))
        return static[STOP_MIN_SPEED] + (static[STOP_SPEED] - static[STOP_MIN_SPEED]) * mix_, 0.0
    if kind == K_RANDOM:
        k = int(static[RANDOM_MODES])
        v = params[b, 0]
        w = 0.0
        for j in range(k):
            v += params[b, 1 + j] * math.sin(_TWO_PI * params[b, 1 + k + j] * t + params[b, 1 + 2 * k + j])
            w += params[b, 1 + 3 * k + j] * math.sin(_TWO_PI * params[b, 1 + 4 * k + j] * t
                                                     + params[b, 1 + 5 * k + j])
        return v, w
    return 0.0, 0.0


@jit_helper
def sin_cos_small(h):
    """``(sin h, cos h)``: a Taylor polynomial (exact to rounding) for ``|h| < 0.1``, else libm."""
    if abs(h) >= 0.1:
        return math.sin(h), math.cos(h)
    h2 = h * h
    sn = h * (1.0 - h2 * (1.0 / 6.0) * (1.0 - h2 * (1.0 / 20.0) * (1.0 - h2 * (1.0 / 42.0) * (
        1.0 - h2 * (1.0 / 72.0) * (1.0 - h2 * (1.0 / 110.0))))))
    cn = 1.0 - h2 * 0.5 * (1.0 - h2 * (1.0 / 12.0) * (1.0 - h2 * (1.0 / 30.0) * (1.0 - h2 * (1.0 / 56.0) * (
        1.0 - h2 * (1.0 / 90.0)))))
    return sn, cn


@jit_helper
def arc(poses, heading, b, k, v, w, dt, exact):
    """Move robot ``k`` of env ``b`` on its exact arc for ``dt``: the chord ``v dt sinc(w dt / 2)``
    along ``theta + w dt / 2`` (finite as w -> 0).

    ``heading[b, k]`` holds the (cos, sin) of the robot's heading: rotated here by the arc's angle
    ``w dt`` (from the half angle's sin and cos, which the chord needs anyway: no libm call while
    ``|w dt| < 0.2``), or with ``exact`` recomputed from the new heading (the step kernel does that
    every ``RESYNC`` steps, so the rotations' rounding cannot build up).
    """
    half = 0.5 * w * dt
    th = wrap(poses[b, k, 2] + w * dt)
    c, s = heading[b, k, 0], heading[b, k, 1]
    if half == 0.0:
        chord, cm, sm = v * dt, c, s
    else:
        sh, ch = sin_cos_small(half)
        chord = v * dt * (sh / half)
        cm, sm = c * ch - s * sh, s * ch + c * sh  # the heading at mid-step, theta + half
        c, s = cm * ch - sm * sh, sm * ch + cm * sh  # the new heading, theta + 2 half
    if exact:
        c, s = math.cos(th), math.sin(th)
    heading[b, k, 0], heading[b, k, 1] = c, s
    poses[b, k, 0] += chord * cm
    poses[b, k, 1] += chord * sm
    poses[b, k, 2] = th


@jit_helper
def headings(poses, heading, b):
    """``heading[b, k]`` = (cos, sin) of robot ``k``'s heading in env ``b``, from libm (at reset)."""
    for k in range(heading.shape[1]):
        heading[b, k, 0], heading[b, k, 1] = math.cos(poses[b, k, 2]), math.sin(poses[b, k, 2])


@jit_helper
def to_raw(qx, qy, zeta, xi):
    """Eq. 1 for the ground point ``(qx, qy, -zeta)`` of the camera frame."""
    inv = 1.0 / (zeta + xi * math.sqrt(qx * qx + qy * qy + zeta * zeta))
    return qx * inv, qy * inv


@jit_helper
def unwarp(px, py, xi):
    """``-pi_2(p)``: a raw point back to the ground image plane."""
    rho2 = px * px + py * py
    inv = -(1.0 + xi * math.sqrt(1.0 + (1.0 - xi * xi) * rho2)) / (-1.0 + xi * xi * rho2)  # -1 / f_xi
    return px * inv, py * inv


@jit_helper
def _measure(b, i, k, n, poses, heading, velocity, raw, seen, keys, parent_row, slots, static, truth, first,
             gap, calib):
    """Follower ``i`` of env ``b`` at step ``k``: its camera's measurement of its parent (robot
    ``parent_row``: raw image of both markers, noise, dropout, clipping) into ``raw`` and
    ``seen``, and its ground truth into ``truth``; returns the exact image separation ``|p|``.

    With ``calib`` the image is that of the follower's true camera (``gap[b, i, G_TRUE:]``: its
    xi, zeta, delta and focal length, and the true baseline of its parent's markers), read with the
    nominal focal length; the ground truth stays that of the nominal geometry (the task)."""
    lx, ly, lth = poses[b, parent_row, 0], poses[b, parent_row, 1], poses[b, parent_row, 2]
    fx, fy, fth = poses[b, i + 1, 0], poses[b, i + 1, 1], poses[b, i + 1, 2]
    delta, base = static[C_DELTA], static[C_BASELINE]
    zeta, xi = static[C_ZETA], static[C_XI]
    cf, sf = heading[b, i + 1, 0], heading[b, i + 1, 1]
    cl, sl = heading[b, parent_row, 0], heading[b, parent_row, 1]
    dx, dy = lx - (fx + delta * cf), ly - (fy + delta * sf)
    x1, x2 = cf * dx + sf * dy, -sf * dx + cf * dy  # the leader's axle in the camera frame
    hx, hy = cf * cl + sf * sl, -sf * cl + cf * sl  # its heading in the camera frame
    noise, dropout, limit = static[C_NOISE], static[C_DROPOUT], static[C_LIMIT]
    counter = (k * n + i) * 4
    seen0, seen1 = True, True
    if dropout > 0.0 and not first:
        d0, d1 = uniform_pair(hash64(keys[b], counter + 2))
        seen0, seen1 = d0 >= dropout, d1 >= dropout
    for m in range(2):
        if (m == 0 and not seen0) or (m == 1 and not seen1):
            continue  # the marker drops out: its last measurement is held
        if calib:  # the true camera sits delta_true ahead of the axle: x1 shifts by delta - delta_true
            tb = gap[b, i, G_TRUE + 3]
            ux, uy = to_raw(x1 + (delta - gap[b, i, G_TRUE + 2]) + m * tb * hx, x2 + m * tb * hy,
                            gap[b, i, G_TRUE + 1], gap[b, i, G_TRUE])
            ux *= gap[b, i, G_TRUE + 5]
            uy *= gap[b, i, G_TRUE + 5]
        else:
            ux, uy = to_raw(x1 + m * base * hx, x2 + m * base * hy, zeta, xi)
        if noise > 0.0:
            ex, ey = normal_pair(hash64(keys[b], counter + m))
            ux += noise * ex
            uy += noise * ey
        if noise > 0.0 or calib:
            rho2 = ux * ux + uy * uy
            if rho2 > limit * limit * (1.0 - 1e-12):  # the sqrt only near or past the limit
                rho = math.sqrt(rho2)
                if rho > limit:
                    ux *= limit / max(rho, 1e-300)
                    uy *= limit / max(rho, 1e-300)
        raw[b, i, m, 0] = ux
        raw[b, i, m, 1] = uy
    seen[b, i] = seen0 and seen1
    truth[b, i, T_PARENT], truth[b, i, T_PARENT + 1], truth[b, i, T_PARENT + 2] = lx, ly, lth
    truth[b, i, T_POSE], truth[b, i, T_POSE + 1], truth[b, i, T_POSE + 2] = fx, fy, fth
    truth[b, i, T_PVEL], truth[b, i, T_PVEL + 1] = velocity[b, parent_row, 0], velocity[b, parent_row, 1]
    truth[b, i, T_APPLIED], truth[b, i, T_APPLIED + 1] = velocity[b, i + 1, 0], velocity[b, i + 1, 1]
    truth[b, i, T_REL], truth[b, i, T_REL + 1], truth[b, i, T_REL + 2] = x1, x2, wrap(lth - fth)
    p1, p2 = x1 * (1.0 / zeta), x2 * (1.0 / zeta)
    e1, e2 = p1 - slots[i, 0], p2 - slots[i, 1]
    truth[b, i, T_ERROR] = math.sqrt(e1 * e1 + e2 * e2)
    return math.sqrt(p1 * p1 + p2 * p2)


@jit_helper
def _delay_row(b, i, k, slot, lat, jitter, obs, ring, cam):
    """Latency: the camera part ``obs[b, i, :cam]`` (made from frame ``k``) into its ring slot
    ``slot = k % S``, then the camera part of the newest frame that has arrived by step ``k`` back
    into ``obs``.  Frame ``f`` arrives at ``f + L + j_f`` (``j_f`` in the ring's ``R_JITTER``
    column; the reset frame, ``f = 0``, at once): the newest is the first of ages ``d = L .. L + J``
    with ``j_(k - d) <= d - L`` (the one of age ``L + J`` surely has), all still in the ring of
    ``S = L + J + 1`` slots; before step ``L + 1`` it is the reset frame (slot 0)."""
    size = ring.shape[2]
    for c in range(cam):
        ring[b, i, slot, c] = obs[b, i, c]
    q = 0
    for d in range(lat, lat + jitter + 1):
        if k - d <= 0:
            q = 0  # the reset frame
            break
        q = slot - d
        if q < 0:
            q += size
        if ring[b, i, q, R_JITTER] <= d - lat:
            break
    for c in range(cam):
        obs[b, i, c] = ring[b, i, q, c]


@jit_helper
def _observe_row(b, n, raw, velocity, cmd, topo, slots, static, sensing, known, obs, k, ring, gap_on):
    """Observation of every follower of env ``b`` (see ``world.observation_names``) at step ``k``:
    of the raw image ``raw`` taken this step, unwarped with the nominal ``xi`` (what the follower
    believes its camera is); with latency (``gap_on`` and ``L + J > 0``), the camera part that of an
    earlier frame (``_delay_row``)."""
    xi = static[C_XI]
    vlim, wlim = 10.0 * static[C_VMAX], 10.0 * static[C_WMAX]
    lat, jitter = int(static[C_LAT]), int(static[C_JIT])
    delayed = gap_on and lat + jitter > 0
    slot = k % ring.shape[2] if delayed else 0
    for i in range(n):
        j = 0
        r0x, r0y, r1x, r1y = raw[b, i, 0, 0], raw[b, i, 0, 1], raw[b, i, 1, 0], raw[b, i, 1, 1]
        if sensing == S_PANORAMIC:
            obs[b, i, 0], obs[b, i, 1] = r0x, r0y
            obs[b, i, 2], obs[b, i, 3] = r1x, r1y
            j = 4
        else:
            p0x, p0y = unwarp(r0x, r0y, xi)
            obs[b, i, 0], obs[b, i, 1] = p0x, p0y
            j = 2
            if sensing == S_POSE:
                p1x, p1y = unwarp(r1x, r1y, xi)
                obs[b, i, 2] = math.atan2(p1y - p0y, p1x - p0x)
                j = 3
        if delayed:
            _delay_row(b, i, k, slot, lat, jitter, obs, ring, j)
        if known:
            parent = topo[0, i]
            if parent < 0:
                v, w = cmd[b, 0], cmd[b, 1]
            else:
                v, w = velocity[b, parent + 1, 0], velocity[b, parent + 1, 1]
            obs[b, i, j] = min(max(v, -vlim), vlim)
            obs[b, i, j + 1] = min(max(w, -wlim), wlim)
            j += 2
        obs[b, i, j], obs[b, i, j + 1] = slots[i, 0], slots[i, 1]


@jit_helper
def _jitter(b, i, k, n, keys, jitter):
    """The extra delay ``j_k`` of frame ``k`` (>= 1) of follower ``i``: ``floor(u (J + 1))`` for ``u``
    the top 32 bits of hash ``D_STEP + (k N + i) 4 + 2`` of the noise key over 2^32 (uniform in
    ``0..J`` up to 2^-32), in integers."""
    h = hash64(keys[b], D_STEP + (k * n + i) * 4 + 2)
    return np.int64(((h >> 32) * np.uint64(jitter + 1)) >> 32)


@jit_helper
def _spread(key, counter, e):
    """``1 + e (2 u - 1)``: a factor uniform in ``[1 - e, 1 + e]`` from draw ``counter`` of ``key``."""
    return 1.0 + e * (2.0 * uniform53(hash64(key, counter)) - 1.0)


@jit_helper
def _true_camera(b, i, parent_row, ke, static, gap):
    """Calibration error: follower ``i``'s true camera and its parent's true marker baseline for the
    episode of key ``ke``, each uniform within ``+-e`` (relative) of the nominal; xi clipped into
    [0, 1].  Into ``gap[b, i, G_TRUE:]``: xi, zeta, delta, baseline, focal_px, focal ratio."""
    e = static[C_CALIB]
    r = D_EPISODE + 8 * (i + 1)
    gap[b, i, G_TRUE] = min(max(static[C_XI] * _spread(ke, r, e), 0.0), 1.0)
    gap[b, i, G_TRUE + 1] = static[C_ZETA] * _spread(ke, r + 1, e)
    gap[b, i, G_TRUE + 2] = static[C_DELTA] * _spread(ke, r + 2, e)
    scale = _spread(ke, r + 3, e)
    gap[b, i, G_TRUE + 3] = static[C_BASELINE] * _spread(ke, D_EPISODE + 8 * parent_row + 4, e)
    gap[b, i, G_TRUE + 4] = static[C_FOCAL] * scale
    gap[b, i, G_TRUE + 5] = scale


@jit_helper
def _actuate(b, i, v, w, gap, lag_v, lag_w, gain_v, gain_w, acc_v, acc_w):
    """The actuators between follower ``i``'s command ``(v, w)`` and its motion: the first-order lag,
    exact over ``dt`` (``a' = e^(-dt/tau) a + (1 - e^(-dt/tau)) u``: ``lag = e^(-dt/tau)``, ``gain =
    1 - lag``; with ``tau = 0`` lag 0 and gain 1, so ``a' = u`` exactly), then the slew limits
    ``|a' - a| <= a_max dt`` (``acc = a_max dt``, 0 for none), from the actuator state ``a`` in
    ``gap[b, i, G_ACT:]``, which takes ``a'``.  Returns ``a'``."""
    av, aw = gap[b, i, G_ACT], gap[b, i, G_ACT + 1]
    v = lag_v * av + gain_v * v
    w = lag_w * aw + gain_w * w
    if acc_v > 0.0:
        v = min(max(v, av - acc_v), av + acc_v)
    if acc_w > 0.0:
        w = min(max(w, aw - acc_w), aw + acc_w)
    gap[b, i, G_ACT], gap[b, i, G_ACT + 1] = v, w
    return v, w


@jit_helper
def _slip(b, i, k, n, v, w, keys, slip_v, slip_w):
    """Slip at step ``k``: ``(v (1 + n_v), w (1 + n_w))`` with ``n ~ N(0, sigma^2)`` drawn by
    ``normal`` on the counters ``D_STEP + (k N + i) 4 + 0, 1`` of the noise key."""
    c = D_STEP + (k * n + i) * 4
    if slip_v > 0.0:
        v *= 1.0 + slip_v * normal(hash64(keys[b], c))
    if slip_w > 0.0:
        w *= 1.0 + slip_w * normal(hash64(keys[b], c + 1))
    return v, w


# ------------------------------------------------------------------------ episodes
@jit
def next_episode(rows, stream_keys, episodes, draws, episode_keys, u):
    """Advance the episode counter of envs ``rows`` and return their episode keys
    ``hash64(stream_key, episode)`` in ``episode_keys`` (R,), and in ``u`` (R, len(draws)) the
    uniforms ``uniform53(hash64(episode_key, j))`` of the counters ``j`` in ``draws``."""
    for r in range(rows.shape[0]):
        b = rows[r]
        episodes[b] += 1
        ke = hash64(stream_keys[b], episodes[b])
        episode_keys[r] = ke
        for j in range(draws.shape[0]):
            u[r, j] = uniform53(hash64(ke, draws[j]))


# ------------------------------------------------------------- the arguments
#: the world's state, the first arguments of :func:`step`, :func:`step_gap`, :func:`reset` and
#: :func:`observe`, in this order (``World`` keeps them, with :data:`MODEL`, in one tuple built once:
#: its arrays are never reallocated); see the module docstring for each array
STATE = ("poses", "heading", "velocity", "steps", "params", "keys", "raw", "seen", "alive", "cmd", "truth",
         "reason", "obs", "gap", "ring")
#: the world's constants, the arguments after :data:`STATE`: the formation ``topo``, the ``slots``,
#: the ``static`` entries, the maneuver ``kind``, the ``sensing`` code and ``known`` (leader velocity)
MODEL = ("topo", "slots", "static", "kind", "sensing", "known")
# Separate arguments, not grouped into tuples: numba types and unboxes a tuple argument element by
# element and then some (measured with perf: a call with the 15 arrays and 6 constants in two tuples
# took 3.7 k instructions more than with them as 21 arguments, ~20 % of the dispatch of a
# B = N = 1 step; a namedtuple doubles it).  So the order is defined here once, the signatures
# follow it (tests/sim/test_kernel.py checks them) and World passes its tuple with ``*``.


# --------------------------------------------------------------------------- step
@jit
def step(poses, heading, velocity, steps, params, keys, raw, seen, alive, cmd, truth, reason, obs, gap, ring,
         topo, slots, static, kind, sensing, known, action, horizon, do_obs):
    """One step of every env: returns -1 (and changes nothing) if ``action`` has a NaN or inf.

    The arguments: :data:`STATE`, :data:`MODEL`, then the call's own.  ``action (B, N, 2)``:
    normalised actions, clipped to [-1, 1] here; a follower that has ended stands still.  With
    ``kind == K_PYTHON`` the caller provides ``cmd`` and, after the step, the new command and the
    observation (``do_obs`` False).  This variant ignores the reality gap's state (``gap``,
    ``ring``): with every reality-gap option off, the code of the nominal world alone
    (``step_gap`` is the same body with them; ``_step``).
    """
    return _step(poses, heading, velocity, steps, params, keys, raw, seen, alive, cmd, truth, reason, obs,
                 gap, ring, topo, slots, static, kind, sensing, known, action, horizon, do_obs, False)


@jit
def step_gap(poses, heading, velocity, steps, params, keys, raw, seen, alive, cmd, truth, reason, obs, gap,
             ring, topo, slots, static, kind, sensing, known, action, horizon, do_obs):
    """:func:`step` with the reality gap's options (read from ``static``)."""
    return _step(poses, heading, velocity, steps, params, keys, raw, seen, alive, cmd, truth, reason, obs,
                 gap, ring, topo, slots, static, kind, sensing, known, action, horizon, do_obs, True)


@jit_parallel
def step_threads(poses, heading, velocity, steps, params, keys, raw, seen, alive, cmd, truth, reason, obs,
                 gap, ring, topo, slots, static, kind, sensing, known, action, horizon, do_obs):
    """:func:`step` with the envs split over threads (``VFL_ENV_THREADS``): bit for bit the same."""
    return _step(poses, heading, velocity, steps, params, keys, raw, seen, alive, cmd, truth, reason, obs,
                 gap, ring, topo, slots, static, kind, sensing, known, action, horizon, do_obs, False)


@jit_parallel
def step_gap_threads(poses, heading, velocity, steps, params, keys, raw, seen, alive, cmd, truth, reason, obs,
                     gap, ring, topo, slots, static, kind, sensing, known, action, horizon, do_obs):
    """:func:`step_gap` with the envs split over threads (``VFL_ENV_THREADS``): bit for bit the same."""
    return _step(poses, heading, velocity, steps, params, keys, raw, seen, alive, cmd, truth, reason, obs,
                 gap, ring, topo, slots, static, kind, sensing, known, action, horizon, do_obs, True)


@jit_helper
def _step(poses, heading, velocity, steps, params, keys, raw, seen, alive, cmd, truth, reason, obs, gap, ring,
          topo, slots, static, kind, sensing, known, action, horizon, do_obs, gap_on):
    """The body of :func:`step` and :func:`step_gap` (and of their ``_threads`` variants): inlined into
    each with ``gap_on`` a constant, so that the compiler drops every reality-gap branch from the
    nominal ``step`` (measured: with the branches in, the nominal step took ~10 % longer at 1024 x 5).

    (Over ~60 lines: the fused step of one follower (leader, gap, motion, camera, noise, reward,
    end), inlined by numba; each part is a helper with a numpy oracle.)
    """
    nb, n = alive.shape[0], alive.shape[1]
    for b in range(nb):
        for i in range(n):
            if not (math.isfinite(action[b, i, 0]) and math.isfinite(action[b, i, 1])):
                return -1
    dt = static[C_DT]
    vmax, wmax = static[C_VMAX], static[C_WMAX]
    rmin, rmax = static[C_RMIN], static[C_RMAX]
    escale, effort = static[C_ESCALE], static[C_EFFORT]
    # the reality gap's constants, read once (the compiler cannot keep static[...] in registers)
    lag_v, lag_w = (static[C_LAG_V], static[C_LAG_W]) if gap_on else (0.0, 0.0)
    gain_v, gain_w = (static[C_GAIN_V], static[C_GAIN_W]) if gap_on else (1.0, 1.0)
    acc_v, acc_w = (static[C_ACC_V], static[C_ACC_W]) if gap_on else (0.0, 0.0)
    slip_v, slip_w = (static[C_SLIP_V], static[C_SLIP_W]) if gap_on else (0.0, 0.0)
    actuate = lag_v > 0.0 or lag_w > 0.0 or acc_v > 0.0 or acc_w > 0.0
    slip = slip_v > 0.0 or slip_w > 0.0
    calib = gap_on and static[C_CALIB] > 0.0
    jitter = int(static[C_JIT]) if gap_on else 0
    # one env per iteration, each writing only its own rows: a parallel loop in the *_threads variants
    # (the NaN check above, serial, has refused a bad action before anything changed)
    for b in prange(nb):
        exact = (steps[b] + 1) % RESYNC == 0
        velocity[b, 0, 0], velocity[b, 0, 1] = cmd[b, 0], cmd[b, 1]
        arc(poses, heading, b, 0, cmd[b, 0], cmd[b, 1], dt, exact)
        for i in range(n):
            if alive[b, i]:
                v = min(max(action[b, i, 0], -1.0), 1.0) * vmax
                w = min(max(action[b, i, 1], -1.0), 1.0) * wmax
                if actuate or slip:  # the effort is the command's; the robot does something else
                    av, aw = v * (1.0 / vmax), w * (1.0 / wmax)
                    truth[b, i, T_REWARD] = effort * (av * av + aw * aw)
                    if actuate:
                        v, w = _actuate(b, i, v, w, gap, lag_v, lag_w, gain_v, gain_w, acc_v, acc_w)
                    if slip:
                        v, w = _slip(b, i, steps[b] + 1, n, v, w, keys, slip_v, slip_w)
            else:
                v, w = 0.0, 0.0
                if actuate:
                    gap[b, i, G_ACT], gap[b, i, G_ACT + 1] = 0.0, 0.0
            velocity[b, i + 1, 0], velocity[b, i + 1, 1] = v, w
            arc(poses, heading, b, i + 1, v, w, dt, exact)
        steps[b] += 1
        k = steps[b]
        slot = k % ring.shape[2] if jitter > 0 else 0
        if kind >= 0:
            cmd[b, 0], cmd[b, 1] = leader_command(kind, static, k * dt, params, b)
        for i in range(n):
            sep = _measure(b, i, k, n, poses, heading, velocity, raw, seen, keys, topo[0, i] + 1, slots,
                           static, truth, False, gap, calib)
            if jitter > 0:
                ring[b, i, slot, R_JITTER] = _jitter(b, i, k, n, keys, jitter)
            if alive[b, i]:
                if actuate or slip:
                    effort_cost = truth[b, i, T_REWARD]
                else:
                    av, aw = velocity[b, i + 1, 0] * (1.0 / vmax), velocity[b, i + 1, 1] * (1.0 / wmax)
                    effort_cost = effort * (av * av + aw * aw)
                truth[b, i, T_REWARD] = math.exp(-truth[b, i, T_ERROR] * (1.0 / escale)) - effort_cost
                if sep < rmin:
                    reason[b, i] = R_COLLISION
                elif sep > rmax:
                    reason[b, i] = R_LOST_SIGHT
                else:
                    reason[b, i] = R_NONE
            else:
                truth[b, i, T_REWARD] = 0.0
                truth[b, i, T_ERROR] = math.nan
                reason[b, i] = R_NONE
        for o in range(n):  # a parent that ended this step or earlier leaves its children blind
            i = topo[1, o]
            j = topo[0, i]
            if j >= 0 and alive[b, i] and reason[b, i] == R_NONE and (reason[b, j] != R_NONE
                                                                      or not alive[b, j]):
                reason[b, i] = R_PARENT_LOST
        for i in range(n):
            if reason[b, i] != R_NONE:
                alive[b, i] = False
            elif alive[b, i] and k >= horizon:
                reason[b, i] = R_TIME_LIMIT
        if do_obs:
            _observe_row(b, n, raw, velocity, cmd, topo, slots, static, sensing, known, obs, k, ring, gap_on)
    return 0


@jit
def observe(poses, heading, velocity, steps, params, keys, raw, seen, alive, cmd, truth, reason, obs, gap,
            ring, topo, slots, static, kind, sensing, known):
    """Every env's observation (for maneuvers evaluated in Python, after ``cmd`` is updated)."""
    for b in range(obs.shape[0]):
        _observe_row(b, obs.shape[1], raw, velocity, cmd, topo, slots, static, sensing, known, obs, steps[b],
                     ring, True)


# -------------------------------------------------------------------------- reset
@jit
def reset(poses, heading, velocity, steps, params, keys, raw, seen, alive, cmd, truth, reason, obs, gap, ring,
          topo, slots, static, kind, sensing, known, rows, episode_keys, use_rel, rel_in, leader_in, do_obs):
    """Start a new episode in envs ``rows`` from their episode keys (see ``World.reset``); the first
    arguments as for :func:`step`.

    Draw ``j`` of an episode is ``uniform53(hash64(episode_key, j))``: ``j = 0`` is the noise
    key itself (the raw hash), ``j = 1 + 3 i + d`` the start offset of follower ``i`` in
    ``(x1, x2, x3)`` (uniform, half-width ``start_spread``, halved towards the slot until inside
    ``(r_min, r_max)``, at most 60 times), unless ``use_rel`` (then ``rel_in (R, N, 3)``).  The
    leader starts at ``leader_in (R, 3)``; the followers are placed in topological order.  The
    reality gap: the actuator states start at 0, the true cameras are drawn (``_true_camera``,
    counters from ``D_EPISODE``), and the first measurement fills the latency ring.
    """
    n = alive.shape[1]
    calib = static[C_CALIB] > 0.0
    zeta, delta = static[C_ZETA], static[C_DELTA]
    rmin, rmax = static[C_RMIN], static[C_RMAX]
    for r in range(rows.shape[0]):
        b = rows[r]
        ke = episode_keys[r]
        keys[b] = hash64(ke, 0)
        steps[b] = 0
        poses[b, 0, 0], poses[b, 0, 1], poses[b, 0, 2] = leader_in[r, 0], leader_in[r, 1], leader_in[r, 2]
        for o in range(n):
            i = topo[1, o]
            if use_rel:
                x1, x2, x3 = rel_in[r, i, 0], rel_in[r, i, 1], rel_in[r, i, 2]
            else:
                ox = (2.0 * uniform53(hash64(ke, 1 + 3 * i)) - 1.0) * static[C_SX]
                oy = (2.0 * uniform53(hash64(ke, 2 + 3 * i)) - 1.0) * static[C_SY]
                oth = (2.0 * uniform53(hash64(ke, 3 + 3 * i)) - 1.0) * static[C_STH]
                for _ in range(60):
                    px, py = slots[i, 0] + ox, slots[i, 1] + oy
                    sep = math.sqrt(px * px + py * py)
                    if rmin < sep < rmax:
                        break
                    ox *= 0.5
                    oy *= 0.5
                    oth *= 0.5
                x1, x2, x3 = zeta * (slots[i, 0] + ox), zeta * (slots[i, 1] + oy), oth
            p = topo[0, i] + 1
            th = wrap(poses[b, p, 2] - x3)
            c, s = math.cos(th), math.sin(th)
            poses[b, i + 1, 0] = poses[b, p, 0] - (c * x1 - s * x2) - delta * c
            poses[b, i + 1, 1] = poses[b, p, 1] - (s * x1 + c * x2) - delta * s
            poses[b, i + 1, 2] = th
        for k in range(n + 1):
            velocity[b, k, 0], velocity[b, k, 1] = 0.0, 0.0
        if kind >= 0:
            cmd[b, 0], cmd[b, 1] = leader_command(kind, static, 0.0, params, b)
        headings(poses, heading, b)
        for i in range(n):
            alive[b, i] = True
            reason[b, i] = R_NONE
            gap[b, i, G_ACT], gap[b, i, G_ACT + 1] = 0.0, 0.0
            if calib:
                _true_camera(b, i, topo[0, i] + 1, ke, static, gap)
            _measure(b, i, 0, n, poses, heading, velocity, raw, seen, keys, topo[0, i] + 1, slots, static,
                     truth, True, gap, calib)
            truth[b, i, T_REWARD] = 0.0
        if do_obs:
            _observe_row(b, n, raw, velocity, cmd, topo, slots, static, sensing, known, obs, 0, ring, True)
