"""The paper preset's own model (the model the paper generated, on this package's skeleton).

The paper preset's model mirrors the engine's paper game on UPPAAL's integers and doubles:

* scenario data as ``const`` arrays: road boundary segments ``SEG[NSEG][4]`` (double cm, the engine's exact boundary),
  obstacle rectangles per time step ``OBS[NT][MAXO][5]`` (the engine's paper integers
  [cx, cy, theta, length, width] x 100; ``ABSENT`` rows), the goal (time-step interval,
  polygon edges in cm or a circle, velocity interval in cm/step, orientation start/width in rad),
  the ego's length/width and the heading window;
* ``step(a)``: the paper's update (theta += yaw; x += fint(v/100 cos(theta/100) 100); y likewise);
* ``offroad()``, ``collide()``, ``goal()`` on the current state at the current time step ``t``;
* hybrid clocks ``D`` (rate = distance to the goal, as the paper) and ``reward`` (rate = -distance);
* templates ``Decisions`` (cycle manager), ``Controller`` (controllable actions), ``Dynamics`` (update).
"""
from __future__ import annotations

import math

import numpy as np

from .skeleton import controller_template, declaration, nta


ABSENT = -1


# ----------------------------------------------------------------------------- data
def _cm(v: float) -> int:
    """Metres to integer cm, round half up (as the engine's ``_cm``)."""
    return int(math.floor(float(v) * 100.0 + 0.5))


def _arr(rows, fmt=str) -> str:
    """Nested lists as a UPPAAL initialiser."""
    if isinstance(rows, (list, tuple, np.ndarray)):
        return "{" + ", ".join(_arr(r, fmt) for r in rows) + "}"
    return fmt(rows)


def _dbl(v: float) -> str:
    r = repr(float(v))
    return r if ("." in r or "e" in r or "inf" in r or "nan" in r) else r + ".0"


def is_paper_game(game) -> bool:
    """The paper preset's game (the paper's integer update, one-step periods, replay, paper circles)."""
    o = game.options
    return o.dynamics == "paper" and o.period_steps == 1 and o.opponents == "replay" and o.collision == "centre-distance"


def road_segments_cm(game) -> np.ndarray:
    """The drivable area's boundary segments (E, 4) in cm as the model's doubles (not rounded: the engine's
    offroad test uses the exact boundary, and a rounded one would decide states near it differently)."""
    return np.asarray(game.predicates.road.segments, dtype=float) * 100.0


def obstacle_table(game) -> np.ndarray:
    """(NT, MAXO, 5) int64: the engine's paper rectangles per time step, padded with ABSENT rows."""
    steps = [game.t0 + j for j in range(game.horizon * game.k + 1)]
    rects = [np.asarray(game.predicates._paper_rects.get(ts, np.zeros((0, 5))), dtype=np.int64).reshape(-1, 5)
             for ts in steps]
    maxo = max([1] + [len(r) for r in rects])
    out = np.full((len(steps), maxo, 5), ABSENT, dtype=np.int64)
    for i, r in enumerate(rects):
        out[i, :len(r)] = r
    return out


def _velocity_ints(interval, dt: float) -> tuple[int, int]:
    """The integer interval of v (cm/step) with interval.start <= v * 0.01 / dt <= interval.end (exact)."""
    def ok_lo(n):
        return interval.start <= n * 0.01 / dt

    def ok_hi(n):
        return n * 0.01 / dt <= interval.end

    lo = int(math.ceil(interval.start * dt * 100.0)) - 2
    while not ok_lo(lo):
        lo += 1
    hi = int(math.floor(interval.end * dt * 100.0)) + 2
    while not ok_hi(hi):
        hi -= 1
    return lo, hi


def goal_data(game) -> dict:
    """Per goal state: time interval, velocity ints, orientation (start, width), position edges / circle."""
    from ...geometry.road_index import boundary_segments
    from ...scenario.shapes import Circle
    from ...scenario.task import _angle_difference

    rows = []
    edges: list[list[float]] = []
    for g in game.task.goal.states:
        row = {"t": [int(math.ceil(g.time_step.start)), int(math.floor(g.time_step.end))],
               "has_v": g.velocity is not None, "v": [0, 0], "has_o": g.orientation is not None,
               "o": [0.0, 0.0], "kind": 0, "e0": len(edges), "ne": 0, "circ": [0.0, 0.0, 0.0]}
        if g.velocity is not None:
            row["v"] = list(_velocity_ints(g.velocity, game.task.dt))
        if g.orientation is not None:
            row["o"] = [float(g.orientation.start), float(_angle_difference(g.orientation.end, g.orientation.start))]
        if isinstance(g.position, Circle):
            row["kind"] = 2
            row["circ"] = [float(g.position.center[0]), float(g.position.center[1]), float(g.position.radius)]
        elif g.position is not None:
            segs = boundary_segments(g.position.to_shapely()) * 100.0  # exact, as the engine's goal test
            row["kind"] = 1
            row["ne"] = len(segs)
            edges.extend(segs.tolist())
        rows.append(row)
    return {"rows": rows, "edges": edges or [[0.0, 0.0, 0.0, 0.0]], "nge": max(1, len(edges))}


# ------------------------------------------------------------------------ model text
_FUNCTIONS = declaration("paper_model.c")

_DECISIONS = """\t<template>
\t\t<name>Decisions</name>
\t\t<declaration>clock timer;
int counter = 0;</declaration>
\t\t<location id="d0" x="-340" y="-34"><name x="-350" y="-68">Start</name><urgent/></location>
\t\t<location id="d1" x="-204" y="-34"><name x="-214" y="-68">EgoGo</name><urgent/></location>
\t\t<location id="d2" x="-68" y="-34"><name x="-78" y="-68">Done</name><urgent/></location>
\t\t<location id="d3" x="-68" y="68"><name x="-58" y="42">Idle</name>
\t\t\t<label kind="invariant" x="-85" y="85">timer&lt;=P</label></location>
\t\t<location id="d4" x="102" y="68"><name x="92" y="42">End</name></location>
\t\t<init ref="d0"/>
\t\t<transition id="dt0" controllable="false"><source ref="d0"/><target ref="d1"/>
\t\t\t<label kind="synchronisation" x="-300" y="-60">begin!</label></transition>
\t\t<transition id="dt1" controllable="false"><source ref="d1"/><target ref="d2"/>
\t\t\t<label kind="synchronisation" x="-170" y="-60">chooseEgo!</label></transition>
\t\t<transition id="dt2" controllable="false"><source ref="d2"/><target ref="d3"/>
\t\t\t<label kind="assignment" x="-60" y="0">timer=0</label></transition>
\t\t<transition id="dt3" controllable="false"><source ref="d3"/><target ref="d1"/>
\t\t\t<label kind="guard" x="-250" y="40">timer==P &amp;&amp; counter&lt;MAXT &amp;&amp; !collided &amp;&amp; !off</label>
\t\t\t<label kind="synchronisation" x="-250" y="56">update!</label>
\t\t\t<label kind="assignment" x="-250" y="72">timer=0, counter++</label></transition>
\t\t<transition id="dt4" controllable="false"><source ref="d3"/><target ref="d4"/>
\t\t\t<label kind="guard" x="0" y="80">timer==P &amp;&amp; (counter&gt;=MAXT || collided || off)</label></transition>
\t</template>
"""

_DYNAMICS = """\t<template>
\t\t<name>Dynamics</name>
\t\t<location id="m0" x="0" y="0"><name x="-59" y="-8">Move</name>
\t\t\t<label kind="invariant" x="-161" y="17">D' == dist_goal() &amp;&amp; reward' == -dist_goal()</label></location>
\t\t<init ref="m0"/>
\t\t<transition id="mt0" controllable="false"><source ref="m0"/><target ref="m0"/>
\t\t\t<label kind="synchronisation" x="-40" y="-90">update?</label>
\t\t\t<label kind="assignment" x="-40" y="-74">apply_update()</label>
\t\t\t<nail x="-34" y="-68"/><nail x="34" y="-68"/></transition>
\t</template>
"""


def model_declaration(game) -> str:
    """The global declaration: constants, scenario data, state and functions."""
    q0 = game.initial_state()
    segs = road_segments_cm(game)
    obs = obstacle_table(game)
    goal = goal_data(game)
    rows = goal["rows"]
    yaw = [int(s) for s in game.dynamics.yaw_steps]
    veh = game.task.ego.vehicle
    w = game.options.heading_window
    window = int(round(w * 100)) if w is not None else 2 ** 30
    names = game.action_names
    lines = [
        f"// Generated by commonupproad.uppaal.export from the {game.options.name!r} game",
        "const double SCALE = 100.0;",
        "const double TWO_PI = 2.0 * M_PI;",
        "const int P = 1;                 // period in time units (one scenario step per unit)",
        f"const int K = {game.k};                 // scenario steps per period",
        f"const int MAXT = {game.horizon};              // horizon (periods)",
        f"const int T0 = {game.t0};                // initial time step",
        f"const int NT = {obs.shape[0]};               // time steps in the obstacle table",
        f"const double DT = {_dbl(game.task.dt)};",
        f"const int THRESHOLD = {_cm(game.options.circle_threshold)};  // paper collision threshold (cm)",
        f"const int NACT = {len(yaw)};",
        "const int YAW[NACT] = " + _arr(yaw) + ";  // 0.01 rad per step: " + ", ".join(names),
        f"const int32_t THETA0 = {game.dynamics.heading0_int};   // initial heading (0.01 rad)",
        f"const int32_t WINDOW = {window};   // heading window (0.01 rad)",
        f"const int32_t EGO_L = {_cm(veh.length)};   // ego length (cm, as the paper's collision check)",
        f"const int32_t EGO_W = {_cm(veh.width)};    // ego width (cm)",
        f"const double EGO_LEN = {_dbl(veh.length)};  // ego length (m, for the offroad rectangle)",
        f"const double EGO_WID = {_dbl(veh.width)};",
        f"const int32_t X0 = {int(q0[0])};",
        f"const int32_t Y0 = {int(q0[1])};",
        f"const int32_t TH0 = {int(q0[2])};",
        f"const int32_t V0 = {int(q0[3])};",
        "",
        "// road boundary segments (xa, ya, xb, yb) in cm",
        f"const int NSEG = {len(segs)};",
        "const double SEG[NSEG][4] = " + _arr(segs.tolist(), _dbl) + ";",
        "",
        "// obstacles per time step T0 + i: [cx, cy, theta, length, width] x 100; ABSENT rows are empty",
        f"const int ABSENT = {ABSENT};",
        f"const int MAXO = {obs.shape[1]};",
        "const int32_t OBS[NT][MAXO][5] = " + _arr(obs.tolist()) + ";",
        "",
        "// goal states: time-step interval, velocity (cm/step), orientation (start, width rad),",
        "// position kind (0 none, 1 polygon edges GOAL_SEG[GOAL_E0 .. +GOAL_NE] in cm, 2 circle (x, y, r) m)",
        f"const int NGOAL = {len(rows)};",
        "const int32_t GOAL_T[NGOAL][2] = " + _arr([r["t"] for r in rows]) + ";",
        "const bool GOAL_HAS_V[NGOAL] = " + _arr([r["has_v"] for r in rows], lambda b: "true" if b else "false")
        + ";",
        "const int32_t GOAL_V[NGOAL][2] = " + _arr([r["v"] for r in rows]) + ";",
        "const bool GOAL_HAS_O[NGOAL] = " + _arr([r["has_o"] for r in rows], lambda b: "true" if b else "false")
        + ";",
        "const double GOAL_O[NGOAL][2] = " + _arr([r["o"] for r in rows], _dbl) + ";",
        "const int GOAL_KIND[NGOAL] = " + _arr([r["kind"] for r in rows]) + ";",
        "const int GOAL_E0[NGOAL] = " + _arr([r["e0"] for r in rows]) + ";",
        "const int GOAL_NE[NGOAL] = " + _arr([r["ne"] for r in rows]) + ";",
        "const double GOAL_CIRC[NGOAL][3] = " + _arr([r["circ"] for r in rows], _dbl) + ";",
        f"const int NGE = {goal['nge']};",
        "const double GOAL_SEG[NGE][4] = " + _arr(goal["edges"], _dbl) + ";",
    ]
    return "\n".join(lines) + "\n" + _FUNCTIONS


def model_xml(game) -> str:
    """The paper preset's model: the paper's declaration, templates ``Decisions``, ``Controller`` and
    ``Dynamics``."""
    templates = _DECISIONS + controller_template(game.action_names) + _DYNAMICS
    return nta(model_declaration(game), templates, "system Decisions, Controller, Dynamics;")


__all__ = ["ABSENT", "goal_data", "is_paper_game", "model_declaration", "model_xml", "obstacle_table",
           "road_segments_cm"]
