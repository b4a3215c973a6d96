"""UPPAAL 5 export of the engine's general games: KS, unicycle or the paper's integer dynamics, periods of
``K`` time steps, ``exact``, ``circles`` or ``paper`` collision, replayed or nondeterministic opponents
(the paper preset itself keeps the paper's own model, ``paper.model_xml``).

The model holds the engine's state vector as it is stored, ``int32_t q[NQ]`` (the ego's fixed-point
state, then ``[s cm, v cm/s]`` per nondeterministic opponent), and the game time ``t`` (periods; time
step ``T0 + t * K``).  One period (one model time unit) of the cycle manager ``Decisions``:

1. ``chooseEgo!``: the ``Controller`` takes one controllable edge per action, guarded by ``can_act(a)``
   (the engine's guards); when no action is allowed the run ends with ``blocked`` (the engine: such a
   state loses every objective; ``offroad()`` holds there);
2. ``chooseOpp!`` (only with opponents): every ``Opponent(i)`` takes an uncontrollable edge that
   selects its acceleration ``omove[i]``;
3. after one time unit, ``update!``: ``Dynamics`` runs ``step(act)``: the period is integrated, the
   predicates are evaluated at each of its ``K`` time steps (the last on the rounded state) and the flags
   of that period are recorded; the state becomes the fixed-point successor and ``t`` advances;
4. ``Arrive``: a successor with an unsafe period ends the run (``End``), a safe one is the next decision
   state (``EgoGo``), which ends the run at the horizon ``t == MAXT``.

Predicates (what the queries see):

* ``collide()`` / ``offroad()`` / ``goal()``: at ``t == 0`` the initial state's predicate at time step
  ``T0`` (``TimedGame.check_states``); afterwards the flags of the last period: the predicate held at
  *some* time step of it (``Transitions.collide`` / ``offroad`` / ``goal``).  ``goal_safe()`` is
  ``Transitions.goal_safe`` (the goal before anything unsafe in that period).
* ``collide_now()`` / ``offroad_now()`` / ``goal_now()``: the current state at time step ``T0 + t K``.
* ``D`` and ``reward`` (hybrid clocks) grow at rate ``dist_goal() * PERIOD`` (the engine's per-period
  ``distance`` cost of the state the period starts from) and its negation.

The run stops (location ``End``) at the horizon or after an unsafe period: unsafe successors are
terminal, as in the engine.  The decision location ``Decisions.EgoGo`` holds exactly the engine's stored
states: ``q[]`` and ``t`` there range over ``GameGraph.layers[t]`` for ``t = 0 .. MAXT`` (the initial state
even when it is unsafe; every later state is a safe successor, since ``Arrive`` (committed) sends an
unsafe one straight to ``End`` with its period's flags).  No guard is evaluated at the horizon (as the
engine's last layer, which wins every safety objective).

Where the model and the engine can differ (tests/uppaal/test_export_differential.py finds no difference on
its samples):

* elementary functions: the engine evaluates a few with numpy's vectorised routines, which on AVX-512
  machines differ from the C library in the last bit for some arguments (measured here on 200,000
  arguments: ``tan`` 0.6 %, ``arctan2`` 7.8 %, ``hypot`` 0.6 %; ``cos``, ``sin``, ``fmod`` never); UPPAAL
  uses the C library.  Affected: the KS friction-circle guard (``tan``), the goal's orientation test
  (``arctan2``), circular goal positions (``hypot``) and the unicycle's heading window (``arctan2``): a
  verdict can differ only when the tested quantity is within one ulp of its bound.  The opponents' path
  headings are exported as the engine computed them.
* offroad: the engine's grid (geometry/road_index.py) only prunes segments that cannot meet the rectangle;
  the model tests every boundary segment with the same separating-axis arithmetic and then the centre's
  even-odd parity along a horizontal ray (the engine walks the shortest axis ray to a classified cell).
  Both decide "the rectangle is covered by the area"; they can differ only when the boundary passes within
  about 1e-9 m (``ROAD_TOL``) of the rectangle, where rounding decides either way.
* goal polygons: shapely decides point-in-polygon with robust predicates, the model with doubles: they can
  differ for points within ~1e-12 m of a goal edge.
* ``D`` accrues ``dist_goal()`` of the state each period starts from; the engine's ``distance`` cost is that
  of the state it ends in (the sums differ by the first and the last period's terms).
* the model's integers are ``int32_t`` (the engine's int64): states beyond +-2^31 fixed-point units.
"""
from __future__ import annotations


from ...errors import InputError
from ...geometry.sat import SAT_TOL
from .data import Decl, arr, dbl as _dbl, goal_decl, obstacle_decl, opponent_decl, road_decl
from .dynamics import dynamics_decl
from .geometry import GEOMETRY, GOAL, OPPONENTS
from .skeleton import controller_template, declaration, nta

SUPPORTED_DYNAMICS = ("ks", "unicycle", "paper")


def check_exportable(game) -> None:
    """Raise InputError naming what the general export cannot express."""
    o = game.options
    if o.dynamics not in SUPPORTED_DYNAMICS:
        raise InputError(f"UPPAAL export supports the dynamics {', '.join(SUPPORTED_DYNAMICS)}, not {o.dynamics!r}")


_STATE = declaration("state.c")

_GLUE = declaration("step.c")


def model_declaration(game) -> str:
    """The global declaration of a general game: constants, scenario data, state and functions."""
    check_exportable(game)
    o = game.options
    q0 = [int(v) for v in game.initial_state()]
    veh = game.task.ego.vehicle
    d = Decl()
    d.comment(f"Generated by commonupproad.uppaal.export from the {o.name!r} game of {game.task.scenario_id}")
    d.comment(f"dynamics {o.dynamics}, period {game.k} time steps, collision {o.collision}, opponents {o.opponents}"
              f", time {getattr(o, 'time', 'sampled')}")
    d.comment("actions: " + ", ".join(f"{i} {n}" for i, n in enumerate(game.action_names)))
    d.double("TWO_PI", 2.0 * 3.141592653589793)
    d.int("P", 1, "period in model time units")
    d.int("K", game.k, "scenario time steps per period")
    d.int("MAXT", game.horizon, "horizon (periods)")
    d.int("T0", game.t0, "initial scenario time step")
    d.double("DT", game.task.dt)
    d.double("PERIOD", game.period, "seconds per period")
    d.double("SAT_TOL", SAT_TOL)
    d.double("MARGIN", o.safety_margin, "safety margin (m)")
    d.double("EGO_LEN", veh.length)
    d.double("EGO_WID", veh.width)
    d.int("NQ", game.dim, "state vector: " + ", ".join(game.state_labels))
    functions = dynamics_decl(d, game)
    d.lines.append(f"const int32_t Q0[NQ] = {arr(q0)};")
    offs, radius = game.predicates._cover_offsets, game.predicates._cover_radius
    d.int("NCOVER", len(offs), "circles covering the ego rectangle (collision circles)")
    d.array("double", "COVER_OFF", ["NCOVER"], [float(v) for v in offs], _dbl)
    d.double("COVER_R", radius)
    d.blank()
    road_decl(d, game)
    d.blank()
    continuous = getattr(o, "time", "sampled") == "continuous"
    if continuous:
        from .swept import swept_decl, swept_max_vertices

        maxv = obstacle_decl(d, game, swept_max_vertices(game))
        d.blank()
        swept_decl(d, game, maxv)
    else:
        obstacle_decl(d, game)
    d.blank()
    goal_decl(d, game)
    d.blank()
    opponent_decl(d, game)
    paper = ""
    if o.collision == "centre-distance":
        from .circles import paper_collision_decl

        d.blank()
        paper = paper_collision_decl(d, game)
    collide = {"exact": "collide_table(i, cx, cy)", "circles": "collide_circles(i, x, y, th)",
               "centre-distance": "collide_paper(i, x, y, th)"}[o.collision]
    pairwise = ("pairwise_paper(cx, cy, ox, oy)" if o.collision == "centre-distance"
                else "convex_overlap(cx, cy, ox, oy, 4, MARGIN)")
    state = _STATE.replace("= Q0;", "= " + arr(q0) + ";")
    glue = _GLUE.replace("COLLIDE_TABLE", collide).replace("PAIRWISE", pairwise)
    swept = ""
    if continuous:
        from .swept import STEP_CONTINUOUS, swept_functions

        swept = swept_functions(game)
        assert _SAMPLED_LOOP in glue
        decl = "    double sub[K][NE], os[K][NOPPX], osj[NOPPX];\n"
        assert decl in glue
        glue = glue.replace(_SAMPLED_LOOP, STEP_CONTINUOUS).replace(
            decl, "    double sub[K][NE], os[K][NOPPX], osj[NOPPX], s0[NE], s1[NE];\n")
    return (d.text() + state + GEOMETRY + paper + OPPONENTS + GOAL + functions + swept + glue)


#: the per-sample check of ``step`` in sampled time (continuous time replaces it: swept)
_SAMPLED_LOOP = """    for (j = 0; j < K; j++) {
        ts = T0 + t * K + j + 1;
        for (o = 0; o < NOPPX; o++) osj[o] = os[j][o];
        fo = false; fc = false;
        check_pose(t * K + j + 1, sub[j][0], sub[j][1], sub[j][POSE_TH], osj, fo, fc);
"""


# ------------------------------------------------------------------------------------------- templates
def _decisions(with_opponents: bool) -> str:
    """The cycle manager.  ``EgoGo`` holds exactly the engine's stored states (layer ``t``): the initial
    state, then every successor that ``Arrive`` finds safe; an unsafe successor goes from ``Arrive``
    (committed) to ``End`` with its period's flags, as the engine's ``UNSAFE`` successor ends the run.
    ``EgoGo`` ends the run at the horizon (no guard is evaluated there, as the engine's last layer) and in
    an unsafe initial state."""
    choose = ("\t\t<location id=\"d5\" x=\"-136\" y=\"-102\">"
              "<name x=\"-146\" y=\"-136\">OppGo</name><urgent/></location>\n"
              if with_opponents else "")
    after_ego = "d5" if with_opponents else "d2"
    opp_edge = ("\t\t<transition id=\"dt6\" controllable=\"false\"><source ref=\"d5\"/><target ref=\"d2\"/>\n"
                "\t\t\t<label kind=\"synchronisation\" x=\"-110\" y=\"-90\">chooseOpp!</label></transition>\n"
                if with_opponents else "")
    go = "t&lt;MAXT &amp;&amp; !collide() &amp;&amp; !offroad()"
    return f"""\t<template>
\t\t<name>Decisions</name>
\t\t<declaration>clock timer;</declaration>
\t\t<location id="d0" x="-340" y="-34"><name x="-350" y="-68">Start</name><urgent/></location>
\t\t<location id="d1" x="-204" y="-34"><name x="-214" y="-68">EgoGo</name><urgent/></location>
\t\t<location id="d2" x="-68" y="-34"><name x="-78" y="-68">Done</name><urgent/></location>
\t\t<location id="d3" x="-68" y="68"><name x="-58" y="42">Idle</name>
\t\t\t<label kind="invariant" x="-85" y="85">timer&lt;=P</label></location>
\t\t<location id="d6" x="-204" y="68"><name x="-214" y="85">Arrive</name><committed/></location>
\t\t<location id="d4" x="102" y="68"><name x="92" y="42">End</name></location>
{choose}\t\t<init ref="d0"/>
\t\t<transition id="dt0" controllable="false"><source ref="d0"/><target ref="d1"/>
\t\t\t<label kind="synchronisation" x="-300" y="-60">begin!</label></transition>
\t\t<transition id="dt1" controllable="false"><source ref="d1"/><target ref="{after_ego}"/>
\t\t\t<label kind="guard" x="-170" y="-92">{go} &amp;&amp; any_act()</label>
\t\t\t<label kind="synchronisation" x="-170" y="-60">chooseEgo!</label></transition>
\t\t<transition id="dt5" controllable="false"><source ref="d1"/><target ref="d4"/>
\t\t\t<label kind="guard" x="-200" y="120">{go} &amp;&amp; !any_act()</label>
\t\t\t<label kind="assignment" x="-200" y="136">blocked = true</label>
\t\t\t<nail x="-204" y="153"/><nail x="102" y="153"/></transition>
\t\t<transition id="dt7" controllable="false"><source ref="d1"/><target ref="d4"/>
\t\t\t<label kind="guard" x="-160" y="-10">t&gt;=MAXT || collide() || offroad()</label></transition>
{opp_edge}\t\t<transition id="dt2" controllable="false"><source ref="d2"/><target ref="d3"/>
\t\t\t<label kind="assignment" x="-60" y="0">timer=0</label></transition>
\t\t<transition id="dt3" controllable="false"><source ref="d3"/><target ref="d6"/>
\t\t\t<label kind="guard" x="-180" y="40">timer==P</label>
\t\t\t<label kind="synchronisation" x="-180" y="56">update!</label>
\t\t\t<label kind="assignment" x="-180" y="72">timer=0</label></transition>
\t\t<transition id="dt8" controllable="false"><source ref="d6"/><target ref="d1"/>
\t\t\t<label kind="guard" x="-280" y="10">!collide() &amp;&amp; !offroad()</label></transition>
\t\t<transition id="dt4" controllable="false"><source ref="d6"/><target ref="d4"/>
\t\t\t<label kind="guard" x="-100" y="100">collide() || offroad()</label></transition>
\t</template>
"""


_DYNAMICS = """\t<template>
\t\t<name>Dynamics</name>
\t\t<location id="m0" x="0" y="0"><name x="-59" y="-8">Move</name>
\t\t\t<label kind="invariant" x="-161" y="17">D' == dist_goal() * PERIOD &amp;&amp; reward' == -dist_goal() * PERIOD</label></location>
\t\t<init ref="m0"/>
\t\t<transition id="mt0" controllable="false"><source ref="m0"/><target ref="m0"/>
\t\t\t<label kind="synchronisation" x="-40" y="-90">update?</label>
\t\t\t<label kind="assignment" x="-40" y="-74">step(act)</label>
\t\t\t<nail x="-34" y="-68"/><nail x="34" y="-68"/></transition>
\t</template>
"""

_OPPONENT = """\t<template>
\t\t<name>Opponent</name>
\t\t<parameter>const int[0,NOPPX-1] id</parameter>
\t\t<location id="o0" x="0" y="0"><name x="-10" y="-34">Drive</name></location>
\t\t<init ref="o0"/>
\t\t<transition id="ot0" controllable="false"><source ref="o0"/><target ref="o0"/>
\t\t\t<label kind="select" x="40" y="20">m : int[0,NACC-1]</label>
\t\t\t<label kind="synchronisation" x="40" y="36">chooseOpp?</label>
\t\t\t<label kind="assignment" x="40" y="52">omove[id] = m</label>
\t\t\t<nail x="30" y="20"/><nail x="30" y="60"/></transition>
\t</template>
"""


def templates_and_system(game) -> tuple[str, str]:
    n = game.opponents.count
    text = _decisions(n > 0) + controller_template(game.action_names) + _DYNAMICS
    names = ["Decisions", "Controller", "Dynamics"]
    inst = ""
    if n:
        text += _OPPONENT
        inst = "".join(f"Opp{i} = Opponent({i});\n" for i in range(n))
        names += [f"Opp{i}" for i in range(n)]
    return text, inst + "system " + ", ".join(names) + ";"


def model_xml(game) -> str:
    """The UPPAAL model of a general game; InputError if it is not exportable."""
    decl = model_declaration(game)
    templates, system = templates_and_system(game)
    return nta(decl, templates, system)
