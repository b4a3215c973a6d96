"""UPPAAL query language: parser (``parse_query``, ``parse_query_file``) and syntax tree (``query.ast``)."""
from .ast import Control, Optimize, PathFormula, Query, QueryFile, SaveStrategy, Simulate
from .model import Model, QueryResult, UnsupportedQuery
from .parser import QuerySyntaxError, parse_expression, parse_query, parse_query_file

__all__ = ["Control", "Model", "Optimize", "PathFormula", "Query", "QueryFile", "QueryResult", "QuerySyntaxError",
           "SaveStrategy", "Simulate", "UnsupportedQuery", "parse_expression", "parse_query", "parse_query_file"]
