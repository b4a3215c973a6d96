"""The drivability checker's process does not import matplotlib.pyplot, which the checker imports unused."""
import subprocess
import sys

CODE = """
import sys
from commonupproad.commonroad import validation as v
v._defer_pyplot()
from commonroad_dc.feasibility import solution_checker
import commonroad_dc.collision.collision_detection.scenario as cs
print('loaded' if 'matplotlib.figure' in sys.modules else 'deferred')
fig = cs.plt.figure()  # used after all: the real pyplot is imported and does the work
print(type(fig).__name__, type(sys.modules['matplotlib.pyplot']).__name__)
import matplotlib.pyplot as plt
assert plt.figure is cs.plt.figure
"""


def test_pyplot_deferred_in_the_checker_and_imported_when_used():
    out = subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True, timeout=120,
                         env={**__import__("os").environ, "MPLBACKEND": "Agg"})
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["deferred", "Figure", "module"]


def test_an_imported_pyplot_is_kept():
    code = ("import sys, matplotlib; matplotlib.use('Agg'); import matplotlib.pyplot as plt\n"
            "from commonupproad.commonroad import validation as v\n"
            "v._defer_pyplot()\n"
            "assert sys.modules['matplotlib.pyplot'] is plt\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
