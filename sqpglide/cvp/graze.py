"""A touch of the stopping manifold, seen in the SQP's iterates: the first-crossing stop without
a maximizer.

The stop (Eqs. 4.31-4.33) ends the flight at the *first* crossing of Delta(x) = 0.  A flight
whose Delta dips to zero and rises again is feasible only as long as the dip stays above zero;
when the objective improves as the dip deepens, the supremum is at the touch, where the stop
jumps to the dip and the objective falls: the problem has no maximizer, and an SQP spends its
iteration budget approaching the touch.  :class:`GrazeWatch` sees it in the iterates: an
interior local minimum of Delta along the NLP's trajectory (a minimum at a step point before
the NLP's stop, Delta rising after it) within :data:`GRAZE_DEPTH` (relative to the stop's
scale) of zero on :data:`GRAZE_ITERATIONS` consecutive accepted iterations; it then stops the
SQP (as a callback raising StopIteration) and keeps what it saw in ``found``.
"""
from __future__ import annotations

import numpy as np

#: an interior minimum of Delta within this share of the stop's scale of zero counts as a touch
GRAZE_DEPTH = 1e-5
#: consecutive accepted iterations with a touch before the watch stops the SQP
GRAZE_ITERATIONS = 3


def interior_minimum(t: np.ndarray, D: np.ndarray) -> tuple[float, float] | None:
    """The lowest interior local minimum (time, value) of a profile D(t), or None: a point below
    its left neighbour (or equal) and strictly below its right one, not at either end."""
    if D.size < 3:
        return None
    i = np.flatnonzero((D[1:-1] <= D[:-2]) & (D[1:-1] < D[2:])) + 1
    if i.size == 0:
        return None
    k = i[np.argmin(D[i])]
    return float(t[k]), float(D[k])


class GrazeWatch:
    """A callback of the SQP on a CVP NLP with a stop (module docstring): the user's
    ``callback(x)`` first (its True or StopIteration stop as usual), then the touch test on the
    transcription ``tr``'s trajectory at x.  ``found``: None, or the iteration, the time of the
    touch and the depth of the dip (the stop function's units) where it stopped the SQP."""

    def __init__(self, tr, callback=None, depth: float = GRAZE_DEPTH, iterations: int = GRAZE_ITERATIONS):
        self.tr, self.callback = tr, callback
        self.limit = depth * float(tr.ocp.stop_scale)
        self.iterations = iterations
        self.seen = 0
        self.run = 0
        self.found = None

    def __call__(self, x):
        if self.callback is not None and self.callback(x) is True:
            return True
        self.seen += 1
        low = interior_minimum(*self.tr.stop_profile(x))
        # near zero from either side: a dip far below it is an infeasible iterate (a shooting
        # interval started under the manifold), not a touch
        self.run = self.run + 1 if low is not None and abs(low[1]) <= self.limit else 0
        if self.run >= self.iterations:
            self.found = {"iteration": self.seen, "t_touch": low[0], "depth": low[1]}
            raise StopIteration
        return False

    def message(self) -> str:
        """The one-line finding, for the result's message."""
        f = self.found
        return (f"no maximizer: the stop function's interior minimum fell to {f['depth']:.2g} at "
                f"t = {f['t_touch']:.1f} s (a touch of the stopping manifold; the first-crossing "
                f"problem's supremum is at the touch), stopped after {f['iteration']} iterations")
