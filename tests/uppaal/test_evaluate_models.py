"""The evaluator on the shared UPPAAL models: the paper's generated models and the Stratego examples."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from commonupproad.geometry.circles import paper_check_collision, paper_circle_radius
from commonupproad.uppaal.lang.model import read_model
from commonupproad.uppaal.evaluate import EvaluationError, Evaluator

SHARED = Path(__file__).resolve().parents[2].parent / "shared" / "uppaal"
MODELS = sorted(SHARED.glob("*/*.xml")) if SHARED.is_dir() else []
RAMP = SHARED / "paper-exp1" / "ZAM_Ramp-1_1-T-1_generated_lanelet.xml"
needs_shared = pytest.mark.skipif(not RAMP.is_file(), reason=f"shared UPPAAL models not found under {SHARED}")


#: the largest models, evaluated by the slow run (``-m slow``)
SLOW_MODELS = {"ZAM_Ramp-1_1-T-1_generated_lanelet.xml", "DEU_Hhr-1_1_generated_lanelet.xml",
               "USA_US101-1_1_T-1_generated_lanelet.xml"}


@pytest.mark.parametrize("path", [pytest.param(p, marks=pytest.mark.slow if p.name in SLOW_MODELS else ())
                                  for p in MODELS] or [pytest.param(None, marks=pytest.mark.skip(
                                      reason=f"no shared UPPAAL models under {SHARED}"))],
                         ids=[p.name for p in MODELS] or ["no-shared"])
def test_shared_model_declarations_evaluate(path):
    """Global and system declarations of every shared model, and each instantiated process."""
    ev = Evaluator.from_model(path)
    model = read_model(path)
    if "paper-exp1" in str(path):
        assert {"i2d", "d2i", "getDisP2P", "check_collision", "check_inlane_laneNet"} <= set(ev.functions())
    if path == RAMP or "stratego" in str(path):  # every process / template (slow for the big paper models)
        for process in ev._instances:
            Evaluator.from_model(path, process=process)
        for t in model.templates:
            if not t.parameter.strip():
                Evaluator.from_model(path, template=t.name)


@pytest.fixture(scope="module")
def ramp() -> Evaluator:
    if not RAMP.is_file():
        pytest.skip(f"shared UPPAAL models not found under {SHARED}")
    return Evaluator.from_model(RAMP)


@needs_shared
def test_paper_fixed_point_helpers(ramp):
    assert ramp.call("i2d", 250) == 2.5
    assert ramp.call("d2i", 1.234) == 123
    assert ramp.call("d2i", -1.239) == -123  # fint truncates toward zero
    assert ramp.call("mTimeStep", 30.0) == pytest.approx(3.0)
    # lane 1 starts at (0,-150) left and (0,-500) right: 3.5 m apart
    assert ramp.eval("getDisP2P(laneNet[0].left.points[0], laneNet[0].right.points[0])") == 350
    assert ramp.eval("check_pts_num(laneNet[0].left.points)") == 50
    assert ramp.eval("check_pts_num(laneNet[10].left.points)") == 2
    assert ramp.call("same_sign", [1, 2, 0, 4]) is True
    assert ramp.call("same_sign", [1, -2, 3, 4]) is False
    assert ramp.eval("check_online(laneNet[0].left.points[0], laneNet[0].left.points[0], "
                     "laneNet[0].left.points[1])") is True


@needs_shared
def test_paper_corner_points():
    """calculateCornerPoints of the paper model (its declarations plus one corner array)."""
    ev = Evaluator.from_declarations(read_model(RAMP).declaration + "\nST_DPOINT cs[4];")
    ev.set("shapeEgo", {"center": {"x": 1000, "y": 200}, "width": 200, "length": 400, "orientation": 157})
    ev.call("calculateCornerPoints", "shapeEgo", "cs")
    a, c, s = 1.57, math.cos(1.57), math.sin(1.57)
    want = [(10.0 + 2.0 * c - 1.0 * s, 2.0 + 2.0 * s + 1.0 * c), (10.0 + 2.0 * c + 1.0 * s, 2.0 + 2.0 * s - 1.0 * c),
            (10.0 - 2.0 * c + 1.0 * s, 2.0 - 2.0 * s - 1.0 * c), (10.0 - 2.0 * c - 1.0 * s, 2.0 - 2.0 * s + 1.0 * c)]
    assert ev.get("cs") == [{"x": int(px * 100.0), "y": int(py * 100.0)} for px, py in want]


@needs_shared
def test_paper_dynamics_template_init():
    """egoDynamics.initCon on lane 1 of the ramp: C division (-351/2 == -175) decides the heading."""
    ev = Evaluator.from_model(RAMP, process="egoDynamics")
    ev.call("initCon", "varsEgo")
    v = ev.get("varsEgo")
    assert v["x"] == 0.0 and v["y"] == -3.25 and v["velocity"] == pytest.approx(3.0)
    assert v["orientation"] == math.atan2(-3.17 - -3.25, 0.4 - 0.0)


@needs_shared
def test_paper_check_collision_matches_engine_kernel(ramp):
    """The paper's own UPPAAL check_collision against the engine's paper_check_collision kernel."""
    rng = np.random.default_rng(3)
    threshold = ramp.get("THRESHOLD")
    for _ in range(300):
        x1, y1, x2, y2 = (int(v) for v in rng.integers(-800, 800, 4))
        o1, o2 = (int(v) for v in rng.integers(-314, 315, 2))
        l1, l2 = (int(v) for v in rng.integers(100, 600, 2))
        w1, w2 = (int(v) for v in rng.integers(80, 250, 2))
        r1 = {"center": {"x": x1, "y": y1}, "width": w1, "length": l1, "orientation": o1}
        r2 = {"center": {"x": x2, "y": y2}, "width": w2, "length": l2, "orientation": o2}
        got = ramp.call("check_collision", r1, r2, threshold)
        want = bool(paper_check_collision(x1, y1, o1, l1, w1, x2, y2, o2, l2, w2, float(threshold)))
        assert got == want, (r1, r2)
        assert ramp.call("compute_approximating_circle_radius", l1, w1) == int(paper_circle_radius(l1, w1))


@needs_shared
def test_stratego_cartpole_dynamics():
    ev = Evaluator.from_model(SHARED / "stratego" / "cartpole_model.xml", template="CartPole")
    ev.set("force", 10.0)
    ev.set("pole_vel", 0.5)
    ev.set("pole_ang", 0.1)
    g, mc, mp, half = 9.8, 1.0, 0.1, 0.5
    mass = mp + mc
    temp = (10.0 + mp * half * 0.5 ** 2 * math.sin(0.1)) / mass
    pole = (g * math.sin(0.1) - math.cos(0.1) * temp) / (half * (4.0 / 3.0 - mp * math.cos(0.1) ** 2 / mass))
    assert ev.call("temp") == pytest.approx(temp, rel=1e-15)
    assert ev.call("poleAcc") == pytest.approx(pole, rel=1e-15)
    assert ev.call("cartAcc") == pytest.approx(temp - mp * half * pole * math.cos(0.1) / mass, rel=1e-15)
    assert ev.get("pole_thresh") == pytest.approx(12 * 2 * math.pi / 360)
    with pytest.raises(EvaluationError, match="no template"):
        Evaluator.from_model(SHARED / "stratego" / "cartpole_model.xml", template="NoSuchTemplate")
