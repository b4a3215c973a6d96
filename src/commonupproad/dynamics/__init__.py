"""Vehicle models as numba kernels (the paper's unicycle; KS and PM follow) and official parameters."""
from .unicycle import unicycle_flow, unicycle_samples, unicycle_step, unicycle_successors

__all__ = ["unicycle_flow", "unicycle_samples", "unicycle_step", "unicycle_successors"]
