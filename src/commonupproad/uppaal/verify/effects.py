"""What a move does to a state, learned from runs that hide the leaves the move does not look at.

A move's updates and its target's invariants are deterministic code over the variables they may touch
(:meth:`~commonupproad.uppaal.verify.network.Network.touched`).  Many moves look at few of those leaves:
a reset writes constants, a decision reads a counter, a process's update leaves every other field of
the struct it writes as it was.  For such a move the successor is a function of a few leaves of the
state, and computing it once per value of those leaves is enough.

The leaves the move needs are found by running it with the others *hidden*: each hidden leaf is a
:class:`Hidden` placeholder that raises :class:`HiddenRead` (and records itself) on every operation that
inspects a value (arithmetic, comparison, truth value, conversion, hashing, indexing, iteration).  It
can only be moved: assigned, copied into another variable, passed along.  When a run ends without
inspecting a hidden leaf, it took the same path, with the same checks, as on every state that agrees
with this one on the visible leaves, and each leaf it left is either a value computed from the visible
leaves and constants, or a hidden leaf moved (to its own place or another's).  That *effect* (constants
and moves per leaf, or "an invariant fails") is kept under the visible leaves' values and applied to
every such state without running the code.  When a run inspects a hidden leaf, that leaf becomes
visible and the run is repeated; effects learned with fewer visible leaves are dropped.  A move whose
effects are rarely reused stops learning and runs its code (see :class:`MoveEffects`).

Any other failure of a learning run (an evaluation error, anything raised without a hidden leaf
inspected) learns nothing: the caller runs the move's code on the real state, which raises the
reference's error where there is one.
"""
from __future__ import annotations

from contextlib import contextmanager
from operator import itemgetter
from typing import Callable, Optional

from ...errors import Error

#: the hidden leaves inspected since the list was last cleared (every :class:`Hidden` operation that
#: raises records its leaf here first, so an inspection is seen even where model code catches the error)
INSPECTED: list = []

_MISS = object()

#: whether effects that are not known yet are learned (False during the on-the-fly searches, which stop
#: at a first witness: learning pays over a whole exploration); known effects are used either way
LEARNING = [True]


@contextmanager
def learning(on: bool):
    """Learn new effects (or not) inside the block."""
    was = LEARNING[0]
    LEARNING[0] = on
    try:
        yield
    finally:
        LEARNING[0] = was


class HiddenRead(Error):
    """Model code inspected the value of a hidden state leaf."""

    def __init__(self, leaf: int):
        super().__init__(f"hidden state leaf {leaf} inspected")
        self.leaf = leaf


class Hidden:
    """The placeholder of state leaf ``leaf``: it can be moved around, never inspected."""

    __slots__ = ("leaf",)

    def __init__(self, leaf: int):
        self.leaf = leaf

    def _inspect(self, *args, **kwargs):
        INSPECTED.append(self.leaf)
        raise HiddenRead(self.leaf)

    def __repr__(self) -> str:
        return f"<hidden leaf {self.leaf}>"


#: every special method through which Python (or numpy, math, marshal) reads a value
INSPECTIONS = (
    "__bool__", "__int__", "__float__", "__index__", "__complex__", "__round__", "__trunc__", "__floor__",
    "__ceil__", "__abs__", "__neg__", "__pos__", "__invert__", "__hash__", "__eq__", "__ne__", "__lt__",
    "__le__", "__gt__", "__ge__", "__len__", "__iter__", "__getitem__", "__setitem__", "__contains__",
    "__call__", "__format__", "__reduce__", "__reduce_ex__", "__array__", "__copy__", "__deepcopy__",
    "__add__", "__radd__", "__sub__", "__rsub__", "__mul__", "__rmul__", "__truediv__", "__rtruediv__",
    "__floordiv__", "__rfloordiv__", "__mod__", "__rmod__", "__divmod__", "__rdivmod__", "__pow__",
    "__rpow__", "__and__", "__rand__", "__or__", "__ror__", "__xor__", "__rxor__", "__lshift__",
    "__rlshift__", "__rshift__", "__rrshift__", "__matmul__", "__rmatmul__",
)
for _name in INSPECTIONS:
    setattr(Hidden, _name, Hidden._inspect)
del _name


def visible_float(v):
    """A clock leaf as the namespace holds it (a float), a hidden one as it is."""
    return v if type(v) is Hidden else float(v)


class MoveEffects:
    """The learned effects of one move (or of the delay) of one location vector.

    ``leaves``: the state positions of every leaf of the variables the move may touch, in state order;
    ``probes()`` makes ``(load, read)`` (once, when the first effect is learned): ``load(probe)`` writes those variables of a probe state (a list) into the namespace, clocks as
    floats and hidden leaves as they are; ``read()`` returns those leaves from the namespace in the same
    order (clocks as ints, hidden leaves as they are; a clock value that is not an integer raises);
    ``run()`` runs the updates and returns whether the target's invariants hold; ``restore(state)``
    loads the real state into the namespace again.
    """

    __slots__ = ("leaves", "locs", "visible", "key", "table", "load", "read", "run", "restore", "on", "uses",
                 "reused", "trial", "resume", "variable")

    #: uses of the move's code before its effects are learned (a short search never pays for learning)
    WARMUP = 64
    #: uses after which a move whose learned effects were reused for fewer than half of them pauses learning
    #: (a move with none reused pauses after EARLY uses); it tries again when its uses have grown PAUSE-fold
    TRIAL = 64
    EARLY = 8
    PAUSE = 4
    #: the most leaves a move may need before it stops learning; past SINGLE leaves, an inspected leaf
    #: shows every leaf of its variable at once (one learning run per variable instead of per leaf)
    VISIBLE = 24
    SINGLE = 4
    #: the most effects kept per move
    LIMIT = 50_000

    def __init__(self, leaves: tuple, locs: tuple, probes: Callable, run: Callable, restore: Callable,
                 variable: Optional[dict] = None):
        self.leaves = leaves
        self.variable = variable or {}  # leaf position -> the positions of its variable's leaves
        self.locs = locs  # the target's locations
        self.visible: tuple = ()
        self.key = _key_of(())
        self.table: dict = {}
        self.load = probes  # () -> (load, read), generated when the first effect is learned
        self.read = None
        self.run, self.restore = run, restore
        self.on = True
        self.uses = 0
        self.reused = 0
        self.trial = (0, 0)  # (uses, reused) when the current trial began
        self.resume = 0  # while paused: the use from which it learns again

    def effect(self, state: tuple):
        """The effect of the move on ``state``: a function of the state giving its successor (generated
        by :func:`successor_function` once the effect is reused), ``None`` when an invariant fails, or
        ``_MISS`` when it cannot be said (the caller then runs the move's code)."""
        self.uses += 1
        if self.uses <= self.WARMUP or self.uses < self.resume or not (self.table or LEARNING[0]):
            return _MISS
        key = self.key(state)
        e = self.table.get(key, _MISS)
        if e is not _MISS:
            self.reused += 1
            if type(e) is tuple:  # reused for the first time: generate its function
                e = self.table[key] = successor_function(self.locs, *e)
            return e
        if not LEARNING[0]:
            return _MISS
        if len(self.table) >= self.LIMIT:
            self.on = False
            return _MISS
        if self.uses == self.resume:
            self.trial = (self.uses, self.reused)
        n, r = self.uses - max(self.trial[0], self.WARMUP), self.reused - self.trial[1]
        if n >= self.TRIAL and 2 * r < n or n >= self.EARLY and r == 0:
            self.resume = self.uses * self.PAUSE
            return _MISS
        return self.learn(state)

    def learn(self, state: tuple):
        """Learn the effect of the move on ``state`` (see :meth:`observe`)."""
        out = self.observe(state)
        if out is _MISS or out is None:
            if out is None:
                self.table[self.key(state)] = None
            return out
        shown = set(self.visible)
        consts, moves = [], []
        for p, v in zip(self.leaves, out):
            if type(v) is Hidden:
                if v.leaf != p:
                    moves.append((p, v.leaf))
            elif p not in shown or type(v) is not type(state[p]) or v != state[p]:
                consts.append((p, v))
        self.table[self.key(state)] = (consts, moves)
        return lambda s, _l=self.locs: apply_effect(s, _l, consts, moves)

    def outcome(self):
        """What a run on the loaded probe gives: the touched leaves, or None when an invariant fails."""
        return self.read() if self.run() else None

    def observe(self, state: tuple):
        """Run the code with every leaf but the visible ones hidden, until no hidden leaf is inspected:
        its :meth:`outcome`, or ``_MISS`` when the run failed for another reason or too many leaves
        are needed."""
        if self.read is None:
            self.load, self.read = self.load()
        while True:
            probe = list(state)
            shown = set(self.visible)
            for p in self.leaves:
                if p not in shown:
                    probe[p] = Hidden(p)
            del INSPECTED[:]
            failed = False
            out = None
            try:
                self.load(probe)
                out = self.outcome()
            except Exception:
                failed = True
            finally:
                self.restore(state)
            seen = [p for p in INSPECTED if p not in shown]
            del INSPECTED[:]
            if seen:
                if len(shown) >= self.VISIBLE:
                    self.on = False
                    return _MISS
                more = self.variable.get(seen[0], (seen[0],)) if len(shown) >= self.SINGLE else (seen[0],)
                self.visible = tuple(sorted(shown.union(more)))
                self.key = _key_of(self.visible)
                self.table.clear()
                continue
            if failed:
                return _MISS  # not about hidden leaves: the code itself says what happens
            return out


class GuardEffects(MoveEffects):
    """The guards of one location vector, learned the same way: ``run()`` evaluates them and returns
    the set of failed guards (bits), kept under the values of the leaves they inspect."""

    __slots__ = ()

    def outcome(self):
        return self.run()

    def learn(self, state: tuple):
        out = self.observe(state)
        if out is not _MISS:
            self.table[self.key(state)] = out
        return out


def _key_of(visible: tuple):
    if not visible:
        return _empty
    return itemgetter(*visible)


def _empty(state):
    return ()


def apply_effect(state: tuple, locs: tuple, consts: list, moves: list) -> tuple:
    """What :func:`successor_function` gives, without generating code (an effect used once)."""
    out = list(state)
    out[:len(locs)] = locs
    for p, v in consts:
        out[p] = v
    for p, q in moves:
        out[p] = state[q]
    return tuple(out)


def successor_function(locs: tuple, consts: list, moves: list) -> Callable:
    """The successor of a state with locations ``locs``, the leaves at the positions of ``consts`` set to
    their values and those of ``moves`` taken from the positions given (the other leaves as they are),
    as one generated function of the state: unchanged runs of leaves are slices."""
    n = len(locs)
    change = {p: f"_C{k}" for k, (p, _) in enumerate(consts)}
    change.update((p, f"_S[{q}]") for p, q in moves)
    pieces, run, prev = ["_L"], [], n
    for p in sorted(change):
        if p > prev:
            if run:
                pieces.append("(" + "".join(x + ", " for x in run) + ")")
                run = []
            pieces.append(f"_S[{prev}:{p}]")
        run.append(change[p])
        prev = p + 1
    if run:
        pieces.append("(" + "".join(x + ", " for x in run) + ")")
    pieces.append(f"_S[{prev}:]")
    ns = {"_L": tuple(locs)}
    ns.update((f"_C{k}", v) for k, (_, v) in enumerate(consts))
    exec(compile(f"def _successor(_S):\n    return {' + '.join(pieces)}\n", "<uppaal learned effect>", "exec"), ns)
    return ns["_successor"]


MISS = _MISS
