"""An evaluator for UPPAAL's C-like declaration language over a concrete valuation (no automata).

>>> ev = Evaluator.from_model("model.xml")          # path or XML text; template=/params= or process=
>>> ev.set("x", 12); ev.set("obs[2].pos.x", 3); ev.get("x")
>>> ev.call("collide"), ev.call("step", 3), ev.eval("x + 2 * y > 3")
>>> s = ev.snapshot(); ...; ev.restore(s)           # or ev.copy()

Declarations and expressions are parsed and typed by :mod:`commonupproad.uppaal.lang`'s checker
(its first error is the evaluator's, at line:col) and the typed trees are compiled once, per
declaration, into Python functions (one ``def`` per UPPAAL function, variables as module globals of
a private namespace): every type, range and shape is the checker's.  Semantics, as UPPAAL documents
them:

* ``int`` is int[-32768,32767]; ``int[lo,hi]``, ``int8_t`` ... ``int32_t`` as declared; every store
  into a variable (assignment, initialiser, ++/--, parameter) outside its range is an error
  ``line:col: value v out of range [lo,hi]``; ``bool`` is [0,1] (storing 2 is an error). Return
  values are no variables: an ``int`` result is held to 32 bits only, a ``bool`` result is truth.
* 32-bit arithmetic: ``+ - *`` are computed exactly and checked where the value is observed;
  a value beyond 32 bits is an "integer overflow" error (UPPAAL silently wraps; because the ring
  operations agree modulo 2**32 every result that raises no error is UPPAAL's). ``/`` and ``%``
  truncate toward zero as in C; division by zero, shifts outside [0,31] are errors.
* ``double``, ``clock`` and ``hybrid clock`` values are IEEE doubles with C library results
  (``1.0/0`` is inf, ``sqrt(-1)`` NaN, ``round`` halves away from zero, ``fint`` truncates and
  fails beyond 32 bits); int operands are promoted; storing a double into an int is rejected.
* arrays and structs have value semantics (assignment and value parameters copy); ``&``
  parameters alias; out-of-bounds indices are errors when evaluated (a constant index in code that
  never runs is none); ``meta`` is accepted, ``scalar``, strings
  and the ``random*`` functions are rejected; ``min``/``max`` of two numbers are accepted as an
  extension; recursion is allowed (Python's stack depth is the limit).

Optimisations (``optimise=False`` turns them off; the tests compare both): one-expression functions
are inlined, ``for (i = a; i < N; i++)`` loops with a constant ``N`` become Python ranges (unrolled
up to four iterations), constant sub-expressions are folded and int intervals drop needless checks.
"""
from .evaluator import Evaluator
from .runtime import EvaluationError

__all__ = ["EvaluationError", "Evaluator"]
