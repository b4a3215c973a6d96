"""commonupproad: formally verified motion planning on CommonRoad scenarios.

The pipeline is the package layout: ``scenario`` -> ``dynamics``/``geometry``
-> ``game`` -> ``engine`` -> ``strategy`` -> ``commonroad``.
"""
from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("commonupproad")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.0.0"

__all__ = ["__version__"]
