"""UPPAAL functions of the ego dynamics: CommonRoad's KS (RK4 with its input constraints) and the
unicycle's closed form, written in the engine kernels' operation order (dynamics/ks.py,
dynamics/unicycle.py, game/dynamics.py), with the fixed-point rounding of game/fixed_point.py.

``ego_period(a, sub, nq)`` integrates one period under action ``a`` from the current state ``q``:
``sub[j]`` is the real state at time step ``j + 1`` of the period (the last one replaced by the rounded
successor, as ``Dynamics._finish``), ``nq`` receives the fixed-point ego successor, and the result is the
controller's guard of ``a`` (``Dynamics.step``'s ``allowed``).
"""
from __future__ import annotations

from ...errors import ArgumentError
from ...dynamics.ks import ks_bounds
from ...dynamics.unicycle import SERIES_LIMIT, SERIES_TERMS
from .data import Decl, dbl as _dbl
from .skeleton import declaration

# ------------------------------------------------------------------------------------------------ KS
KS = declaration("ks.c")

# ------------------------------------------------------------------------------------------ unicycle
UNICYCLE = declaration("unicycle.c")


# ------------------------------------------------------------------------------------ the paper's
#: PaperDynamics.step: UPPAAL's integers [x cm, y cm, theta 0.01 rad, v cm per time step]
PAPER_DYNAMICS = declaration("paper_dynamics.c")

def paper_dynamics_decl(d: Decl, game) -> str:
    dyn = game.dynamics
    w = game.options.heading_window
    d.array("int32_t", "YAW", ["NACT"], [int(s) for s in dyn.yaw_steps])
    d.lines.append(f"const bool HAS_WINDOW = {'true' if w is not None else 'false'};")
    d.lines.append(f"const int32_t THETA0 = {int(dyn.heading0_int)};   // initial heading (0.01 rad)")
    d.lines.append(f"const int32_t WINDOW = {int(round(w * 100)) if w is not None else 0};   // heading window")
    return PAPER_DYNAMICS


def dynamics_decl(d: Decl, game) -> str:
    """The dynamics' constants; returns the function text of the game's model."""
    dyn = game.dynamics
    veh = game.task.ego.vehicle
    d.comment(f"ego dynamics: {dyn.kind}; state {', '.join(dyn.labels)} (fixed point: value = q[i] * RES[i])")
    d.int("NE", dyn.dim, "ego state dimensions")
    d.array("double", "RES", ["NE"], [float(r) for r in dyn.resolution()], _dbl)
    d.int("NACT", dyn.n_actions)
    d.array("double", "INPUT", ["NACT", 2], [[float(a), float(b)] for a, b in dyn.inputs], _dbl)
    d.double("V_MAX", dyn.v_max, "speed bound of the guards (m/s)")
    d.int("POSE_TH", 4 if dyn.kind == "ks" else 2, "index of the heading in the ego state")
    d.int("POSE_V", 3, "index of the speed")
    if dyn.kind == "ks":
        b = ks_bounds(veh)
        d.double("KS_B", veh.b, "centre to rear axle (m)")
        d.int("KS_SUBSTEPS", dyn.substeps, "RK4 steps per time step")
        for name, value in zip(("KS_LWB", "KS_STEER_MIN", "KS_STEER_MAX", "KS_RATE_MIN", "KS_RATE_MAX", "KS_V_MIN",
                                "KS_V_MAX", "KS_V_SWITCH", "KS_A_MAX"), b):
            d.double(name, float(value))
        d.double("A_MAX2", veh.a_max ** 2, "friction circle a_max^2")
        return KS
    if dyn.kind == "unicycle":
        w = game.options.heading_window
        d.double("SERIES_LIMIT", SERIES_LIMIT)
        d.int("SERIES_TERMS", SERIES_TERMS)
        d.double("YAW_PER_SPEED", dyn.yaw_per_speed, "tan(steering limit) / wheelbase")
        d.lines.append(f"const bool HAS_WINDOW = {'true' if w is not None else 'false'};")
        d.double("HEADING0", float(dyn.heading0))
        d.double("HEADING_LIM", (w if w is not None else 0.0) + 1e-9, "heading window + 1e-9")
        return UNICYCLE
    if dyn.kind == "paper":
        return paper_dynamics_decl(d, game)
    raise ArgumentError(dyn.kind)

