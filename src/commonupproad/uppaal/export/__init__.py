"""Export a timed game as a UPPAAL 5 (Stratego/TIGA) model plus its query file.

>>> xml_text, q_text = export_uppaal(game, "model.xml", "model.q")

Every game but PM dynamics is exported: the ``paper`` preset as the paper's own model (``paper``); KS,
unicycle and paper-dynamics games with any period, collision test and opponent model as the general
model (``general``: state vector, K-step periods with the predicates at every time step,
nondeterministic opponents as uncontrollable ``Opponent`` templates).

The package's parts:

* ``skeleton``: the XML document every model shares (declaration, templates, system line, queries), the
  controller's template, the query file, and the loader of the declaration texts;
* ``declarations/*.c``: the UPPAAL declaration texts (package data; the tests check them with the
  language front end's checker);
* ``paper``: the paper preset's model; ``general``: every other game's model and templates;
* ``dynamics``: per-dynamics parts (KS, unicycle, the paper's integer update); ``geometry``: the
  predicates' geometry, opponents and goal; ``circles``: the paper's two-circle collision test
  (``declarations/circles.c``, the one text both models use); ``swept``: continuous-time checking;
  ``data``: scenario and game data as ``const`` declarations.
"""
from __future__ import annotations

from pathlib import Path
from typing import Union

from ...errors import InputError
from .paper import ABSENT, goal_data, is_paper_game, model_declaration, model_xml, obstacle_table, road_segments_cm
from .skeleton import QUERIES, QUERY_FUNCTIONS, query_text


def general_model_xml(game) -> str:
    """The UPPAAL model of a non-paper-preset game (see ``general``); InputError if not exportable."""
    from .general import model_xml as general_xml

    return general_xml(game)


def export_uppaal(game, path_xml: Union[str, Path, None], path_q: Union[str, Path, None] = None
                  ) -> tuple[str, str]:
    """Write the UPPAAL model (and, with ``path_q``, its queries) of a game.

    The paper preset exports the paper's own model (``paper``); every other game with KS, unicycle or
    the paper's dynamics (any period, collision test and opponent model) exports through ``general``.
    Returns ``(xml_text, q_text)``; ``path_xml=None`` only builds the texts.  InputError (before any file
    is written) for what cannot be exported (PM dynamics).
    """
    from ...outputs import write_text_atomic

    check_export_size(game)
    xml_text = model_xml(game) if is_paper_game(game) else general_model_xml(game)
    if len(xml_text) > MAX_EXPORT_BYTES:
        raise InputError(f"the UPPAAL model would have {len(xml_text) / 2**20:.0f} MB, more than "
                         f"{MAX_EXPORT_BYTES / 2**20:.0f} MB; export a shorter horizon")
    q_text = query_text()
    if path_xml is not None:
        write_text_atomic(path_xml, xml_text)
    if path_q is not None:
        write_text_atomic(path_q, q_text)
    return xml_text, q_text


#: largest UPPAAL model written (its obstacle tables grow with the horizon's time steps)
MAX_EXPORT_BYTES = 64 * 2**20


def check_export_size(game) -> None:
    """Refuse, before building it, a model whose per-time-step tables alone exceed MAX_EXPORT_BYTES."""
    steps = game.horizon * game.k + 1
    obstacles = len(game.task.dynamic_obstacles) + len(game.task.static_obstacles)
    estimate = steps * (64 + 48 * obstacles)  # a few integers per obstacle and time step, as text
    if estimate > MAX_EXPORT_BYTES:
        raise InputError(f"the UPPAAL model of {steps} time steps and {obstacles} obstacles would exceed "
                         f"{MAX_EXPORT_BYTES / 2**20:.0f} MB; export a shorter horizon")


__all__ = ["ABSENT", "MAX_EXPORT_BYTES", "QUERIES", "QUERY_FUNCTIONS", "check_export_size", "export_uppaal",
           "general_model_xml", "goal_data", "is_paper_game", "model_declaration", "model_xml", "obstacle_table",
           "query_text", "road_segments_cm"]
