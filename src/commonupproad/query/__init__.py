"""UPPAAL query language: parser (``parse_query``, ``parse_query_file``) and syntax tree (``query.ast``)."""
from .ast import Control, Optimize, PathFormula, Query, QueryFile, SaveStrategy, Simulate
from .parser import QuerySyntaxError, parse_expression, parse_query, parse_query_file

__all__ = ["Control", "Optimize", "PathFormula", "Query", "QueryFile", "QuerySyntaxError", "SaveStrategy",
           "Simulate", "parse_expression", "parse_query", "parse_query_file"]
