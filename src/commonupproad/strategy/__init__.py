"""QTree, DecisionTree, UPPAAL strategy JSON IO, permissive-strategy trees.

* :class:`QTree` - a UPPAAL Stratego Q-forest strategy file, evaluated vectorised
  (``predict`` in stable-baselines3 style).
* :class:`DecisionTree` - an axis-aligned tree with actions in its leaves
  (``QTree.to_decision_tree()``), with exports to JSON, Python, C, DOT/PNG and UPPAAL.
* :func:`load_strategy` / :func:`save_strategy` (and ``loads_``/``dumps_``) - the
  validated JSON; faults raise :class:`StrategyFileError` naming the JSON path.

Split convention (UPPAAL's, as read by the authors' ``stratetrees`` package):
``low`` when ``value <= bound``, ``high`` when ``value > bound``.
"""
from .decision_tree import DecisionTree, from_qtree
from .io import (
    StrategyFileError,
    dumps_strategy,
    format_key,
    load_strategy,
    loads_strategy,
    parse_key,
    save_strategy,
    validate_strategy,
)
from .permissive import PermissiveTree
from .qtree import ObservationDim, QLeaf, QTree

__all__ = [
    "QTree",
    "QLeaf",
    "ObservationDim",
    "DecisionTree",
    "from_qtree",
    "StrategyFileError",
    "load_strategy",
    "loads_strategy",
    "save_strategy",
    "dumps_strategy",
    "validate_strategy",
    "parse_key",
    "format_key",
    "PermissiveTree",
]
