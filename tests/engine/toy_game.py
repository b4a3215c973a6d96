"""A small hand-made game with the TimedGame interface, for brute-force engine tests."""
import numpy as np

from commonupproad.engine.fixpoint import E_REACH, E_SAFETY, REACH, SAFETY, UNTIL


class ToyGame:
    """Ego on an integer grid; actions move it; an opponent's move pushes it sideways.

    Unsafe: |y| > wall or x in a pit column at some times; goal: x >= goal_x.
    """

    def __init__(self, horizon=4, n_moves=2, seed=0, wall=2, goal_x=None):
        rng = np.random.default_rng(seed)
        self.horizon = horizon
        self.action_names = ("slow", "fast", "left", "right")
        self.deltas = np.array([[1, 0], [2, 0], [1, 1], [1, -1]])
        self.pushes = np.array([[0, 0], [0, 1], [0, -1]][:n_moves])
        self.wall = wall
        self.goal_x = 4 + seed % 4 if goal_x is None else goal_x
        self.pits = {(t, int(x), int(y)) for t in range(horizon + 1)
                     for x, y in zip(rng.integers(1, 8, size=4), rng.integers(-wall, wall + 1, size=4))}
        self.period = 1.0
        self.dim = 2

    n_actions = property(lambda self: len(self.deltas))
    n_moves = property(lambda self: len(self.pushes))

    def initial_state(self):
        return np.array([0, 0], dtype=np.int64)

    def _unsafe(self, x, y, t):
        return (np.abs(y) > self.wall) | np.array([(t, int(v), int(w)) in self.pits
                                                   for v, w in zip(np.ravel(x), np.ravel(y))]).reshape(np.shape(x))

    def check_states(self, q, t):
        q = np.atleast_2d(q)
        off = np.abs(q[:, 1]) > self.wall
        col = self._unsafe(q[:, 0], q[:, 1], t) & ~off
        return off, col, q[:, 0] >= self.goal_x

    def successors(self, q, t):
        from commonupproad.game.timed_game import Transitions

        q = np.atleast_2d(q)
        n, a, m = len(q), self.n_actions, self.n_moves
        nxt = q[:, None, None, :] + self.deltas[None, :, None, :] + self.pushes[None, None, :, :]
        # the "slow" action is not allowed when y != 0 (a guard)
        allowed = np.ones((n, a), dtype=bool)
        allowed[:, 0] = q[:, 1] == 0
        off = np.abs(nxt[..., 1]) > self.wall
        col = self._unsafe(nxt[..., 0], nxt[..., 1], t + 1) & ~off
        goal = nxt[..., 0] >= self.goal_x
        goal_safe = goal & ~(off | col)
        return Transitions(nxt.astype(np.int64), allowed, off, col, goal, goal_safe)

    def distance_to_goal(self, q):
        q = np.asarray(q)
        return np.maximum(self.goal_x - q[..., 0], 0).astype(float)


def brute_win(game, q, t, mode):
    """Game-tree evaluation without merging states (exponential, for small instances)."""
    if t == game.horizon:
        return mode in (SAFETY, E_SAFETY)
    tr = game.successors(q[None, :], t)
    universal = mode in (SAFETY, REACH, UNTIL)
    for a in range(game.n_actions):
        if not tr.allowed[0, a]:
            continue
        outcomes = []
        for m in range(game.n_moves):
            if mode in (REACH, E_REACH) and tr.goal[0, a, m]:
                outcomes.append(True)
            elif mode == UNTIL and tr.goal_safe[0, a, m]:
                outcomes.append(True)
            elif tr.unsafe[0, a, m]:
                outcomes.append(False)
            else:
                outcomes.append(brute_win(game, tr.nxt[0, a, m], t + 1, mode))
        if (all(outcomes) if universal else any(outcomes)):
            return True
    return False


def brute_winning_actions(game, q, t, mode):
    tr = game.successors(q[None, :], t)
    universal = mode in (SAFETY, REACH, UNTIL)
    acts = []
    for a in range(game.n_actions):
        if not tr.allowed[0, a]:
            continue
        outcomes = []
        for m in range(game.n_moves):
            if mode in (REACH, E_REACH) and tr.goal[0, a, m] or mode == UNTIL and tr.goal_safe[0, a, m]:
                outcomes.append(True)
            elif tr.unsafe[0, a, m]:
                outcomes.append(False)
            else:
                outcomes.append(brute_win(game, tr.nxt[0, a, m], t + 1, mode))
        if (all(outcomes) if universal else any(outcomes)):
            acts.append(a)
    return acts


def brute_reachable(game):
    """Every safe state reachable at each time, by plain recursion (no merging)."""
    layers = [{game.initial_state().tobytes(): game.initial_state()}]
    for t in range(game.horizon):
        nxt = {}
        for q in layers[t].values():
            tr = game.successors(q[None, :], t)
            for a in range(game.n_actions):
                for m in range(game.n_moves):
                    if tr.allowed[0, a] and not tr.unsafe[0, a, m]:
                        nxt[tr.nxt[0, a, m].tobytes()] = tr.nxt[0, a, m]
        layers.append(nxt)
    return layers


def brute_value(game, q, t, cost_fn, under=None, minimize=True):
    """Optimal expected cost by recursion (uniform opponent moves; the run ends at the goal)."""
    if t == game.horizon:
        return 0.0
    tr = game.successors(q[None, :], t)
    best = None
    for a in range(game.n_actions):
        if not tr.allowed[0, a] or (under is not None and not under(q, t, a)):
            continue
        total = 0.0
        for m in range(game.n_moves):
            if tr.goal[0, a, m]:
                total += cost_fn(tr.nxt[0, a, m], goal=True)
            elif tr.unsafe[0, a, m]:
                total += 1e6
            else:
                total += cost_fn(tr.nxt[0, a, m], goal=False) + brute_value(game, tr.nxt[0, a, m], t + 1, cost_fn,
                                                                            under, minimize)
        total /= game.n_moves
        if best is None or (total < best if minimize else total > best):
            best = total
    return np.inf if best is None else best
