"""``saveStrategy`` / ``loadStrategy`` for the engine's strategies, as JSON permissive trees.

A strategy is saved as a :class:`~commonupproad.strategy.permissive.PermissiveTree` document
(``"format": "commonupproad.permissive_tree"``): an exact set-valued decision tree over the
observation ``[t, *game.state_labels]`` (fixed-point integers), built from every explored state.
An ``OptimalStrategy`` is saved as its best action per state (its values are not saved).
Loading evaluates the tree on every state of the current game graph, which gives back exactly the
saved allowed sets when the game is the same; it is then usable in ``under``.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Union

import numpy as np

from ..engine.dp import OptimalStrategy
from ..engine.explore import GameGraph
from ..engine.fixpoint import PermissiveStrategy
from ..errors import InputError

Strategy = Union[PermissiveStrategy, OptimalStrategy]


def save_strategy(strategy: Strategy, game, path: Union[str, Path]) -> Path:
    """Write ``strategy`` as an exact permissive tree (JSON) to ``path`` (a learned one as UPPAAL QTree JSON)."""
    from ..engine.learn import LearnedStrategy
    from ..strategy.permissive import PermissiveTree, TreeError
    from .model import _permissive

    path = Path(path)
    _refuse_non_strategy_target(path)
    if isinstance(strategy, LearnedStrategy):
        try:
            strategy.save(path)
        except OSError as exc:
            raise InputError(f"cannot write strategy file {path}: {exc.strerror or exc}") from None
        return path
    kind = "optimal" if isinstance(strategy, OptimalStrategy) else "permissive"
    try:
        tree = PermissiveTree.from_strategy(_permissive(strategy), game)
    except TreeError as exc:
        raise InputError(f"cannot save strategy {strategy.name!r} as a tree: {exc}") from None
    tree.meta.update({"kind": kind, "saved_by": "commonupproad saveStrategy"})
    from ..outputs import write_text_atomic

    try:
        write_text_atomic(path, json.dumps(tree.to_dict()))
    except OSError as exc:
        raise InputError(f"cannot write strategy file {path}: {exc.strerror or exc}") from None
    return path


def _refuse_non_strategy_target(path: Path) -> None:
    """saveStrategy replaces only strategy files: a scenario, a query file or any other file at ``path`` is an
    input of someone and is never written over."""
    if path.is_dir():
        raise InputError(f"cannot write strategy file {path}: Is a directory")
    if not path.exists():
        return
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError):
        doc = None
    if not (isinstance(doc, dict) and ("format" in doc or "regressors" in doc or "statevars" in doc)):
        raise InputError(f"saveStrategy would write over {path}, which is not a strategy file; choose another name")


def load_strategy(path: Union[str, Path], game, graph: GameGraph, name: str) -> PermissiveStrategy:
    """Read a strategy saved by ``save_strategy`` and map it onto ``graph``'s states."""
    from ..strategy.permissive import FORMAT, PermissiveTree

    path = Path(path)
    from ..nesting import check_json_nesting
    from ..resources import read_text_file

    text = read_text_file(path, "strategy file")
    check_json_nesting(text, what=f"strategy file {path}: JSON")
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"strategy file {path} is not JSON: line {exc.lineno} column {exc.colno}: {exc.msg}") \
            from None
    if not isinstance(doc, dict):
        raise InputError(f"strategy file {path} is not a JSON object")
    if doc.get("format") != FORMAT:
        if "regressors" in doc or "statevars" in doc:
            return _load_qtree(doc, path, game, graph, name)
        raise InputError(f"strategy file {path} is not a {FORMAT} document")
    try:
        tree = PermissiveTree.from_dict(doc)
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        detail = f"missing member {exc}" if isinstance(exc, KeyError) else str(exc)
        raise InputError(f"strategy file {path} is malformed: {detail}") from None
    labels = ("t",) + tuple(game.state_labels)
    if tree.feature_names != labels:
        raise InputError(f"strategy file {path} observes {list(tree.feature_names)}, this game "
                         f"{list(labels)}")
    if tuple(tree.action_names) != tuple(game.action_names):
        raise InputError(f"strategy file {path} has actions {list(tree.action_names)}, this game "
                         f"{list(game.action_names)}")
    allowed = []
    for t in range(len(graph.succ)):
        layer = graph.layers[t]
        obs = np.column_stack([np.full(len(layer), t, dtype=np.int64), layer])
        allowed.append(np.asarray(tree.allowed_actions(obs), dtype=bool).reshape(len(layer), -1))
    objective = str(tree.meta.get("objective", "loaded"))
    return PermissiveStrategy(name, objective, graph.layers, allowed, tuple(game.action_names))


def _load_qtree(doc: dict, path: Path, game, graph: GameGraph, name: str) -> PermissiveStrategy:
    """A QTree in UPPAAL's JSON (as a learned strategy saves it) over this game's ``[t, *state]``."""
    from ..engine.verify import qtree_masks
    from ..strategy.io import StrategyFileError
    from ..strategy.qtree import QTree

    try:
        qtree = QTree.from_dict(doc)
    except (StrategyFileError, KeyError, TypeError, ValueError) as exc:
        raise InputError(f"strategy file {path} is not a valid UPPAAL Stratego QTree: {exc}") from None
    labels = ["t"] + list(game.state_labels)
    observed = list(doc.get("statevars", [])) + list(doc.get("pointvars", []))
    if observed != labels:
        raise InputError(f"strategy file {path} observes {observed}; this game's QTree observation is {labels} "
                         "(UPPAAL's own strategies for another model cannot drive this game)")
    if [str(a) for a in doc.get("actions", {}).values()] and len(doc.get("actions", {})) != len(game.action_names):
        raise InputError(f"strategy file {path} has {len(doc['actions'])} actions, this game "
                         f"{len(game.action_names)}")
    allowed = qtree_masks(graph, qtree)
    return PermissiveStrategy(name, "loaded QTree", graph.layers, allowed, tuple(game.action_names))
