"""Joint assignment of free robots to sectors: one decision for all, not first come.

Each robot has a value for each sector it could take (search it, or head for it);
a sector goes to at most one robot and a robot takes at most one sector, and the
total value is maximised (``scipy.optimize.linear_sum_assignment``). The order in
which robots enter as rows breaks exact ties; callers pass them in id order
(``Rules.canonical``) or in a random order drawn over it, never in list order.
"""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np
from scipy.optimize import linear_sum_assignment

_FORBIDDEN = -1e12


def assign(robots: Sequence[int], values: Mapping[int, Mapping[int, float]]) -> dict[int, int]:
    """Sector per robot maximising the total value; robots with no positive value stay out.

    Args:
        robots: the robots to assign, in the order that breaks exact ties.
        values: per robot, value of each sector it may take (only values > 0 count).

    Returns:
        robot -> sector, for the robots that take one.
    """
    if len(robots) == 1:
        i = robots[0]
        best = max(((v, -s) for s, v in values[i].items() if v > 0), default=None)
        return {} if best is None else {i: -best[1]}
    sectors = sorted({s for i in robots for s, v in values[i].items() if v > 0})
    if not sectors:
        return {}
    column = {s: k for k, s in enumerate(sectors)}
    n = len(robots)
    # one "stay" column per robot (value 0) so that nobody is forced into a sector
    matrix = np.full((n, len(sectors) + n), _FORBIDDEN)
    for row, i in enumerate(robots):
        matrix[row, len(sectors) + row] = 0.0
        for s, v in values[i].items():
            if v > 0:
                matrix[row, column[s]] = v
    rows, cols = linear_sum_assignment(matrix, maximize=True)
    return {robots[r]: sectors[c] for r, c in zip(rows, cols)
            if c < len(sectors) and matrix[r, c] > 0}
