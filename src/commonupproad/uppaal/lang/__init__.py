"""The UPPAAL 5 language front end: lexer, parser, AST, types and the model checker of syntax and types,
usable without UPPAAL itself.

>>> result = check_model("model.xml")   # path or XML text
>>> result.ok, result.errors, result.warnings
>>> result.raise_if_errors()            # UppaalModelError (an InputError)
>>> result.model                        # the typed syntax trees: every Expr has its .type
>>> check_property(result.model, parse_query("E<> P.done && x > 1.5").formula.body)   # diagnostics
"""

from .checker import CheckedModel, CheckResult, Diagnostic, UppaalModelError, check_model, check_property

__all__ = ["CheckResult", "CheckedModel", "Diagnostic", "UppaalModelError", "check_model", "check_property"]
