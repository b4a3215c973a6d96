"""Syntax and type checker for UPPAAL 5 XML models, usable without UPPAAL itself.

>>> result = check_model("model.xml")   # path or XML text
>>> result.ok, result.errors, result.warnings
>>> result.raise_if_errors()            # UppaalModelError (an InputError)
"""

from .checker import CheckResult, Diagnostic, UppaalModelError, check_model

__all__ = ["CheckResult", "Diagnostic", "UppaalModelError", "check_model"]
