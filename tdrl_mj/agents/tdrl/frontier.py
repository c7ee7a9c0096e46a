"""(`frontier_search`, a departure of `tdrl_plus`) The search for a gold not yet reached:
walk to the nearest way into a cell not yet stood on.

While the gold is out of sight, a pursuit of the final goal follows Q_G's rows, which start
from the type-level prior Q⁻_G (empty f_G): a prior that knows nothing of where the gold
is. On the held-out families that search was over half of TDRL's first-episode primitives,
and 1–3 % of them entered a cell not stood on before (REPORT, "Where the first episode
goes"): the rows lead back over the same cells. Until the gold is first reached, the
frontier rule replaces the table's choice there by the oldest exploration strategy there
is: go, by the shortest way over the transitions executed in this task, to the nearest cell
with a move never tried from it whose neighbour has not been stood on, and try it (there,
the untried move the table ranks best). Once the gold has been seen, "nearest" counts the
grid distance from the new cell to its last sighting as well (free space assumed), so the
search heads back toward it. Walls are learned the way every primitive learns them, by
bumping.

What the agent knows is what it always knows: the cells it has stood on, the transitions it
executed, the grid's shape (cell indices) and where it saw the gold. `nearest_frontier_move`
is the rule, a BFS cut short where no deeper cell can cost less;
`nearest_frontier_move_reference` is the same rule written as plainly as possible (every
open move of every reachable cell priced, the cheapest taken), tested equal.
"""
from __future__ import annotations

from collections import deque
from collections.abc import Callable, Sequence

from tdrl_mj.world.actions import MOVES

MOVE_STEPS: tuple[tuple[int, int, int], ...] = tuple(
    (int(action), dr, dc) for action, (dr, dc) in MOVES.items())
"""(action, drow, dcol) of the four moves, in action order."""
_STEP = {action: (dr, dc) for action, dr, dc in MOVE_STEPS}


class Frontier:
    """The grid's geometry and the moves tried at each cell, as the rule reads them."""

    def __init__(self, rows: int, cols: int, tried: Callable[[int, int], bool]) -> None:
        """`tried(cell, action)`: whether the primitive was executed at the cell in this task
        (the agent's `Confidence.executed`, which keeps that record already)."""
        self.rows, self.cols = rows, cols
        self.tried = tried

    def neighbour(self, cell: int, dr: int, dc: int) -> int | None:
        """The cell one move away, or None off the grid."""
        r, c = divmod(cell, self.cols)
        r, c = r + dr, c + dc
        if 0 <= r < self.rows and 0 <= c < self.cols:
            return r * self.cols + c
        return None

    def open_moves(self, cell: int, visited: Callable[[int], bool]) -> list[int]:
        """Moves never tried from `cell` whose neighbour has not been stood on."""
        out = []
        for action, dr, dc in MOVE_STEPS:
            if self.tried(cell, action):
                continue
            nxt = self.neighbour(cell, dr, dc)
            if nxt is not None and not visited(nxt):
                out.append(action)
        return out

    def step_action(self, cell: int, nxt: int) -> int:
        """The move that leads from `cell` to its neighbour `nxt`."""
        for action, dr, dc in MOVE_STEPS:
            if self.neighbour(cell, dr, dc) == nxt:
                return action
        raise ValueError(f"cells {cell} and {nxt} are not neighbours")


def _cost(frontier: Frontier, depth: int, nxt: int, goal: int | None) -> int:
    """What an open move costs the rule: the moves to its cell, and, when the gold's cell is
    known, one more and the grid distance from the new cell to it (free space assumed)."""
    if goal is None:
        return depth
    (r, c), (gr, gc) = divmod(nxt, frontier.cols), divmod(goal, frontier.cols)
    return depth + 1 + abs(r - gr) + abs(c - gc)


def nearest_frontier_move(frontier: Frontier, here: int, row: Sequence[float],
                          successors: Callable[[int], Sequence[int]],
                          visited: Callable[[int], bool], goal: int | None = None) -> int | None:
    """The next primitive of the frontier rule at `here`, or None when no open move is
    reachable over the executed transitions (then the table decides).

    The open move of least cost (`_cost`; ties: the cell the BFS reached first, then, at
    `here`, the move `row` ranks best), by a BFS from `here` over `successors`, the executed
    transitions: the move itself when it is at `here`, else the first step of the BFS tree's
    path to its cell. With no `goal` the cost is the BFS depth, so the BFS stops at the
    first cell with an open move."""
    def seen(cell: int) -> bool:
        return cell == here or visited(cell)

    parent, depth = {here: here}, {here: 0}
    queue = deque([here])
    best: tuple[int, int] | None = None   # (cost, cell); a tie keeps the cell reached first
    while queue:
        u = queue.popleft()
        if best is not None and depth[u] >= best[0]:
            break                                  # no cell this deep can cost less
        moves = frontier.open_moves(u, seen)
        if moves:
            cost = min(_cost(frontier, depth[u], frontier.neighbour(u, *_STEP[a]), goal)
                       for a in moves)
            if best is None or cost < best[0]:
                best = (cost, u)
                if goal is None:
                    break
        for v in successors(u):
            if v not in parent:
                parent[v], depth[v] = u, depth[u] + 1
                queue.append(v)
    if best is None:
        return None
    cell = best[1]
    if cell == here:
        return _best_move_here(frontier, here, row, seen, goal)
    while parent[cell] != here:
        cell = parent[cell]
    return frontier.step_action(here, cell)


def _best_move_here(frontier: Frontier, here: int, row: Sequence[float],
                    seen: Callable[[int], bool], goal: int | None) -> int:
    """Among the open moves at `here`, the cheapest, then the one `row` ranks best, then the
    first in action order."""
    return min(frontier.open_moves(here, seen),
               key=lambda a: (_cost(frontier, 0, frontier.neighbour(here, *_STEP[a]), goal),
                              -row[a], a))


def nearest_frontier_move_reference(frontier: Frontier, here: int, row: Sequence[float],
                                    successors: Callable[[int], Sequence[int]],
                                    visited: Callable[[int], bool],
                                    goal: int | None = None) -> int | None:
    """`nearest_frontier_move`, plainly: every reachable cell's BFS depth and rank, every
    open move of every one of them priced, the cheapest taken."""
    def seen(cell: int) -> bool:
        return cell == here or visited(cell)

    order, parent = [here], {here: here}
    for u in order:                       # the list grows as the BFS reaches cells
        for v in successors(u):
            if v not in parent:
                parent[v] = u
                order.append(v)
    depth = {here: 0}
    for v in order[1:]:
        depth[v] = depth[parent[v]] + 1
    priced = [(_cost(frontier, depth[u], frontier.neighbour(u, *_STEP[a]), goal),
               order.index(u), -row[a] if u == here else 0, a, u)
              for u in order for a in frontier.open_moves(u, seen)]
    if not priced:
        return None
    _, _, _, action, cell = min(priced)
    if cell == here:
        return action
    path = [cell]
    while parent[path[-1]] != here:
        path.append(parent[path[-1]])
    return frontier.step_action(here, path[-1])
