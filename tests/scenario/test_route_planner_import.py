"""The route planner without its picture module: loaded only when the planner draws a picture."""
import subprocess
import sys

CODE = """
import sys
from commonupproad._route_planner import VISUALIZATION, planners
RoutePlanner, ReferencePathPlanner = planners()
import commonroad_route_planner.reference_path_planner as rpp
print('pyplot' if 'matplotlib.pyplot' in sys.modules else 'no-pyplot')
assert getattr(sys.modules[VISUALIZATION], '__stand_in__', False)
# the first call loads the real module and runs its debug_visualize (which fails on a route without points)
try:
    rpp.debug_visualize([1], None)
except AttributeError as exc:
    assert 'reference_path' in str(exc), exc
else:
    raise AssertionError('the real debug_visualize did not run')
real = sys.modules[VISUALIZATION]
assert not getattr(real, '__stand_in__', False) and real.__file__.endswith('visualization.py')
assert 'matplotlib.pyplot' in sys.modules
print('forwarded')
"""


def test_route_planner_loads_without_pyplot_and_forwards_the_debug_picture():
    out = subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["no-pyplot", "forwarded"]


def test_an_already_loaded_picture_module_is_kept():
    code = ("import sys, commonroad_route_planner.utility.visualization as v\n"
            "from commonupproad._route_planner import planners, VISUALIZATION\n"
            "planners()\n"
            "assert sys.modules[VISUALIZATION] is v\n"
            "import commonroad_route_planner.reference_path_planner as rpp\n"
            "assert rpp.debug_visualize is v.debug_visualize\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
