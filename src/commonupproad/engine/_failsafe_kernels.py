"""numba kernel of the fail-safe manoeuvre: brake to a standstill on the KS model, steering held.

State layout ``[x, y, delta, v, psi]`` with (x, y) the vehicle's *centre*, as
in the game (:class:`~commonupproad.game.dynamics.KSDynamics`); the ODE moves
the rear axle ``b`` behind it, exactly as the game does.  Per scenario time
step ``dt`` the input is ``(v_delta, a) = (0, -min(brake, v / dt))``: full
braking, and in the last step just enough to end at ``v = 0`` (so the speed
never becomes negative and ``|a| <= brake`` always).  After the standstill the
state is repeated.  The friction circle of CommonRoad's feasibility checker,
``a^2 + (v^2 tan(delta) / l_wb)^2 <= a_max^2``, is evaluated at every sample.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..dynamics.ks import B_A_MAX, B_STEERING_MAX, B_STEERING_MIN, B_WHEELBASE, _bounds_tuple, _rk4_step
from ..geometry.sat import convex_overlap

#: speeds below this (m/s) count as standing still
STANDSTILL = 1e-9


@njit(cache=True)
def brake_rollout(states, brake, dt, n_steps, substeps, rear_offset, bounds):
    """Braking trajectories of centre states (N, 5): samples at dt, 2 dt, ..., n_steps dt.

    Returns ``(samples (N, n_steps, 5), stop_step (N,), friction_ok (N,))``: ``stop_step[i]`` is the
    first sample index with ``v == 0`` (``n_steps`` if the vehicle is still moving at the end), and
    ``friction_ok[i]`` whether the friction circle holds from the initial state to the standstill.
    """
    b = _bounds_tuple(bounds)
    n = states.shape[0]
    out = np.empty((n, n_steps, 5))
    stop = np.full(n, n_steps, dtype=np.int64)
    friction = np.ones(n, dtype=np.bool_)
    h = dt / substeps
    l_wb = bounds[B_WHEELBASE]
    a_max = bounds[B_A_MAX]
    for i in range(n):
        d, v, p = states[i, 2], states[i, 3], states[i, 4]
        if v <= STANDSTILL:
            v = 0.0
        x = states[i, 0] - rear_offset * math.cos(p)
        y = states[i, 1] - rear_offset * math.sin(p)
        for j in range(n_steps):
            if v > STANDSTILL:
                a = -min(brake, v / dt)
                lat = v * v * math.tan(d) / l_wb
                if a * a + lat * lat > a_max * a_max:
                    friction[i] = False
                for _ in range(substeps):
                    x, y, d, v, p = _rk4_step(x, y, d, v, p, 0.0, a, h, b)
                if v < STANDSTILL:
                    v = 0.0
            if v <= STANDSTILL and stop[i] == n_steps:
                stop[i] = j
            out[i, j, 0] = x + rear_offset * math.cos(p)
            out[i, j, 1] = y + rear_offset * math.sin(p)
            out[i, j, 2] = d
            out[i, j, 3] = v
            out[i, j, 4] = p
    return out, stop, friction


@njit(cache=True)
def collide_not_from_behind(corners, poses, polys, counts, centres, radii, headings, piece_obstacle, followed,
                            rows, length, width, margin):
    """bool (N,): ego rectangle i (corners (N, 4, 2), pose (x, y, psi)) overlaps an obstacle piece whose
    obstacle is *not* a follower that ran into it from behind.

    The rule is decided at the *first contact* with each obstacle: ``followed (M, K)`` (in/out) records,
    per ego sample (row ``rows[i]`` for sample i) and obstacle (``piece_obstacle[p]`` in ``0..K-1``), that
    its first overlap was from behind.  A first overlap counts as from behind when the piece's obstacle heading (``headings[p]``, NaN
    for static or unknown) is within 45 degrees of the ego's, its centre lies behind the ego's centre
    (longitudinal offset < 0 in the ego frame) and laterally within one ego width of it: a vehicle coming
    from behind in the ego's lane, running into its rear or swiping its rear half.  Later overlaps with a
    recorded follower (a replayed follower drives on *through* the ego) are ignored too.
    """
    n = corners.shape[0]
    m = polys.shape[0]
    out = np.zeros(n, dtype=np.bool_)
    cos45 = math.sqrt(0.5)
    for i in range(n):
        x, y, p = poses[i, 0], poses[i, 1], poses[i, 2]
        c, s = math.cos(p), math.sin(p)
        reach = 0.5 * math.sqrt(length * length + width * width) + margin
        for j in range(m):
            dx = centres[j, 0] - x
            dy = centres[j, 1] - y
            if dx * dx + dy * dy > (reach + radii[j]) ** 2:
                continue
            k = piece_obstacle[j]
            if k >= 0 and followed[rows[i], k]:
                continue
            if not convex_overlap(corners[i], polys[j], counts[j], margin):
                continue
            h = headings[j]
            if k >= 0 and not math.isnan(h):
                lon = dx * c + dy * s
                lat = -dx * s + dy * c
                if math.cos(h - p) >= cos45 and lon < 0.0 and abs(lat) < width:
                    followed[rows[i], k] = True
                    continue
            out[i] = True
            break
    return out


@njit(cache=True)
def _nearest_vertex(px, py, pts, a, b):
    best, bd = a, 1e300
    for k in range(a, b):
        dx = pts[k, 0] - px
        dy = pts[k, 1] - py
        d = dx * dx + dy * dy
        if d < bd:
            bd, best = d, k
    return best


@njit(cache=True)
def _pursuit(x, y, p, d, v, k, lane_pts, l1, dt, l_wb, lookahead_time, lookahead_min, b):
    """Pure pursuit from the rear axle (x, y): (steering rate for one time step, nearest vertex ``k``, moved
    forward only along the polyline ending at vertex ``l1 - 1``)."""
    while k + 1 < l1:
        d0 = (lane_pts[k, 0] - x) ** 2 + (lane_pts[k, 1] - y) ** 2
        d1 = (lane_pts[k + 1, 0] - x) ** 2 + (lane_pts[k + 1, 1] - y) ** 2
        if d1 > d0:
            break
        k += 1
    ld = max(lookahead_min, lookahead_time * v)
    m, walked = k, 0.0
    while m + 1 < l1 and walked < ld:
        walked += math.hypot(lane_pts[m + 1, 0] - lane_pts[m, 0], lane_pts[m + 1, 1] - lane_pts[m, 1])
        m += 1
    tx, ty = lane_pts[m, 0], lane_pts[m, 1]
    alpha = math.atan2(ty - y, tx - x) - p
    dist = max(math.hypot(tx - x, ty - y), 1e-6)
    target = math.atan(2.0 * l_wb * math.sin(alpha) / dist)
    if target < b[B_STEERING_MIN]:
        target = b[B_STEERING_MIN]
    if target > b[B_STEERING_MAX]:
        target = b[B_STEERING_MAX]
    return (target - d) / dt, k


@njit(cache=True)
def _pursuit_step(x, y, d, v, p, k, a, lane_pts, l1, dt, h, substeps, l_wb, a_max, lookahead_time, lookahead_min,
                  b):
    """One time step of pure pursuit along ``lane_pts[:l1]`` from the rear axle (x, y) with acceleration
    ``a``: ``(x, y, d, v, p, k, friction_ok)``, friction checked at the step's start and end."""
    ok = True
    rate, k = _pursuit(x, y, p, d, v, k, lane_pts, l1, dt, l_wb, lookahead_time, lookahead_min, b)
    lat = v * v * math.tan(d) / l_wb
    if a * a + lat * lat > a_max * a_max:
        ok = False
    for _ in range(substeps):
        x, y, d, v, p = _rk4_step(x, y, d, v, p, rate, a, h, b)
    if v < STANDSTILL:
        v = 0.0
    lat = v * v * math.tan(d) / l_wb
    if a * a + lat * lat > a_max * a_max:
        ok = False
    return x, y, d, v, p, k, ok


@njit(cache=True)
def _store(out, i, j, x, y, d, v, p, rear_offset):
    """Sample ``j`` of state ``i``: the centre (from the rear axle), steering angle, speed, heading."""
    out[i, j, 0] = x + rear_offset * math.cos(p)
    out[i, j, 1] = y + rear_offset * math.sin(p)
    out[i, j, 2] = d
    out[i, j, 3] = v
    out[i, j, 4] = p


@njit(cache=True, nogil=True)
def track_rollout(states, lane, lane_pts, lane_off, decel, dt, n_steps, substeps, rear_offset, bounds,
                  lookahead_time, lookahead_min):
    """Lane-following manoeuvres of centre states (N, 5): samples at dt, 2 dt, ..., n_steps dt.

    State ``i`` follows the polyline ``lane[i]`` (vertices ``lane_pts[lane_off[l]:lane_off[l + 1]]``, at most
    about 1 m apart) by pure pursuit from the rear axle: the look-ahead point lies ``max(lookahead_min,
    lookahead_time v)`` metres along the polyline beyond the nearest vertex (its end, at most), the steering
    angle that reaches it is ``atan(2 l_wb sin(alpha) / L_d)``, and the steering rate per time step is what
    gets there in one step (the KS model's own rate and angle limits apply).  Longitudinally: ``decel > 0``
    brakes with it to a standstill (the last step just enough to stop at ``v = 0``); ``decel == 0`` keeps the
    speed.  A target polyline of a neighbouring lane makes the manoeuvre a lane change.

    Returns ``(samples (N, n_steps, 5), stop_step (N,), friction_ok (N,))`` as :func:`brake_rollout`.
    """
    rear, vertex = lane_start(states, lane, lane_pts, lane_off, rear_offset)
    out, stop, friction = track_chunk(rear, vertex, lane, lane_pts, lane_off, decel, dt, n_steps, substeps,
                                      rear_offset, bounds, lookahead_time, lookahead_min)
    for i in range(stop.shape[0]):
        if stop[i] < 0:
            stop[i] = n_steps
    return out, stop, friction


@njit(cache=True, nogil=True)
def lane_start(states, lane, lane_pts, lane_off, rear_offset):
    """The rollout state of centre states (N, 5) following the polylines ``lane``: ``(rear (N, 6): rear axle x, y,
    steering angle, speed, heading and the start speed; vertex (N,): the lane vertex nearest the rear axle)``."""
    n = states.shape[0]
    rear = np.empty((n, 6))
    vertex = np.empty(n, dtype=np.int64)
    for i in range(n):
        d, v, p = states[i, 2], states[i, 3], states[i, 4]
        if v <= STANDSTILL:
            v = 0.0
        x = states[i, 0] - rear_offset * math.cos(p)
        y = states[i, 1] - rear_offset * math.sin(p)
        rear[i, 0], rear[i, 1], rear[i, 2], rear[i, 3], rear[i, 4], rear[i, 5] = x, y, d, v, p, v
        vertex[i] = _nearest_vertex(x, y, lane_pts, lane_off[lane[i]], lane_off[lane[i] + 1])
    return rear, vertex


@njit(cache=True, nogil=True)
def track_chunk(rear, vertex, lane, lane_pts, lane_off, decel, dt, n_steps, substeps, rear_offset, bounds,
                lookahead_time, lookahead_min):
    """The next ``n_steps`` samples of :func:`track_rollout` from the rollout states ``rear``, ``vertex``
    (:func:`lane_start`; advanced in place, so that chunks in sequence give the samples of one rollout):
    ``(samples (N, n_steps, 5), first sample at a standstill or -1 (N,), friction_ok over the chunk (N,))``."""
    b = _bounds_tuple(bounds)
    n = rear.shape[0]
    out = np.empty((n, n_steps, 5))
    stop = np.full(n, -1, dtype=np.int64)
    friction = np.ones(n, dtype=np.bool_)
    h = dt / substeps
    l_wb = bounds[B_WHEELBASE]
    a_max = bounds[B_A_MAX]
    for i in range(n):
        x, y, d, v, p = rear[i, 0], rear[i, 1], rear[i, 2], rear[i, 3], rear[i, 4]
        k = vertex[i]
        l1 = lane_off[lane[i] + 1]
        for j in range(n_steps):
            if v > STANDSTILL:
                a = -min(decel, v / dt) if decel > 0.0 else 0.0
                x, y, d, v, p, k, ok = _pursuit_step(x, y, d, v, p, k, a, lane_pts, l1, dt, h, substeps, l_wb,
                                                     a_max, lookahead_time, lookahead_min, b)
                if not ok:
                    friction[i] = False
            if v <= STANDSTILL and stop[i] < 0:
                stop[i] = j
            _store(out, i, j, x, y, d, v, p, rear_offset)
        rear[i, 0], rear[i, 1], rear[i, 2], rear[i, 3], rear[i, 4] = x, y, d, v, p
        vertex[i] = k
    return out, stop, friction


@njit(cache=True)
def lane_leader(cx, cy, k, l0, l1, lane_pts, lane_arc, dead_end, a, b, polys, counts, centres, radii,
                piece_vel, reach, length, width, corridor):
    """The nearest obstacle piece ahead of the ego centre (cx, cy) in its lane (the polyline
    ``lane_pts[l0:l1]``, cumulative arc lengths ``lane_arc``, the ego's nearest vertex ``k``): ``(gap, speed,
    found)`` with ``gap`` the distance along the lane from the ego's front to the piece's rearmost point and
    ``speed`` the piece's velocity ``piece_vel`` along the lane there.

    A piece (rows ``a:b`` of the obstacle table) is in the lane when its vertices, offset from the lane vertex
    nearest to its bounding-circle centre (searched ``reach`` m ahead of ``k``), reach within ``width / 2 +
    corridor`` of the centre line; it is ahead when that centre projects ahead of the ego centre.  Only pieces
    whose bounding circle lies within ``reach`` of the ego count.  A lane without successors (``dead_end``)
    ends in a standing leader at its last vertex.
    """
    kk = min(k, l1 - 2)
    tx = lane_pts[kk + 1, 0] - lane_pts[kk, 0]
    ty = lane_pts[kk + 1, 1] - lane_pts[kk, 1]
    tn = max(math.hypot(tx, ty), 1e-9)
    s_e = lane_arc[k] + ((cx - lane_pts[k, 0]) * tx + (cy - lane_pts[k, 1]) * ty) / tn
    front = s_e + 0.5 * length
    best, speed, found = 1e300, 0.0, False
    half = 0.5 * width + corridor
    lo_k = max(l0, k - 5)
    hi_k = min(l1, k + int(reach) + 10)
    for q in range(a, b):
        dx = centres[q, 0] - cx
        dy = centres[q, 1] - cy
        if dx * dx + dy * dy > (reach + radii[q]) ** 2:
            continue
        m, bd = lo_k, 1e300
        for u in range(lo_k, hi_k):
            ex = lane_pts[u, 0] - centres[q, 0]
            ey = lane_pts[u, 1] - centres[q, 1]
            dd = ex * ex + ey * ey
            if dd < bd:
                bd, m = dd, u
        mm = min(m, l1 - 2)
        ux = lane_pts[mm + 1, 0] - lane_pts[mm, 0]
        uy = lane_pts[mm + 1, 1] - lane_pts[mm, 1]
        un = max(math.hypot(ux, uy), 1e-9)
        ux, uy = ux / un, uy / un
        lo, hi, back = 1e300, -1e300, 1e300
        for w in range(counts[q]):
            rx = polys[q, w, 0] - lane_pts[m, 0]
            ry = polys[q, w, 1] - lane_pts[m, 1]
            lat = -rx * uy + ry * ux
            lon = lane_arc[m] + rx * ux + ry * uy
            lo = min(lo, lat)
            hi = max(hi, lat)
            back = min(back, lon)
        if lo > half or hi < -half:
            continue
        sc = lane_arc[m] + (centres[q, 0] - lane_pts[m, 0]) * ux + (centres[q, 1] - lane_pts[m, 1]) * uy
        if sc <= s_e:
            continue
        gap = back - front
        if gap < best:
            best, speed, found = gap, piece_vel[q, 0] * ux + piece_vel[q, 1] * uy, True
    if dead_end:
        gap = lane_arc[l1 - 1] - front
        if gap < best:
            best, speed, found = gap, 0.0, True
    return best, speed, found


@njit(cache=True, nogil=True)
def follow_rollout(states, time_step, lane, lane_pts, lane_off, lane_arc, lane_vmax, lane_dead_end, row_of,
                   row_base, offsets, polys, counts, centres, radii, piece_vel, dt, n_steps, substeps, rear_offset,
                   bounds, lookahead_time, lookahead_min, accel, comfort, headway, min_gap, speedup, brake, length,
                   width, corridor):
    """Following the own lane *with the traffic* from centre states (N, 5) at ``time_step``: samples at dt,
    2 dt, ..., n_steps dt.

    Laterally pure pursuit on the polyline ``lane[i]`` (as :func:`track_rollout`).  Longitudinally the
    intelligent driver model: per time step ``ts`` the acceleration is ``accel (1 - (v / v0)^4 - (s* / g)^2)``,
    ``s* = min_gap + max(0, v headway + v (v - v_l) / (2 sqrt(accel comfort)))``, with ``g`` and ``v_l`` the gap
    to the leader in the lane at ``ts`` and its speed along the lane (:func:`lane_leader` on the obstacle table
    row ``row_of[ts - row_base]``, -1: none known), ``v0 = min(lane_vmax at the rear axle, max(v_start, v_l + speedup))``
    (the start speed, or ``speedup`` above the leader's when faster: the gap term keeps the distance; the lane's
    curve speed caps it), the interaction term only
    with a leader, a gap of at most 0 braking fully; the result is clamped to ``[-brake, accel]`` and never
    reverses (``a >= -v / dt``).  A standing vehicle may start again: the samples continue to ``n_steps``
    (``stop_step`` is always ``n_steps``).

    Returns ``(samples (N, n_steps, 5), stop_step (N,), friction_ok (N,))`` as :func:`brake_rollout`.
    """
    rear, vertex = lane_start(states, lane, lane_pts, lane_off, rear_offset)
    out, _, friction = follow_chunk(rear, vertex, time_step, lane, lane_pts, lane_off, lane_arc, lane_vmax,
                                    lane_dead_end, row_of, row_base, offsets, polys, counts, centres, radii, piece_vel,
                                    dt, n_steps, substeps, rear_offset, bounds, lookahead_time, lookahead_min, accel,
                                    comfort, headway, min_gap, speedup, brake, length, width, corridor)
    return out, np.full(states.shape[0], n_steps, dtype=np.int64), friction


@njit(cache=True, nogil=True)
def follow_chunk(rear, vertex, time_step, lane, lane_pts, lane_off, lane_arc, lane_vmax, lane_dead_end, row_of,
                 row_base, offsets, polys, counts, centres, radii, piece_vel, dt, n_steps, substeps, rear_offset,
                 bounds, lookahead_time, lookahead_min, accel, comfort, headway, min_gap, speedup, brake, length,
                 width, corridor):
    """The next ``n_steps`` samples of :func:`follow_rollout`, the first at ``time_step`` + 1, from the rollout
    states ``rear``, ``vertex`` (:func:`lane_start`; advanced in place, so that chunks in sequence give the
    samples of one rollout): ``(samples (N, n_steps, 5), -1 (N,): it never stops for good, friction_ok over the
    chunk (N,))``."""
    b = _bounds_tuple(bounds)
    n = rear.shape[0]
    out = np.empty((n, n_steps, 5))
    stop = np.full(n, -1, dtype=np.int64)
    friction = np.ones(n, dtype=np.bool_)
    h = dt / substeps
    l_wb = bounds[B_WHEELBASE]
    a_max = bounds[B_A_MAX]
    root = 2.0 * math.sqrt(accel * comfort)
    for i in range(n):
        x, y, d, v, p, v_start = rear[i, 0], rear[i, 1], rear[i, 2], rear[i, 3], rear[i, 4], rear[i, 5]
        k = vertex[i]
        l0, l1 = lane_off[lane[i]], lane_off[lane[i] + 1]
        for j in range(n_steps):
            ts = time_step + j
            r = ts - row_base
            row = row_of[r] if 0 <= r < row_of.shape[0] else -1
            cx = x + rear_offset * math.cos(p)
            cy = y + rear_offset * math.sin(p)
            gap, v_l, found = 1e300, 0.0, False
            if row >= 0:
                gap, v_l, found = lane_leader(cx, cy, k, l0, l1, lane_pts, lane_arc, lane_dead_end[lane[i]],
                                              offsets[row], offsets[row + 1], polys, counts, centres, radii,
                                              piece_vel, 30.0 + 4.0 * v, length, width, corridor)
            v0 = max(v_start, v_l + speedup) if found else v_start
            v0 = min(v0, lane_vmax[k])
            if v0 > 1e-3:
                a = accel * (1.0 - (v / v0) ** 4)
            else:
                a = -brake
            if found:
                if gap <= 0.0:
                    a = -brake
                else:
                    s_star = min_gap + max(0.0, v * headway + v * (v - v_l) / root)
                    a -= accel * (s_star / gap) ** 2
            a = min(max(a, -brake), accel)
            a = max(a, -v / dt)
            if v > STANDSTILL or a > 0.0:
                x, y, d, v, p, k, ok = _pursuit_step(x, y, d, v, p, k, a, lane_pts, l1, dt, h, substeps, l_wb,
                                                     a_max, lookahead_time, lookahead_min, b)
                if not ok:
                    friction[i] = False
            _store(out, i, j, x, y, d, v, p, rear_offset)
        rear[i, 0], rear[i, 1], rear[i, 2], rear[i, 3], rear[i, 4] = x, y, d, v, p
        vertex[i] = k
    return out, stop, friction


@njit(cache=True)
def lanes_aligned(real, state, lane, lane_off, lane_pts):
    """bool (H,): whether the polyline ``lane[h]`` (-1: none, False) runs within 45 degrees of the heading of the
    state ``real[state[h]]`` (N, 5) at its segment from the vertex nearest the state's centre (the last segment
    when that is the last vertex)."""
    out = np.zeros(state.shape[0], dtype=np.bool_)
    limit = math.sqrt(0.5)
    for h in range(state.shape[0]):
        ln = lane[h]
        if ln < 0:
            continue
        a, b = lane_off[ln], lane_off[ln + 1]
        if b - a < 2:
            continue
        i = state[h]
        k = _nearest_vertex(real[i, 0], real[i, 1], lane_pts, a, b)
        k = min(k, b - 2)
        dx = lane_pts[k + 1, 0] - lane_pts[k, 0]
        dy = lane_pts[k + 1, 1] - lane_pts[k, 1]
        out[h] = math.cos(math.atan2(dy, dx) - real[i, 4]) >= limit
    return out


@njit(cache=True)
def brake_reachable(v, arc, decel):
    """The speed profile ``v`` (P,) at arc lengths ``arc`` lowered so that braking at ``decel`` from every point
    reaches every later point's speed (a new array)."""
    out = v.copy()
    for i in range(len(out) - 2, -1, -1):
        out[i] = min(out[i], math.sqrt(out[i + 1] ** 2 + 2.0 * decel * (arc[i + 1] - arc[i])))
    return out
