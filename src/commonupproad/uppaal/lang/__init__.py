"""The UPPAAL 5 language front end: lexer, parser, AST, types and the model checker of syntax and types,
usable without UPPAAL itself.

>>> result = check_model("model.xml")   # path or XML text
>>> result.ok, result.errors, result.warnings
>>> result.raise_if_errors()            # UppaalModelError (an InputError)
"""

from .checker import CheckResult, Diagnostic, UppaalModelError, check_model

__all__ = ["CheckResult", "Diagnostic", "UppaalModelError", "check_model"]
