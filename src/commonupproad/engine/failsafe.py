"""Fail-safe terminal states: braking to a standstill stays safe against the known predictions.

A KS state at scenario time step ``ts`` is *fail-safe* when the fail-safe
manoeuvre from it -- full braking with deceleration ``brake`` and the steering
angle held (steering rate 0; the vehicle follows its current arc, it does not
follow the lane), the last step braking just enough to stop exactly -- is

* on the road and collision-free at every scenario time step ``ts + 1, ...``
  until the standstill (the game's own offroad / collide predicates: the ego
  rectangle inside the drivable area, SAT against every obstacle's occupancy
  at that step), and within the friction circle;
* and, standing still, collision-free at every time step after it up to
  ``until`` (by default the last time step of any obstacle prediction; after
  it no obstacle is known, so nothing is assumed or checked beyond it).

The obstacles replay their predictions: they do not react.  ``rear_end``
says what a replayed *follower* running into the braking or stopped ego means:

* ``"strict"`` (default): every overlap counts, followers too -- the model
  CommonRoad's checker judges by;
* ``"follower"`` (an explicit assumption; plans made under it get the verdict
  ``safe_under_assumption``, never a plain "safe"): nothing -- a vehicle whose *first contact* with
  the ego comes from behind in the ego's lane (heading within 45 degrees,
  centre behind the ego's centre and laterally within one ego width of it) is
  responsible for keeping its distance, as in Pek & Althoff's fail-safe
  planning and RSS; its later overlaps (a replayed follower drives on through
  the ego) are its responsibility too; every other overlap counts.

Every collision test of the fail-safe check goes through one method,
:meth:`FailSafe.collide_rows`.  In a continuous-time game (``options.time ==
"continuous"``) with the strict rule, the manoeuvre is also checked between
its samples: the swept area of each braking step (chord-deviation bound of KS
braking, ``geometry.chord``) and of the standing ego against the obstacles'
swept occupancies and the road (:meth:`FailSafe.swept_unsafe`); under the
follower rule it is checked at the samples only.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from .._threads import in_slices
from ..errors import InputError
from ..game.timed_game import TimedGame
from ._failsafe_kernels import brake_reachable, brake_rollout, collide_not_from_behind, follow_rollout, track_rollout

REAR_END = ("strict", "follower")

#: RK4 substeps per scenario time step of the braking rollout
SUBSTEPS = 4
#: a lane-following rollout of at least this many states runs on slices of them on several threads (each state
#: is rolled out over up to the predictions' end: tens of microseconds per state)
ROLLOUT_SLICE_ROWS = 64
#: the lane manoeuvres are rolled out and checked in chunks of these many time steps (the last one repeated):
#: most states that fail, fail early
ROLLOUT_CHUNKS = (4, 8, 16, 32, 64)
#: default fail-safe deceleration as a fraction of the vehicle's a_max (the rest of the friction circle
#: is left for the held steering angle's lateral acceleration)
BRAKE_FRACTION = 0.8
#: the manoeuvre library, tried in this order for a state until one is safe (``FailSafe(manoeuvres=...)``):
#: ``brake`` -- brake, steering held (always first); ``lane_brake`` -- follow the own lane (pure pursuit on its
#: centre line) and brake; ``lane_keep`` -- follow the own lane at the current speed up to the end of the
#: predictions; ``change_brake`` / ``change_keep`` -- change to an adjacent same-direction lane, then brake /
#: keep the speed; ``lane_gentle`` -- follow the own lane braking with ``GENTLE`` m/s^2; ``lane_follow`` /
#: ``change_follow`` -- follow the own / an adjacent lane *with the traffic* up to the end of the predictions (the
#: intelligent driver model behind the nearest obstacle ahead in the lane, the lane's curve speed as the cap)
MANOEUVRES = ("brake", "lane_brake", "lane_keep", "change_brake", "change_keep", "lane_gentle", "lane_follow",
              "change_follow")
#: the gentle deceleration of ``lane_gentle`` (m/s^2)
GENTLE = 3.0
#: pure pursuit: look-ahead distance max(LOOKAHEAD_MIN, LOOKAHEAD_TIME v)
LOOKAHEAD_TIME, LOOKAHEAD_MIN = 1.0, 6.0
#: lanes are followed along this many metres of lanelet successors
LANE_LENGTH = 400.0
#: ``*_follow``: the intelligent driver model's acceleration (m/s^2), comfortable deceleration (m/s^2), time
#: headway (s), standstill gap (m) and the desired speed's margin above a leader's speed (m/s; without a leader the
#: desired speed is the start speed); the braking is capped by the fail-safe deceleration
FOLLOW_ACCEL, FOLLOW_COMFORT, FOLLOW_HEADWAY, FOLLOW_GAP, FOLLOW_SPEEDUP = 2.5, 3.0, 1.0, 2.0, 5.0
#: ``*_follow`` applies only where the predictions end within this many seconds (its leader search at every step
#: up to their end makes a longer one costly: DEU_Hhr's predictions last 178 s)
FOLLOW_SECONDS = 30.0
#: ``*_follow``: an obstacle is in the lane when it reaches within half the ego's width plus this (m) of the centre line
FOLLOW_CORRIDOR = 0.3
#: ``*_follow``: the lane's curve speed keeps this lateral acceleration (m/s^2) on its curvature and slows down
#: for curves ahead at ``CURVE_DECEL`` m/s^2
CURVE_LATERAL, CURVE_DECEL = 4.0, 3.0


def default_brake(vehicle) -> float:
    """The default fail-safe deceleration (m/s^2): ``BRAKE_FRACTION`` of the vehicle model's ``a_max``."""
    return BRAKE_FRACTION * float(vehicle.a_max)


@dataclass(frozen=True, eq=False)
class Manoeuvre:
    """One fail-safe manoeuvre at dt resolution: KS centre states, the first at ``time_step + 1``."""

    time_step: int  # the time step of the state it starts from
    states: np.ndarray  # (S, 5): x, y, delta, v, psi up to and including the standstill (or the predictions' end)
    safe: bool
    kind: str = "brake"  # which manoeuvre of MANOEUVRES


class FailSafe:
    """The fail-safe check of one game; ``game.predicates`` must cover every time step it is asked about."""

    def __init__(self, game: TimedGame, brake: Optional[float] = None, until: Optional[int] = None,
                 rear_end: str = "strict", manoeuvres: tuple[str, ...] = ("brake",)):
        if rear_end not in REAR_END:
            raise InputError(f"unknown rear-end rule {rear_end!r} (known: {', '.join(REAR_END)})")
        if rear_end == "follower" and game.options.collision != "exact":
            raise InputError("the follower rule of the fail-safe check needs --collision exact")
        self.rear_end = rear_end
        bad = [m for m in manoeuvres if m not in MANOEUVRES]
        if bad or not manoeuvres or manoeuvres[0] != "brake":
            raise InputError(f"fail-safe manoeuvres must start with 'brake' and be among {', '.join(MANOEUVRES)} "
                             f"(got {', '.join(manoeuvres) or 'none'})")
        self.manoeuvres = tuple(manoeuvres)
        self._lanes: Optional[LaneSet] = None
        self._traffic: Optional[tuple] = None
        if game.dynamics.kind != "ks":
            raise InputError(f"the fail-safe check needs the KS model (the preset uses {game.dynamics.kind!r})")
        if game.opponents.count:
            raise InputError("the fail-safe check needs replayed obstacles (--opponents replay)")
        veh = game.task.ego.vehicle
        self.brake = float(brake) if brake is not None else default_brake(veh)
        if not (0 < self.brake <= veh.a_max):
            raise InputError(f"fail-safe deceleration must be in (0, {veh.a_max:g}] m/s^2 (got {self.brake:g})")
        self.game = game
        self.dt = game.task.dt
        self.rear = veh.b
        self.bounds = game.dynamics.bounds
        self.predicates = game.predicates
        self.table_steps = set(int(t) for t in game.predicates.table.time_steps)
        self.last_step = max(self.table_steps)
        self._headings: dict[int, np.ndarray] = {}
        self._obstacles = {o.id: o for o in game.task.dynamic_obstacles}
        veh_ = game.task.ego.vehicle
        self.length, self.width = veh_.length, veh_.width
        self.margin = float(game.options.safety_margin)
        self.until = min(int(until if until is not None else game.task.prediction_horizon), self.last_step)
        ids = np.asarray(self.predicates.table.obstacle_ids, dtype=np.int64)
        known, self._piece_obstacle = np.unique(ids, return_inverse=True) if len(ids) else (ids, ids)
        self._piece_obstacle = np.ascontiguousarray(self._piece_obstacle, dtype=np.int64)
        self._n_obstacles = max(len(known), 1)
        #: between the samples too (continuous-time games, strict rule)
        self.continuous = rear_end == "strict" and getattr(self.predicates, "swept", None) is not None

    def identity(self) -> tuple:
        """What this check's verdicts depend on beyond the states asked about: equal identities, equal verdicts
        (the obstacle tables' content per time step is the task's)."""
        import dataclasses

        return (self.brake, self.until, self.last_step, self.rear_end, self.manoeuvres,
                dataclasses.replace(self.game.options, horizon=None))

    def steps_to_stop(self, v: float) -> int:
        return int(math.ceil(max(v, 0.0) / (self.brake * self.dt) - 1e-9)) + 1

    def rollout(self, real: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Braking samples (N, S, 5), stop index (N,), friction ok (N,) of real KS centre states (N, 5)."""
        real = np.ascontiguousarray(np.atleast_2d(real), dtype=float)
        n_steps = self.steps_to_stop(float(real[:, 3].max()) if len(real) else 0.0)
        return brake_rollout(real, self.brake, self.dt, n_steps, SUBSTEPS, self.rear, self.bounds)

    def check(self, real: np.ndarray, time_step: int) -> np.ndarray:
        """bool (N,): which real KS centre states (N, 5) at ``time_step`` are fail-safe: one manoeuvre of the
        library (``self.manoeuvres``, in order; later ones only for the states the earlier ones fail) is safe."""
        return self.check_kinds(real, time_step)[0]

    def check_kinds(self, real: np.ndarray, time_step: int) -> tuple[np.ndarray, np.ndarray]:
        """(fail-safe (N,), index into ``self.manoeuvres`` of the first safe manoeuvre or -1 (N,))."""
        real = np.ascontiguousarray(np.atleast_2d(real), dtype=float)
        n = len(real)
        kind = np.full(n, -1, dtype=np.int64)
        if n == 0:
            return np.zeros(0, dtype=bool), kind
        lanes_of: dict[bool, tuple[np.ndarray, np.ndarray]] = {}  # own: the (state, lane) pairs of all states
        for k, name in enumerate(self.manoeuvres):
            rows = np.flatnonzero(kind < 0)
            if len(rows) == 0:
                break
            pairs = None
            if name != "brake":  # the lane candidates of all states, found once, restricted to ``rows``
                own = name.startswith("lane_")
                if own not in lanes_of:
                    lanes_of[own] = self.lanes.candidates(real, own=own)
                pairs = _restrict(*lanes_of[own], rows, n)
            if name == "brake":
                rows, samples, stop, friction = self.rollout_kind(name, real[rows], time_step, rows)
                if len(rows) == 0:
                    continue
                ok = self._safe_samples(samples, stop, friction, time_step, real[rows], name)
            else:  # rolled out in chunks: a state's rollout ends where it is found unsafe
                idx, n_steps, roll = self._lane_roller(name, real[rows], time_step, pairs)
                if len(idx) == 0:
                    continue
                rows = rows[idx]
                ok = self._safe_run(len(rows), n_steps, roll, None, time_step, real[rows], name)
            kind[rows[ok & (kind[rows] < 0)]] = k
        return kind >= 0, kind

    def rollout_kind(self, name: str, real: np.ndarray, time_step: int, rows: Optional[np.ndarray] = None,
                     pairs: Optional[tuple[np.ndarray, np.ndarray]] = None):
        """Samples of manoeuvre ``name`` from real states (N, 5): (rows it applies to -- the states with a lane
        to follow; a state with several lanes appears once per lane --, samples, stop, friction).  ``pairs``:
        the states' (index, lane) candidates (:meth:`LaneSet.candidates`) when already known."""
        rows = np.arange(len(real)) if rows is None else np.asarray(rows)
        if name == "brake":
            samples, stop, friction = self.rollout(real)
            return rows, samples, stop, friction
        idx, n_steps, roll = self._lane_roller(name, real, time_step, pairs)
        if len(idx) == 0:
            return idx, np.zeros((0, 1, 5)), np.zeros(0, dtype=np.int64), np.zeros(0, dtype=bool)
        samples, stop, friction = roll(np.arange(len(idx)), 0, n_steps)
        return rows[idx], samples, np.where(stop < 0, n_steps, stop), friction

    def _lane_roller(self, name: str, real: np.ndarray, time_step: int,
                     pairs: Optional[tuple[np.ndarray, np.ndarray]] = None):
        """A lane manoeuvre's rollout from real states (N, 5), to be taken in chunks of time steps: (the (state,
        lane) pairs' state indices (M,), its time steps, ``roll(live, j0, j1)``).  ``roll`` gives the samples
        ``j0 .. j1 - 1`` of the pairs ``live`` (increasing; each pair's chunks in order, from 0): (samples (L,
        j1 - j0, 5), its first sample at a standstill in the chunk or -1 (L,), friction over the chunk (L,))."""
        from ._failsafe_kernels import follow_chunk, lane_start, track_chunk

        lanes = self.lanes
        none = (np.zeros(0, dtype=np.int64), 0, None)
        idx, lane = lanes.candidates(real, own=name.startswith("lane_")) if pairs is None else pairs
        if len(idx) == 0:
            return none
        sub = np.ascontiguousarray(real[idx])
        rear, vertex = lane_start(sub, lane, lanes.points, lanes.offsets, self.rear)
        if name.endswith("_follow"):
            n_steps = self.until - int(time_step)
            if n_steps < 1 or n_steps * self.dt > FOLLOW_SECONDS:
                return none
            row_of, row_base, vel = self.traffic
            t = self.predicates.table
            tail = (lanes.arc, lanes.vmax, lanes.dead_end, row_of, row_base, t.offsets, t.polys, t.counts, t.centres,
                    t.radii, vel, self.dt)
            tail2 = (SUBSTEPS, self.rear, self.bounds, LOOKAHEAD_TIME, LOOKAHEAD_MIN, FOLLOW_ACCEL, FOLLOW_COMFORT,
                     FOLLOW_HEADWAY, FOLLOW_GAP, FOLLOW_SPEEDUP, self.brake, self.length, self.width, FOLLOW_CORRIDOR)
            ts0 = int(time_step)

            def chunk(r, k, ln, j0, m):
                return follow_chunk(r, k, ts0 + j0, ln, lanes.points, lanes.offsets, *tail, m, *tail2)
        else:
            if name.endswith("_keep"):
                n_steps = self.until - int(time_step)
                if n_steps < 1:  # nothing is known beyond the predictions: only a standstill counts there
                    return none
                decel = 0.0
            else:
                decel = GENTLE if name == "lane_gentle" else self.brake
                n_steps = int(math.ceil(max(float(sub[:, 3].max()), 0.0) / (decel * self.dt) - 1e-9)) + 1

            def chunk(r, k, ln, j0, m):
                return track_chunk(r, k, ln, lanes.points, lanes.offsets, decel, self.dt, m, SUBSTEPS, self.rear,
                                   self.bounds, LOOKAHEAD_TIME, LOOKAHEAD_MIN)

        def roll(live: np.ndarray, j0: int, j1: int):
            r, k = rear[live], vertex[live]  # copies: the chunk advances them, then they are stored back

            def part(r_, k_, ln_):
                return chunk(r_, k_, ln_, j0, j1 - j0)

            out = in_slices(part, (r, k, lane[live]), min_rows=ROLLOUT_SLICE_ROWS)
            rear[live], vertex[live] = r, k
            return out

        return idx, n_steps, roll

    @property
    def traffic(self) -> tuple[np.ndarray, int, np.ndarray]:
        """(row of the obstacle table per time step from ``row_base`` (-1: none), row_base, velocity (P, 2) of
        every piece: its obstacle's displacement to the next tabled step (or from the previous one) per second)."""
        if self._traffic is None:
            table = self.predicates.table
            steps = np.asarray(table.time_steps, dtype=np.int64)
            base = int(steps.min()) if len(steps) else 0
            row_of = np.full(int(steps.max()) - base + 1 if len(steps) else 1, -1, dtype=np.int64)
            row_of[steps - base] = np.arange(len(steps))
            n_rows, n_obs = len(steps), self._n_obstacles
            piece_row = np.repeat(np.arange(n_rows), np.diff(np.asarray(table.offsets)))
            key = piece_row * n_obs + self._piece_obstacle
            total = np.zeros((n_rows * n_obs, 2))
            count = np.zeros(n_rows * n_obs)
            np.add.at(total, key, np.asarray(table.centres))
            np.add.at(count, key, 1.0)
            centre = total / np.maximum(count, 1.0)[:, None]
            present = count > 0
            vel = np.zeros((len(key), 2))
            done = np.zeros(len(key), dtype=bool)
            for sign in (1, -1):  # a forward difference where the next tabled step has the obstacle, else backward
                r = piece_row + sign
                ok = (r >= 0) & (r < n_rows)
                r = np.where(ok, r, 0)
                other = r * n_obs + self._piece_obstacle
                ok &= present[other] & ~done
                span = np.maximum(np.abs(steps[r] - steps[piece_row]), 1) * self.dt
                vel[ok] = ((centre[other] - centre[key]) * sign / span[:, None])[ok]
                done |= ok
            self._traffic = (row_of, base, np.ascontiguousarray(vel))
        return self._traffic

    @property
    def lanes(self) -> "LaneSet":
        if self._lanes is None:
            self._lanes = LaneSet.from_road(self.game.task.road)
        return self._lanes

    def inputs_bound(self, name: str) -> tuple[float, float]:
        """(|acceleration|, |steering rate|) that bound manoeuvre ``name``'s inputs (for the swept-area check)."""
        if name == "brake":
            return self.brake, 0.0
        steer = float(max(abs(self.bounds[3]), abs(self.bounds[4])))  # B_STEERING_RATE_MIN / _MAX
        if name.endswith("_keep"):
            return 0.0, steer
        if name.endswith("_follow"):
            return max(FOLLOW_ACCEL, self.brake), steer
        return (GENTLE if name == "lane_gentle" else self.brake), steer

    def _safe_samples(self, samples: np.ndarray, stop: np.ndarray, friction: np.ndarray, time_step: int,
                      start: Optional[np.ndarray] = None, name: str = "brake") -> np.ndarray:
        """bool (N,): manoeuvre samples (N, S, 5) from ``time_step`` stay on the road, collision-free and within the
        friction circle at every time step up to the standstill (``stop``), and standing still up to ``until`` --
        or up to a sample that satisfies the planning problem's goal (CommonRoad's goal check: the plan, and its
        obligation, end there, as they do for the committed trajectory).  ``start`` (N, 5): the states the
        samples start from, and ``name`` the manoeuvre (its input bounds), for the check between the samples of a
        continuous-time game."""
        def roll(live, j0, j1):
            return samples[live, j0:j1], np.where(stop[live] < j1, stop[live], -1), np.ones(len(live), dtype=bool)

        return self._safe_run(len(stop), samples.shape[1], roll, np.asarray(friction, dtype=bool), time_step,
                              start, name, chunks=(samples.shape[1],))

    def _safe_run(self, n: int, n_steps: int, roll, friction: Optional[np.ndarray], time_step: int,
                  start: Optional[np.ndarray], name: str, chunks: Optional[tuple] = None) -> np.ndarray:
        """:meth:`_safe_samples` of ``n`` manoeuvres of ``n_steps`` samples given in chunks by ``roll(live, j0,
        j1)`` (:meth:`_lane_roller`; ``friction``: over the whole rollout when known before, else None).  The chunks
        take the lengths ``chunks`` (default :data:`ROLLOUT_CHUNKS`; the last one repeated): a manoeuvre found unsafe in a chunk is not rolled
        out further, and the verdicts equal those of the whole rollout."""
        chunks = ROLLOUT_CHUNKS if chunks is None else chunks
        ok = np.ones(n, dtype=bool) if friction is None else friction.copy()
        accel, steer = self.inputs_bound(name)
        done = np.zeros(n, dtype=bool)  # reached the goal safely: nothing more to check
        followed = np.zeros((n, self._n_obstacles), dtype=bool)  # first contact was from behind
        stop = np.full(n, n_steps, dtype=np.int64)
        last = np.zeros((n, 5)) if start is None else np.array(start, dtype=float)  # each one's latest sample
        pos = np.full(n, -1, dtype=np.int64)
        pred = self.predicates
        goal = self.game.task.goal
        j0, c, checking = 0, 0, True
        while j0 < n_steps and checking:
            j1 = min(n_steps, j0 + int(chunks[min(c, len(chunks) - 1)]))
            c += 1
            live = np.flatnonzero(ok)  # rolled on: the goal's too (their friction circle still counts)
            if len(live) == 0:
                break
            samp, st, fr = roll(live, j0, j1)
            ok[live[~fr]] = False
            new = (st >= 0) & (stop[live] == n_steps)
            stop[live[new]] = j0 + st[new]
            before = last[live]
            last[live] = samp[:, -1]
            pos[live] = np.arange(len(live))
            for j in range(j0, j1):
                ts = time_step + j + 1
                moving = np.flatnonzero(ok & ~done & (stop >= j))  # the sample at which it stops is still checked
                if len(moving) == 0:
                    checking = False
                    break
                if ts > self.last_step:  # beyond the obstacle table: not known to be safe
                    ok[moving] = False
                    checking = False
                    break
                at = pos[moving]
                s = samp[at, j - j0]
                x, y, th = (np.ascontiguousarray(s[:, c_]) for c_ in (0, 1, 4))
                corners = pred.corners(x, y, th)
                if self.continuous:
                    prev = before[at] if j == j0 else samp[at, j - j0 - 1]
                    bad = self.swept_unsafe(prev, s, ts - 1, accel, steer)
                else:
                    bad = pred.offroad(corners) | self.collide_rows(x, y, th, corners, ts, followed, moving)
                ok[moving[bad]] = False
                done[moving[~bad & goal.reached_many(ts, x, y, th, s[:, 3])]] = True
            j0 = j1
        rest = np.flatnonzero(ok & ~done)
        if len(rest):
            final = last[rest]
            x, y, th = (np.ascontiguousarray(final[:, c_]) for c_ in (0, 1, 4))
            corners = pred.corners(x, y, th)
            first_still = time_step + stop[rest] + 2  # the first step after the stopping sample
            v0 = np.zeros(len(rest))
            for ts in range(int(first_still.min()), self.until + 1):
                alive = np.flatnonzero(ok[rest] & ~done[rest] & (first_still <= ts))
                if len(alive) == 0:
                    if not (ok[rest] & ~done[rest]).any():
                        break
                    continue
                if self.continuous:  # standing: its swept area is its rectangle (on the road since the stop)
                    col = self.swept_collide_still(corners[alive], ts - 1)
                else:
                    col = self.collide_rows(x[alive], y[alive], th[alive], corners[alive], ts, followed, rest[alive])
                ok[rest[alive[col]]] = False
                there = ~col & goal.reached_many(ts, x[alive], y[alive], th[alive], v0[alive])
                done[rest[alive[there]]] = True
        return ok

    def swept_unsafe(self, before: np.ndarray, after: np.ndarray, ts: int, accel: Optional[float] = None,
                     steer_rate: float = 0.0) -> np.ndarray:
        """bool (N,): the ego's swept area from real KS centre states ``before`` to ``after`` (N, 5) over
        [ts, ts + 1] under inputs bounded by ``accel`` (default: the braking deceleration) and ``steer_rate`` leaves
        the road or meets an obstacle's swept occupancy (continuous-time games)."""
        pred = self.predicates
        c0 = pred.corners(*(np.ascontiguousarray(before[:, c]) for c in (0, 1, 4)))
        c1 = pred.corners(*(np.ascontiguousarray(after[:, c]) for c in (0, 1, 4)))
        e = self.chord_slack(before, after, self.brake if accel is None else accel, steer_rate)
        off, col = pred.swept_unsafe(c0, c1, e, ts)
        return off | col

    def swept_collide_still(self, corners: np.ndarray, ts: int) -> np.ndarray:
        """bool (N,): the standing ego's rectangles ``corners`` (N, 4, 2) meet an obstacle's swept occupancy over
        [ts, ts + 1] (grown by the rounding and RK4 slack, as a swept area of no motion)."""
        from ..geometry.chord import RK4_SLACK, rounding_slack

        o = self.game.options
        pad = np.ascontiguousarray(np.concatenate([corners, np.repeat(corners[:, -1:], 4, axis=1)], axis=1))
        slack = rounding_slack(o.position_resolution, o.angle_resolution, self.length, self.width) + RK4_SLACK
        return self.predicates.swept.collide(pad, np.full(len(corners), 4), np.full(len(corners), slack), ts,
                                             self.margin)

    def collide(self, x, y, th, corners, ts: int) -> np.ndarray:
        """bool (N,): ego rectangles collide at ``ts`` (first contacts by followers from behind excepted by the
        ``follower`` rule; no earlier contact is known to this call)."""
        followed = np.zeros((len(x), self._n_obstacles), dtype=bool)
        return self.collide_rows(x, y, th, corners, ts, followed, np.arange(len(x)))

    def collide_rows(self, x, y, th, corners, ts: int, followed: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """bool (N,): the fail-safe check's one collision test of ego samples at ``ts`` against every obstacle.

        ``rows`` index the samples' records in ``followed`` (M, K), which holds, per sample and obstacle, whether
        its first contact was from behind (only the ``follower`` rule reads and writes it)."""
        if self.rear_end == "strict":
            return self.predicates.collide_obstacles(x, y, th, corners, ts)
        table = self.predicates.table
        r = table.row(ts)
        a, b = int(table.offsets[r]), int(table.offsets[r + 1])
        if a == b:
            return np.zeros(len(x), dtype=bool)
        poses = np.ascontiguousarray(np.stack([x, y, th], axis=1), dtype=float)
        return collide_not_from_behind(np.ascontiguousarray(corners), poses, table.polys[a:b], table.counts[a:b],
                                       table.centres[a:b], table.radii[a:b], self._heading_row(ts, a, b),
                                       self._piece_obstacle[a:b], followed,
                                       np.ascontiguousarray(rows, dtype=np.int64), self.length, self.width,
                                       self.margin)

    def _heading_row(self, ts: int, a: int, b: int) -> np.ndarray:
        row = self._headings.get(ts)
        if row is None:
            row = np.full(b - a, np.nan)
            for p, oid in enumerate(self.predicates.table.obstacle_ids[a:b]):
                o = self._obstacles.get(int(oid))
                shape = o.occupancy_at(ts) if o is not None else None
                if shape is not None and hasattr(shape, "orientation"):
                    row[p] = float(shape.orientation)
            self._headings[ts] = row
        return row

    def first_violation(self, states: np.ndarray, time_steps: np.ndarray, start: Optional[np.ndarray] = None,
                        inputs: Optional[np.ndarray] = None) -> Optional[tuple[int, str]]:
        """The first of committed real KS states (T, 5) at consecutive ``time_steps`` that leaves the road or
        overlaps any obstacle (every obstacle, followers too, whatever the rule): (time step, what), or None.

        In a continuous-time game, given ``start`` -- the real state (5,) one time step before the first --, the
        motion between the samples is checked too, with the game's kernels and bounds: the swept area from each
        state to the next (KS chord-deviation bound of the step with ``inputs`` (T, 2), bounds on |acceleration|
        and |steering rate| over the step ending at each state -- by default the vehicle's largest --, plus the
        fixed-point rounding and RK4 slack) against the obstacles' swept occupancies and the road.  A violation
        between two samples is reported at the time step that ends its interval."""
        states = np.ascontiguousarray(np.atleast_2d(states), dtype=float)
        steps = np.asarray(time_steps, dtype=np.int64)
        pred = self.predicates
        swept = start is not None and getattr(pred, "swept", None) is not None
        if swept:
            if inputs is None:
                inputs = np.tile(self.largest_inputs(), (len(states), 1))
            inputs = np.abs(np.asarray(inputs, dtype=float).reshape(len(states), 2))
            before = np.vstack([np.asarray(start, dtype=float)[None, :], states[:-1]])
        for i, ts in enumerate(steps):
            s = states[i: i + 1]
            x, y, th = (np.ascontiguousarray(s[:, c]) for c in (0, 1, 4))
            corners = pred.corners(x, y, th)
            if bool(pred.offroad(corners)[0]):
                return int(ts), "the ego leaves the drivable area"
            if int(ts) in self.table_steps and bool(pred.collide_obstacles(x, y, th, corners, int(ts))[0]):
                return int(ts), "the ego overlaps " + self.obstacle_at(float(x[0]), float(y[0]), float(th[0]), int(ts))
            if not swept or (i > 0 and int(steps[i - 1]) != int(ts) - 1):
                continue
            what = self.swept_violation(before[i: i + 1], s, int(ts) - 1, float(inputs[i, 0]), float(inputs[i, 1]))
            if what is not None:
                return int(ts), f"between time steps {int(ts) - 1} and {int(ts)} the ego's swept area {what}"
        return None

    def largest_inputs(self) -> np.ndarray:
        """(|acceleration|, |steering rate|): the vehicle model's largest inputs (KS: a_max and the steering
        rate bounds)."""
        return np.array([float(self.game.task.ego.vehicle.a_max),
                         float(max(abs(self.bounds[3]), abs(self.bounds[4])))])

    def swept_violation(self, before: np.ndarray, after: np.ndarray, ts: int, accel: float,
                        steer_rate: float) -> Optional[str]:
        """What the ego's swept area from the real KS state ``before`` to ``after`` (each (1, 5)) over
        [ts, ts + 1] meets (:meth:`swept_unsafe`, the game's check): "leaves the drivable area", "meets
        obstacle 5" (the obstacles whose swept occupancy it meets, one swept piece at a time), or None."""
        pred = self.predicates
        known = ts in pred.swept.rows  # else no obstacle is known over the interval: the road only
        off, col = self._swept_flags(before, after, ts if known else None, accel, steer_rate)
        if off:
            return "leaves the drivable area"
        if not col:
            return None
        from ..geometry.swept import swept_collide, swept_hulls

        c0 = pred.corners(*(np.ascontiguousarray(before[:, c]) for c in (0, 1, 4)))
        c1 = pred.corners(*(np.ascontiguousarray(after[:, c]) for c in (0, 1, 4)))
        hull, k = swept_hulls(np.ascontiguousarray(c0), np.ascontiguousarray(c1))
        e = self.chord_slack(before, after, accel, steer_rate)
        table = pred.swept
        r = table.rows[int(ts)]
        a, b = int(table.offsets[r]), int(table.offsets[r + 1])
        static = {o.id for o in self.game.task.static_obstacles}
        hit: list[str] = []
        for j in range(a, b):
            if swept_collide(hull, k, e, table.polys[j: j + 1], table.counts[j: j + 1], table.inflate[j: j + 1],
                             float(self.margin))[0]:
                oid = int(table.obstacle_ids[j])
                name = f"static obstacle {oid}" if oid in static else f"obstacle {oid}"
                if name not in hit:
                    hit.append(name)
        return "meets " + (", ".join(hit) or "an obstacle") + "'s swept occupancy"

    def chord_slack(self, before: np.ndarray, after: np.ndarray, accel: float, steer_rate: float) -> np.ndarray:
        """(N,) the inflation of the ego's swept areas from ``before`` to ``after`` (N, 5): the KS chord-deviation
        bound under inputs bounded by ``accel`` and ``steer_rate``, plus the fixed-point rounding and RK4 slack
        (as the game's ``KSDynamics.chord_bounds``)."""
        from ..geometry.chord import RK4_SLACK, ks_chord_bound, rear_axle_reach, rounding_slack

        o = self.game.options
        e = ks_chord_bound(before[:, 3], after[:, 3], before[:, 2], after[:, 2], accel, steer_rate, self.dt,
                           self.bounds[0], rear_axle_reach(self.length, self.width, self.rear))
        return np.ascontiguousarray(e + rounding_slack(o.position_resolution, o.angle_resolution, self.length,
                                                       self.width) + RK4_SLACK, dtype=float)

    def _swept_flags(self, before, after, ts, accel, steer_rate) -> tuple[bool, bool]:
        pred = self.predicates
        c0 = pred.corners(*(np.ascontiguousarray(before[:, c]) for c in (0, 1, 4)))
        c1 = pred.corners(*(np.ascontiguousarray(after[:, c]) for c in (0, 1, 4)))
        off, col = pred.swept_unsafe(c0, c1, self.chord_slack(before, after, accel, steer_rate), ts)
        return bool(off[0]), bool(col[0])

    def obstacle_at(self, x: float, y: float, th: float, ts: int) -> str:
        """Which obstacles' occupancies at ``ts`` the ego rectangle at (x, y, th) meets (shapely), as text."""
        from ..scenario.shapes import Rectangle

        ego = Rectangle(self.length, self.width, (x, y), th).shapely.buffer(self.margin)
        hit = []
        task = self.game.task
        for o in task.static_obstacles:
            if ego.intersects(o.shape.shapely):
                hit.append(f"static obstacle {o.id}")
        for o in task.dynamic_obstacles:
            shape = o.occupancy_at(ts)
            if shape is not None and ego.intersects(shape.shapely):
                hit.append(f"obstacle {o.id}")
        return ", ".join(hit) or "an obstacle"

    def check_fixed(self, q: np.ndarray, time_step: int) -> np.ndarray:
        """:meth:`check` on fixed-point game states (N, D)."""
        return self.check(self.game.ego_real(np.atleast_2d(q)), time_step)

    def manoeuvre(self, real: np.ndarray, time_step: int) -> Manoeuvre:
        """The fail-safe manoeuvre from one real state (5,): the first safe one of the library, cut at the
        standstill, and whether it is safe (if none is, the braking manoeuvre, not safe)."""
        real = np.asarray(real, dtype=float)[None, :]
        for name in self.manoeuvres:
            _, samples, stop, friction = self.rollout_kind(name, real, time_step)
            if len(samples) == 0:
                continue
            ok = self._safe_samples(samples, stop, friction, time_step, np.repeat(real, len(samples), axis=0), name)
            for c in range(len(samples)):
                if ok[c] or name == "brake" and len(self.manoeuvres) == 1:
                    return Manoeuvre(int(time_step), samples[c, : int(stop[c]) + 1], bool(ok[c]), name)
        samples, stop, _ = self.rollout(real)
        return Manoeuvre(int(time_step), samples[0, : int(stop[0]) + 1], False, "brake")


def _restrict(idx: np.ndarray, lane: np.ndarray, rows: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The (state, lane) pairs of ``n`` states restricted to the states ``rows`` (increasing), their state
    indices renumbered to positions in ``rows``: what :meth:`LaneSet.candidates` gives on those states alone."""
    pos = np.full(n, -1, dtype=np.int64)
    pos[rows] = np.arange(len(rows))
    keep = pos[idx] >= 0
    return pos[idx[keep]], lane[keep]


@dataclass(frozen=True, eq=False)
class LaneSet:
    """Lane centre lines to follow: per lanelet, its centre line continued along its successors (one lane per
    branch, up to ``LANE_LENGTH`` m), resampled at 1 m; ``own`` / ``adjacent`` lanes per lanelet."""

    points: np.ndarray  # (P, 2)
    offsets: np.ndarray  # (L + 1,) lane l is points[offsets[l]:offsets[l + 1]]
    lanelet_ids: np.ndarray  # (K,) the lanelets, in the order of polygons
    polygons: tuple  # shapely polygons of the lanelets
    own: tuple[tuple[int, ...], ...]  # per lanelet: its lanes
    adjacent: tuple[tuple[int, ...], ...]  # per lanelet: the lanes of its same-direction neighbours
    arc: np.ndarray = None  # (P,) arc length of each point along its lane (m)
    vmax: np.ndarray = None  # (P,) the lane's curve speed there (m/s, see curve_speed)
    dead_end: np.ndarray = None  # (L,) bool: the lane ends (its last lanelet has no successor)

    @classmethod
    def from_road(cls, road, length: float = LANE_LENGTH, max_branches: int = 2) -> "LaneSet":
        import shapely

        by_id = {ll.id: ll for ll in road.lanelets}
        pts, offsets, own_of, arcs, vmaxs, ends = [], [0], {}, [], [], []
        for ll in road.lanelets:
            lanes = []
            for chain in _chains(ll.id, by_id, length, max_branches):
                centre = np.vstack([by_id[c].center_vertices for c in chain])
                line = _resample(centre)
                if len(line) < 2:
                    continue
                pts.append(line)
                arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(line, axis=0).T))])
                arcs.append(arc)
                vmaxs.append(curve_speed(line, arc))
                ends.append(not any(c in by_id for c in by_id[chain[-1]].successors))
                offsets.append(offsets[-1] + len(line))
                lanes.append(len(offsets) - 2)
            own_of[ll.id] = tuple(lanes)
        adjacent = []
        for ll in road.lanelets:
            adj = []
            for nb, same in ((ll.adjacent_left, ll.adjacent_left_same_direction),
                             (ll.adjacent_right, ll.adjacent_right_same_direction)):
                if nb is not None and same and nb in own_of:
                    adj.extend(own_of[nb][:1])
            adjacent.append(tuple(adj))
        points = np.ascontiguousarray(np.vstack(pts) if pts else np.zeros((0, 2)))
        polys = tuple(ll.polygon for ll in road.lanelets)
        flat = (lambda parts: np.ascontiguousarray(np.concatenate(parts) if parts else np.zeros(0)))
        obj = cls(points, np.asarray(offsets, dtype=np.int64), np.array([ll.id for ll in road.lanelets]), polys,
                  tuple(own_of[ll.id] for ll in road.lanelets), tuple(adjacent), flat(arcs), flat(vmaxs),
                  np.asarray(ends, dtype=np.bool_))
        tree = shapely.STRtree(list(polys))
        object.__setattr__(obj, "_tree", tree)
        return obj

    def candidates(self, real: np.ndarray, own: bool) -> tuple[np.ndarray, np.ndarray]:
        """(state index, lane) pairs: the lanes of the lanelets that contain a state's centre and run within 45
        degrees of its heading (``own``), or their same-direction neighbours' lanes."""
        import shapely

        if len(real) == 0 or len(self.offsets) < 2:
            return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
        from ._failsafe_kernels import lanes_aligned

        pts = shapely.points(real[:, 0], real[:, 1])
        hit_state, hit_lanelet = self._tree.query(pts, predicate="intersects")
        aligned = lanes_aligned(np.ascontiguousarray(real, dtype=float), hit_state.astype(np.int64),
                                self._first_lane[hit_lanelet], self.offsets, self.points)
        idx, lanes, seen = [], [], set()
        for i, k, ok in zip(hit_state.tolist(), hit_lanelet.tolist(), aligned.tolist()):
            options = self.own[k] if own else self.adjacent[k]
            if not options or not ok:
                continue
            for lane in options:
                if (i, lane) not in seen:
                    seen.add((i, lane))
                    idx.append(i)
                    lanes.append(lane)
        return np.asarray(idx, dtype=np.int64), np.asarray(lanes, dtype=np.int64)

    @property
    def _first_lane(self) -> np.ndarray:
        """(K,) per lanelet the first of its own lanes, -1: none."""
        first = self.__dict__.get("_first")
        if first is None:
            first = np.array([lanes[0] if lanes else -1 for lanes in self.own] or [-1], dtype=np.int64)
            object.__setattr__(self, "_first", first)
        return first

    def _aligned(self, lanes: tuple[int, ...], state: np.ndarray) -> bool:
        """Whether the first of ``lanes`` runs within 45 degrees of the state's heading near it (the reference of
        the kernel ``lanes_aligned``)."""
        if not lanes:
            return False
        a, b = int(self.offsets[lanes[0]]), int(self.offsets[lanes[0] + 1])
        seg = self.points[a:b]
        k = int(np.argmin(np.hypot(seg[:, 0] - state[0], seg[:, 1] - state[1])))
        k = min(k, len(seg) - 2)
        d = seg[k + 1] - seg[k]
        return math.cos(math.atan2(d[1], d[0]) - float(state[4])) >= math.sqrt(0.5)


def curve_speed(line: np.ndarray, arc: np.ndarray, lateral: float = CURVE_LATERAL, decel: float = CURVE_DECEL,
                window: float = 5.0) -> np.ndarray:
    """Speed (m/s) at each point of a polyline (P, 2) with arc lengths ``arc`` that keeps the lateral acceleration
    on its curvature (heading change over +-``window`` m) within ``lateral`` and is reachable by braking at
    ``decel`` towards every later point (as the route's advisory speed)."""
    seg = np.diff(line, axis=0)
    heading = np.unwrap(np.arctan2(seg[:, 1], seg[:, 0]))
    heading = np.append(heading, heading[-1])
    idx = np.arange(len(line))
    lo = np.searchsorted(arc, arc - window, side="left")
    hi = np.minimum(np.searchsorted(arc, arc + window, side="right") - 1, len(line) - 1)
    lo, hi = np.minimum(lo, idx), np.maximum(hi, idx)
    span = np.maximum(arc[hi] - arc[lo], 1e-9)
    kappa = np.abs(heading[hi] - heading[lo]) / span
    return brake_reachable(np.sqrt(lateral / np.maximum(kappa, 1e-6)), np.ascontiguousarray(arc, dtype=float),
                           float(decel))


def _chains(start: int, by_id: dict, length: float, max_branches: int) -> list[list[int]]:
    """Lanelet sequences from ``start`` along successors, up to ``length`` m, at most ``max_branches``."""
    out: list[list[int]] = []
    stack = [([start], _polyline_length(by_id[start].center_vertices))]
    while stack and len(out) < max_branches:
        chain, run = stack.pop()
        succ = [c for c in by_id[chain[-1]].successors if c in by_id and c not in chain]
        if run >= length or not succ:
            out.append(chain)
            continue
        for c in reversed(succ[:max_branches]):
            stack.append((chain + [c], run + _polyline_length(by_id[c].center_vertices)))
    return out


def _polyline_length(v: np.ndarray) -> float:
    return float(np.hypot(*np.diff(np.asarray(v, float), axis=0).T).sum()) if len(v) > 1 else 0.0


def _resample(v: np.ndarray, step: float = 1.0) -> np.ndarray:
    """A polyline resampled at ``step`` m (duplicates removed)."""
    v = np.asarray(v, dtype=float)
    keep = np.ones(len(v), dtype=bool)
    keep[1:] = np.hypot(*np.diff(v, axis=0).T) > 1e-9
    v = v[keep]
    if len(v) < 2:
        return v
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(v, axis=0).T))])
    at = np.append(np.arange(0.0, s[-1], step), s[-1])
    return np.column_stack([np.interp(at, s, v[:, 0]), np.interp(at, s, v[:, 1])])
