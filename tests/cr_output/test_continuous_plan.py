"""plan on the crossing demo: sampled checking accepts a run that continuous checking and the drivability
checker's continuous (OBB-sum) check refuse; the continuous plan passes a 20-sub-step dense check."""
from __future__ import annotations

import numpy as np
import pytest

from commonupproad.commonroad.dense_check import dense_violations
from commonupproad.commonroad.validation import CONTINUOUS, FAIL, PASS
from commonupproad.planning import run_plan
from commonupproad.scenario import load_task
from commonupproad.scenario.demos import DEMOS


def solution_poses(path):
    from commonroad.common.solution import CommonRoadSolutionReader

    sol = CommonRoadSolutionReader.open(str(path))
    states = sol.planning_problem_solutions[0].trajectory.state_list
    return [s.time_step for s in states], np.array([[*s.position, s.orientation] for s in states])


@pytest.fixture(scope="module")
def plans(tmp_path_factory):
    """``get(time) -> (task, report)``: the crossing demo planned once per time mode, when a test asks for it."""
    root = tmp_path_factory.mktemp("crossing")
    path = DEMOS["crossing"].write(root)
    out = {}

    def get(time):
        if time not in out:
            opts = DEMOS["crossing"].options().with_(time=time)
            out[time] = run_plan(path, root / time, options=opts, gif=False, plots=False)
        return load_task(path), out[time]

    return get


def _verdicts(report):
    return {c["name"]: c["verdict"] for c in report.validation["checks"]}


@pytest.mark.slow
def test_sampled_plan_passes_valid_solution_but_not_the_continuous_checks(plans):
    task, r = plans("sampled")
    assert r.safe and r.time == "sampled"
    v = _verdicts(r)
    assert v["collision"] == PASS and r.validation["valid"]  # valid_solution accepts it ...
    assert v[CONTINUOUS] == FAIL  # ... the checker's swept volumes do not
    steps, poses = solution_poses(r.outputs["solution"])
    assert dense_violations(task, steps, poses, substeps=20, first_only=True)  # and it does clip the car


def test_continuous_plan_passes_the_dense_and_the_checkers_continuous_check(plans):
    task, r = plans("continuous")
    assert r.safe and r.time == "continuous"
    assert _verdicts(r)[CONTINUOUS] == PASS and r.validation["valid"]
    steps, poses = solution_poses(r.outputs["solution"])
    assert dense_violations(task, steps, poses, substeps=20) == []
