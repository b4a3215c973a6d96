"""The query layer: runs UPPAAL queries on the engine's game (``Model.query``, ``query.model``), with state
properties compiled over its layers (``query.expressions``).  Queries are parsed by the UPPAAL language
front end (``uppaal.lang.query``) into its typed syntax (``uppaal.lang.formula``); both are re-exported here."""
from ..uppaal.lang.formula import Control, Optimize, PathFormula, Query, QueryFile, SaveStrategy, Simulate
from ..uppaal.lang.query import QuerySyntaxError, parse_expression, parse_query, parse_query_file
from .errors import UnsupportedQuery
from .expressions import CompiledExpr, builtin_property, compile_expression
from .model import Model, QueryResult

__all__ = ["CompiledExpr", "Control", "Model", "Optimize", "PathFormula", "Query", "QueryFile", "QueryResult",
           "QuerySyntaxError", "SaveStrategy", "Simulate", "UnsupportedQuery", "builtin_property",
           "compile_expression", "parse_expression", "parse_query", "parse_query_file"]
