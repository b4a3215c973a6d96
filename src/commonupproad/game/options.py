"""Options of the timed game and the named presets (``paper``, ``default``, ``unicycle``)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Optional

from ..errors import InputError
from ..resources import MAX_TIME_STEPS

DYNAMICS = ("paper", "unicycle", "ks", "pm")
COLLISION = ("exact", "circles", "centre-distance")
OPPONENTS = ("replay", "nondeterministic")
#: ``sampled``: predicates at the scenario time steps only; ``continuous``: also between them (swept areas)
TIME = ("sampled", "continuous")
#: the largest safety margin (m) a game accepts: beyond it the inflated shapes leave every road.
MAX_SAFETY_MARGIN = 1000.0


@dataclass(frozen=True)
class GameOptions:
    """Everything that defines the game besides the PlanningTask.

    ``inputs`` are the controller's actions, one row per action, in the units
    of the dynamics: paper/unicycle ``(acceleration m/s^2, yaw rate rad/s)``,
    KS ``(steering rate rad/s, acceleration m/s^2)``, PM ``(ax, ay)``.
    """

    dynamics: str = "ks"
    inputs: tuple[tuple[float, float], ...] = ()
    action_names: tuple[str, ...] = ()
    period_steps: int = 5
    horizon: Optional[int] = None
    #: fixed-point resolution per state dimension kind
    position_resolution: float = 0.01
    angle_resolution: float = 0.001
    velocity_resolution: float = 0.01
    collision: str = "exact"
    #: ``continuous``: the ego's swept area between consecutive time steps is checked against the obstacles'
    #: swept occupancies and the road (docs/semantics.md); ``sampled``: only the time steps themselves
    time: str = "sampled"
    safety_margin: float = 0.0
    #: the paper's collision threshold between approximation-circle centres (m)
    circle_threshold: float = 2.0
    opponents: str = "replay"
    #: longitudinal moves of nondeterministic opponents (m/s^2 along their path)
    opponent_accelerations: tuple[float, ...] = (-2.0, 0.0, 1.0)
    max_opponents: int = 2
    v_max: Optional[float] = None
    #: the paper's preset keeps the speed constant
    constant_speed: bool = False
    #: the paper's orientation rule: the heading stays within +-window (rad) of the initial heading
    heading_window: Optional[float] = None
    name: str = "custom"

    def validate(self) -> "GameOptions":
        if self.dynamics not in DYNAMICS:
            raise InputError(f"unknown dynamics {self.dynamics!r} (known: {', '.join(DYNAMICS)})")
        if self.collision not in COLLISION:
            raise InputError(f"unknown collision test {self.collision!r} (known: {', '.join(COLLISION)})")
        if self.opponents not in OPPONENTS:
            raise InputError(f"unknown opponent model {self.opponents!r} (known: {', '.join(OPPONENTS)})")
        if self.time not in TIME:
            raise InputError(f"unknown time semantics {self.time!r} (known: {', '.join(TIME)})")
        if self.time == "continuous":
            why = continuous_unsupported(self)
            if why:
                raise InputError(f"continuous time checking {why}")
        if self.period_steps < 1:
            raise InputError(f"period must be at least one time step (got {self.period_steps})")
        if self.period_steps > MAX_TIME_STEPS:
            raise InputError(f"period of {self.period_steps} time steps: more than {MAX_TIME_STEPS} time steps")
        if self.horizon is not None and self.horizon < 1:
            raise InputError(f"horizon must be at least 1 (got {self.horizon})")
        if self.horizon is not None and self.horizon * self.period_steps > MAX_TIME_STEPS:
            raise InputError(f"--horizon {self.horizon} x {self.period_steps} time steps per period: more than "
                             f"{MAX_TIME_STEPS} time steps")
        if not self.inputs:
            raise InputError("the action set is empty")
        if any(len(row) != 2 or not all(math.isfinite(v) for v in row) for row in self.inputs):
            raise InputError("every action needs two finite inputs")
        if self.action_names and len(self.action_names) != len(self.inputs):
            raise InputError("one action name per action")
        for name in ("position_resolution", "angle_resolution", "velocity_resolution"):
            if not getattr(self, name) > 0:
                raise InputError(f"{name.replace('_', ' ')} must be positive")
        if not 0 <= self.safety_margin <= MAX_SAFETY_MARGIN:
            raise InputError(f"safety margin must be a number of metres in 0..{MAX_SAFETY_MARGIN:g} "
                             f"(got {self.safety_margin})")
        if self.max_opponents < 0:
            raise InputError("max_opponents must be >= 0")
        if self.heading_window is not None and not self.heading_window >= 0:
            raise InputError(f"heading window must be non-negative (got {self.heading_window})")
        if self.v_max is not None and not self.v_max > 0:
            raise InputError(f"v_max must be positive (got {self.v_max})")
        return self

    def with_(self, **changes) -> "GameOptions":
        return replace(self, **{k: v for k, v in changes.items() if v is not None})

    @property
    def names(self) -> tuple[str, ...]:
        if self.action_names:
            return self.action_names
        labels = {"paper": ("acc", "yaw"), "unicycle": ("acc", "yaw"), "ks": ("steer", "acc"), "pm": ("ax", "ay")}
        u, w = labels[self.dynamics]
        return tuple(f"{u}{a:+g}_{w}{b:+g}" for a, b in self.inputs)


def continuous_unsupported(options: "GameOptions") -> str:
    """Why ``time="continuous"`` cannot apply to these options ("" when it can)."""
    if options.dynamics not in ("ks", "unicycle"):
        return f"needs the KS or unicycle dynamics (the options use {options.dynamics!r})"
    if options.collision != "exact":
        return f"needs --collision exact (the options use {options.collision!r})"
    if options.opponents != "replay":
        return "needs replayed obstacles (--opponents replay)"
    return ""


def _grid(first, second) -> tuple[tuple[float, float], ...]:
    return tuple((float(a), float(b)) for a in first for b in second)


PRESETS: dict[str, GameOptions] = {
    # the paper's own UPPAAL models: constant-speed unicycle, yaw +-0.1 rad per step or 0, period dt,
    # SCALE = 100 fixed point, collision by approximation circles with a 2 m threshold
    "paper": GameOptions(
        dynamics="paper",
        inputs=((0.0, 1.0), (0.0, -1.0), (0.0, 0.0)),  # yaw rates in rad/s at dt = 0.1: 0.1 rad per step
        action_names=("turn_left", "turn_right", "keep"),
        period_steps=1,
        horizon=10,
        position_resolution=0.01,
        angle_resolution=0.01,
        velocity_resolution=0.01,
        collision="centre-distance",
        circle_threshold=2.0,
        constant_speed=True,
        heading_window=0.2,
        name="paper",
    ),
    # ours: CommonRoad's KS model, 3 steering rates x 3 accelerations, fine fixed point, exact geometry
    "default": GameOptions(
        dynamics="ks",
        inputs=_grid((-0.4, 0.0, 0.4), (-3.0, 0.0, 2.0)),
        period_steps=5,
        collision="exact",
        name="default",
    ),
    # a small unicycle game: 3 accelerations x 3 yaw rates
    "unicycle": GameOptions(
        dynamics="unicycle",
        inputs=_grid((-3.0, 0.0, 2.0), (-0.3, 0.0, 0.3)),
        period_steps=5,
        collision="exact",
        name="unicycle",
    ),
}


def preset(name: str, **overrides) -> GameOptions:
    if name not in PRESETS:
        raise InputError(f"unknown preset {name!r} (known: {', '.join(PRESETS)})")
    return PRESETS[name].with_(**overrides).validate()
