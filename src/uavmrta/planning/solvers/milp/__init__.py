"""The paper's MILP (equations 1 to 7) on HiGHS (``--solver milp``): an optimum, or a bound.

Two formulations of the same problem (``formulation``, default ``"auto"``):

- **route columns** (``"routes"``, chosen when the robots' site sets number at most
  `ROUTE_MAX_COLUMNS`, as on paper-size missions): a binary column per robot and set of sites
  it may visit, costed by the cheapest tour of the set (Held-Karp), so tours, flow conservation,
  subtours and budgets are settled inside the columns; explicit assignment ``y[t, k]`` as below,
  visits as sums of columns. Its LP relaxation is that of a set partitioning, much tighter than the arc
  model's: it proves the optimum of all 82 paper-size cases of the benchmark within 1 s (0.55 s
  at most), where the arc model proves 41% with GSECs and 17% with MTZ, leaving gaps of 5-35%
  on the others (benchmarks/results/milp.md).
- **arcs** (``"arcs"``, larger missions), the paper's model, described here.

Variables, per robot r_k (the paper's symbols):

- ``x[i, j, k]`` (binary): r_k flies from site a_i to a_j. Only arcs between the depot and the
  sites where r_k may do a task (``capable``), at finite cost, exist: the model never visits a
  site without a task of the robot, as every other solver.
- ``v[i, k]`` (binary): r_k visits a_i; ``v[0, k]``: r_k leaves the depot (flies at all).
- ``y[t, k]`` (binary, only where r_k is capable of task j_t): r_k performs j_t. The paper's
  equation 7 only asks that *some* robot with the sensor visits the site; explicit assignment
  variables say which one, so the plan assigns every task.
- ``u[i, k]`` (MTZ only, continuous in [1, n_k]): the order of a_i in r_k's tour (equation 5).
- ``z`` (MinMax only): the largest route cost, C_2.

Constraints:

- each task exactly once: ``sum_k y[t, k] = 1``;
- degrees (equations 3 and 4): arcs into and out of a_i both sum to ``v[i, k]``; out of the
  depot to ``v[0, k] <= 1``. The paper's equation 3 writes ``= 1``, which would force every robot
  to fly, whereas the paper's own MinSum plan on Laugui uses two of its four robots; an unused
  robot stays at the depot (empty route);
- linking, each a valid cut that tightens the LP: ``y[t, k] <= v[site(t), k]`` (a task only
  with a visit), ``v[i, k] <= sum_{t at a_i} y[t, k]`` (a visit only with a task, so a route
  lists the sites of its tasks), ``v[i, k] <= v[0, k]`` (a visit needs the robot to fly);
- subtour elimination, by default **generalised subtour elimination constraints** (GSECs)
  ``sum_{i, j in S} x[i, j, k] <= sum_{i in S - m} v[i, k]`` for every m in S: those of the
  two-site sets from the start (robots with at most 20 sites), the others as the LP or a
  solution shows them violated (see below). ``subtours="mtz"`` keeps the earlier model, MTZ
  with the Desrochers-Laporte lifting
  ``u_i - u_j + n_k x[i, j, k] + (n_k - 2) x[j, i, k] <= n_k - 1``, whose LP bound is far
  weaker (17% of the paper-size cases proven within 1 s, against 41% with GSECs);
- budgets B_k (equation 6), for robots that have one;
- symmetry breaking between identical robots (same costs, sensors and budget): the lower index
  flies if the higher does, and its route costs at least as much. Any plan can be permuted to
  meet both, so no optimum is lost, and the search does not explore every permutation.

GSECs are found in two ways. First, at the root, LP rounds: solve the LP relaxation, and for
each robot and visited site m a max flow from the depot to m on the arc values; a cut below
v[m, k] is a violated GSEC (cut-set form ``arcs into S >= v[m, k]``), added, and the LP solved
again (at most `_ROOT_SHARE` of the time). Then in the MIP by iterating: find the subtours of
the integer solution per robot, add their GSECs for every robot whose sites contain them, and solve
again with the best plan so far as HiGHS's start (``setSolution``), until a solution has none.
A solution without subtours is a plan; when HiGHS proved it optimal for the relaxed model it is
optimal for the full one. A solution with subtours is repaired (each robot's sites joined into
one tour by cheapest insertion) into a plan that may improve the incumbent. Every round's dual
bound is a bound of the full model (the rounds solve relaxations of it).

Objectives: MinSum minimises C_1 (equation 1). MinMax minimises z subject to z >= each route cost
(equation 2 made linear); the tie-break by the sum (`plan_key`) is a **second solve**: z is fixed
at its optimum and the sum minimised, starting from the first solution. A weighted sum
``z + w * C_1`` would either be lost within the MIP gap (tiny w) or trade C_2 for C_1 (larger w);
the second solve runs only when the first proved its optimum and time remains.

A starting solution (the GA-LNS's plan by default, or any ``start_plan`` given) gives the branch
and bound an incumbent from the first node, so a time limit always returns a plan at least as
good as the start. A start the model cannot take is logged and skipped (``start_objective``
None): one that visits a site where the robot has no task it can do, or breaks a budget by
more than `_BUDGET_TOLERANCE` (the checker allows 1e-6). ``stats`` report ``status``
(``"optimal"``, ``"time limit"``, ``"interrupted"``, or ``"unproven"`` when HiGHS found the
model infeasible yet a checked plan was in hand, a matter of its tolerances),
``objective_bound`` (the best dual bound on the objective) and ``gap`` (relative, as HiGHS
defines it: |objective - bound| / |objective|); both None when there is no finite dual bound
(the plan file would otherwise hold the non-standard JSON ``-Infinity`` and ``Infinity``).

The time limit covers everything (warm start, model building, every round, the second solve):
HiGHS gets the time left minus a margin for its own overshoot and the work after it (2% of the
limit, and up to `_ROUTE_MARGIN_S` more for route models over `_ROUTE_SMALL_COLUMNS` columns;
none once the warm start has used up the time), and the interrupt callbacks also check the
deadline. A ``stop`` event set during the solve interrupts HiGHS through the same callbacks
(checked between simplex iterations and MIP nodes) and returns the best plan so far; before
any plan exists, `KeyboardInterrupt`.

The arc model's MIP, given a time limit or a ``stop`` event, runs instead in a child process
(`uavmrta.planning.highs_process`) that is killed at the deadline or once ``stop`` is set: HiGHS
1.16's MIP root calls neither the interrupt callbacks nor checks its own time limit for long
stretches, and overran a 5 s limit by 11% on 50 sites (10 s by 69% on 100). The child streams
every incumbent HiGHS finds and its dual bound, so a killed run gives what an interrupted one
would; the margin is then `_CHILD_MARGIN_S`, for the work after the kill. The child is spawned
when the solve starts, its start-up (some 0.2 s) alongside the warm start. Only `_Solver._run`
knows where HiGHS runs; the LP rounds of the root separation stay in this process (the simplex
calls its interrupt callback), as do the route model and solves without a limit.
"""

from __future__ import annotations

import contextlib
import itertools
import logging
import math
import os
import sys
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_matrix

from uavmrta.errors import InfeasibleError, MissingExtraError
from uavmrta.planning.checker import check_plan
from uavmrta.planning.highs_process import HighsProcess, HighsProcessError
from uavmrta.planning.plan import Plan, plan_key, tour_cost
from uavmrta.planning.problem import ProblemData
from uavmrta.planning.solvers.base import Progress, SolveResult

log = logging.getLogger(__name__)

_MARGIN_SHARE = 0.02
"""Share of a time limit kept back from HiGHS: its own overshoot of ``time_limit`` and the work
after it (reading the solution, checking the plan) must fit in the 5% the limit allows."""
_MARGIN_MIN_S = 0.005
_ROUTE_MARGIN_S = 0.25
"""More margin for the larger route models, whose HiGHS runs in this process: HiGHS overran its
own time limit by 0.1 s on a route model of 13 000 columns (11 sites, 8 robots), its presolve
and first heuristics not stopping at the limit nor calling the interrupt callback (on the arc
model, before it ran in a child process: 0.1 s on 20 sites, 0.3 s on 50 and more). At most a
quarter of the time left."""
_CHILD_MARGIN_S = 0.05
"""More margin for the arc model, whose MIP runs in a child process killed at the deadline: the
work after the kill (reaping it, repairing the last incumbent's subtours, the statistics) took
0.01 to 0.03 s on 100 sites. At most a quarter of the time left."""
_ROUTE_SMALL_COLUMNS = 8000
"""Route models up to this size (paper-size: some 4000) stop within the 2% margin."""
ROUTE_MAX_COLUMNS = 2**14
"""Most route columns (sum over the robots of 2^sites) for the route model: 16 000 columns
(12 sites and 4 robots, 11 and 8) still prove their optimum within 1 s; 12 sites and 12
robots (49 000) did not find a bound in 1 s, and the arc model does better there."""
_BUDGET_TOLERANCE = 1e-9
"""Relative excess over a budget the model allows (route columns kept, starts accepted): a
start plan within the checker's looser tolerance but beyond this one is not given to HiGHS,
which could not take it (no column, or a budget row it breaks)."""
_PAIR_GSEC_MAX_SITES = 20
_ROOT_SHARE = 0.3
"""At most this share of the time left goes to the LP rounds of GSEC separation."""


@dataclass(frozen=True)
class MILPParams:
    """Tunables of the MILP solve."""

    mip_gap: float = 1e-6
    """Relative gap at which HiGHS stops (its default, 1e-4, would stop short of the optimum
    on float costs: brute force and the MILP must agree to 1e-6)."""
    warm_start: str = "ga-lns"
    """Solver whose plan starts the search: "ga-lns", "ga-paper" or "none"."""
    warm_start_share: float = 0.1
    """Share of a time limit given to the warm-start solver (with GSECs the MILP itself finds
    good plans fast: time is better spent on the bound)."""
    threads: int = 1
    """HiGHS threads (its MIP search is mostly serial; 1 keeps runs reproducible)."""
    formulation: str = "auto"
    """ "routes" (a column per site set and robot), "arcs" (the paper's arc model), or "auto":
    routes when the site sets of all robots number at most `ROUTE_MAX_COLUMNS`."""
    subtours: str = "gsec"
    """Subtour elimination: "gsec" (iterative generalised SECs) or "mtz" (the weaker MTZ)."""

    @staticmethod
    def from_mapping(options: Mapping[str, Any]) -> MILPParams:
        """Return the params from options, refusing unknown keys (``start_plan`` excepted)."""
        known = {k: v for k, v in options.items() if k in MILPParams.__dataclass_fields__}
        unknown = set(options) - set(known) - {"start_plan"}
        if unknown:
            raise ValueError(f"the MILP takes no option {', '.join(sorted(unknown))}")
        params = MILPParams(**known)
        if params.warm_start not in ("ga-lns", "ga-paper", "none"):
            raise ValueError(
                f"warm_start must be ga-lns, ga-paper or none, not {params.warm_start}"
            )
        if params.formulation not in ("auto", "routes", "arcs"):
            raise ValueError(f"formulation must be auto, routes or arcs, not {params.formulation}")
        if params.subtours not in ("gsec", "mtz"):
            raise ValueError(f"subtours must be gsec or mtz, not {params.subtours}")
        return params


@dataclass
class _Model:
    """Column layout of the MILP; arrays index columns of the HiGHS model."""

    arcs: list[NDArray[np.int64]]  # arcs[k]: (n, 2) site pairs (i, j) of robot k
    arc_col: list[NDArray[np.int64]]  # column of each arc
    arc_lookup: list[dict[tuple[int, int], int]]  # (i, j) -> column, per robot
    nodes: list[NDArray[np.int64]]  # nodes[k]: sites robot k may visit (depot excluded)
    visit_col: list[dict[int, int]]  # site -> column of v[i, k]; site 0: the robot flies
    order_col: list[NDArray[np.int64]]  # column of u[i, k] for each of nodes[k] (MTZ only)
    assign_col: dict[tuple[int, int], int]  # (t, k) -> column of y[t, k]
    z_col: int | None
    num_cols: int
    arc_costs: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))

    @property
    def cost_cols(self) -> NDArray[np.int64]:
        """Columns that carry a cost, in ``arc_costs`` order."""
        return np.concatenate(self.arc_col) if self.arc_col else np.zeros(0, np.int64)


class _Rows:
    """Accumulates sparse rows as (row, column, value) triplets with their bounds (plain lists:
    the arc model of 50 sites has some 20 000 rows, and numpy per row costs a quarter second)."""

    def __init__(self) -> None:
        self.r: list[int] = []
        self.c: list[int] = []
        self.v: list[float] = []
        self.lower: list[float] = []
        self.upper: list[float] = []

    def add(self, cols: Any, vals: Any, lower: float, upper: float) -> None:
        cols = [int(c) for c in cols]
        if isinstance(vals, (int, float)):
            vals = [float(vals)] * len(cols)
        self.r.extend([len(self.lower)] * len(cols))
        self.c.extend(cols)
        self.v.extend(float(v) for v in vals)
        self.lower.append(lower)
        self.upper.append(upper)

    def add_many(
        self,
        rows: NDArray[np.int64],
        cols: NDArray[np.int64],
        vals: NDArray[np.float64],
        count: int,
        lower: float,
        upper: float,
    ) -> None:
        """Add ``count`` rows at once: ``rows`` numbers them 0..count-1 locally."""
        self.r.extend((rows + len(self.lower)).tolist())
        self.c.extend(cols.tolist())
        self.v.extend(vals.tolist())
        self.lower.extend([lower] * count)
        self.upper.extend([upper] * count)

    def extend(self, other: _Rows) -> None:
        """Append the rows of ``other``."""
        self.r.extend(r + len(self.lower) for r in other.r)
        self.c.extend(other.c)
        self.v.extend(other.v)
        self.lower.extend(other.lower)
        self.upper.extend(other.upper)

    def csr(self, num_cols: int) -> Any:
        """Return the rows as a CSR matrix (for ``Highs.addRows``)."""
        return coo_matrix(
            (
                np.array(self.v, dtype=np.float64),
                (np.array(self.r, dtype=np.int64), np.array(self.c, dtype=np.int64)),
            ),
            shape=(len(self.lower), num_cols),
        ).tocsr()


def _identical_groups(problem: ProblemData) -> list[list[int]]:
    """Return the groups (two or more) of robots with the same costs, sensors and budget."""
    groups: list[list[int]] = []
    for k in range(problem.num_robots):
        for group in groups:
            first = group[0]
            if (
                problem.budget[first] == problem.budget[k]
                and np.array_equal(problem.carries[first], problem.carries[k])
                and np.array_equal(problem.cost[first], problem.cost[k])
            ):
                group.append(k)
                break
        else:
            groups.append([k])
    return [g for g in groups if len(g) > 1]


def _assignment_columns(
    problem: ProblemData, col: int
) -> tuple[dict[tuple[int, int], int], int | None, int]:
    """Number the columns both formulations share from ``col`` on: y[t, k] for every task and
    capable robot, then z (the longest route) under MinMax; return them and the next column."""
    assign_col: dict[tuple[int, int], int] = {}
    for t in range(problem.num_tasks):
        for robot in np.flatnonzero(problem.capable[:, t]):
            assign_col[(t, int(robot))] = col
            col += 1
    z_col = None
    if problem.objective == "minmax":
        z_col = col
        col += 1
    return assign_col, z_col, col


def _each_task_once(
    problem: ProblemData, assign_col: dict[tuple[int, int], int], rows: _Rows
) -> None:
    """Add the rows sum_k y[t, k] = 1: each task done exactly once, by a capable robot."""
    for t in range(problem.num_tasks):
        task_cols = [assign_col[(t, int(k))] for k in np.flatnonzero(problem.capable[:, t])]
        rows.add(task_cols, 1.0, 1.0, 1.0)


def _layout(problem: ProblemData, mtz: bool) -> tuple[_Model, _Rows]:
    """Return the columns and the rows of the model of ``problem``."""
    robots = problem.num_robots
    col = 0
    arcs, arc_col, arc_lookup, nodes, order_col = [], [], [], [], []
    arc_costs: list[NDArray[np.float64]] = []
    for k in range(robots):
        sites = np.unique(problem.task_site[problem.capable[k]])
        nodes.append(sites)
        stops = np.concatenate([[0], sites]).astype(np.int64)
        i, j = np.meshgrid(stops, stops, indexing="ij")
        keep = (i != j) & np.isfinite(problem.cost[k][i, j])
        pairs = np.stack([i[keep], j[keep]], axis=1).astype(np.int64)
        arcs.append(pairs)
        cols = np.arange(col, col + len(pairs), dtype=np.int64)
        arc_col.append(cols)
        arc_lookup.append(
            {(int(a), int(b)): int(c) for (a, b), c in zip(pairs.tolist(), cols, strict=True)}
        )
        arc_costs.append(problem.cost[k][pairs[:, 0], pairs[:, 1]])
        col += len(pairs)
    visit_col: list[dict[int, int]] = []
    for k in range(robots):
        visits = {}
        if len(nodes[k]):
            for s in (0, *nodes[k].tolist()):
                visits[int(s)] = col
                col += 1
        visit_col.append(visits)
    for k in range(robots):
        count = len(nodes[k]) if mtz else 0
        order_col.append(np.arange(col, col + count, dtype=np.int64))
        col += count
    assign_col, z_col, col = _assignment_columns(problem, col)
    model = _Model(
        arcs,
        arc_col,
        arc_lookup,
        nodes,
        visit_col,
        order_col,
        assign_col,
        z_col,
        col,
        np.concatenate(arc_costs) if arc_costs else np.zeros(0),
    )

    rows = _Rows()
    _each_task_once(problem, assign_col, rows)
    for k in range(robots):
        pairs, cols = arcs[k], arc_col[k]
        n = len(nodes[k])
        if n == 0:
            continue
        visit = visit_col[k]
        into: dict[int, list[int]] = {s: [] for s in visit}
        out_of: dict[int, list[int]] = {s: [] for s in visit}
        for (a, b), c in zip(pairs.tolist(), cols.tolist(), strict=True):
            out_of[a].append(c)
            into[b].append(c)
        tasks_at: dict[int, list[int]] = {s: [] for s in visit}
        for (t, kk), c in assign_col.items():
            if kk == k:
                tasks_at[int(problem.task_site[t])].append(c)
        for s, v in visit.items():  # degrees (eqs. 3 and 4): in = out = v
            rows.add([*into[s], v], [1.0] * len(into[s]) + [-1.0], 0.0, 0.0)
            rows.add([*out_of[s], v], [1.0] * len(out_of[s]) + [-1.0], 0.0, 0.0)
            if s == 0:
                continue
            rows.add([v, visit[0]], [1.0, -1.0], -math.inf, 0.0)  # a visit needs a flight
            # a visit only with a task there
            rows.add([v, *tasks_at[s]], [1.0] + [-1.0] * len(tasks_at[s]), -math.inf, 0.0)
            for c in tasks_at[s]:  # a task only with a visit (eq. 7 with assignment)
                rows.add([c, v], [1.0, -1.0], -math.inf, 0.0)
        lookup = arc_lookup[k]
        # GSECs of two-site sets, for robots with few sites: beyond, they are most of the rows
        # (20 000 on 50 sites and 8 robots) and HiGHS's presolve spends the time limit on them;
        # the root separation adds those the LP violates
        pairs_up_front = n <= _PAIR_GSEC_MAX_SITES and not mtz
        for a, b in itertools.combinations(nodes[k].tolist() if pairs_up_front else [], 2):
            pair = [c for c in (lookup.get((a, b)), lookup.get((b, a))) if c is not None]
            if len(pair) == 2:
                for s in (a, b):
                    rows.add([*pair, visit[s]], [1.0, 1.0, -1.0], -math.inf, 0.0)
        if mtz:  # MTZ with Desrochers-Laporte lifting, vectorised over arcs between task sites
            position = {int(s): p for p, s in enumerate(nodes[k])}
            inner = (pairs[:, 0] != 0) & (pairs[:, 1] != 0)
            if inner.any():
                a_, b_, c_arc = pairs[inner, 0], pairs[inner, 1], cols[inner]
                reverse = np.array(
                    [lookup.get((int(q), int(p)), -1) for p, q in zip(a_, b_, strict=True)]
                )
                ua = order_col[k][[position[int(s)] for s in a_]]
                ub = order_col[k][[position[int(s)] for s in b_]]
                m = len(a_)
                local = np.arange(m, dtype=np.int64)
                has_rev = reverse >= 0
                r_ = np.concatenate([local, local, local, local[has_rev]])
                cc = np.concatenate([ua, ub, c_arc, reverse[has_rev]])
                v_ = np.concatenate(
                    [
                        np.ones(m),
                        -np.ones(m),
                        np.full(m, float(n)),
                        np.full(int(has_rev.sum()), n - 2.0),
                    ]
                )
                rows.add_many(r_, cc, v_, m, -math.inf, n - 1.0)
        costs = arc_costs[k]
        if np.isfinite(problem.budget[k]):  # eq. 6
            rows.add(cols, costs, -math.inf, float(problem.budget[k]))
        if z_col is not None:  # z >= route cost of r_k (eq. 2)
            rows.add([*cols.tolist(), z_col], [*costs.tolist(), -1.0], -math.inf, 0.0)
    for group in _identical_groups(problem):
        for k, k2 in itertools.pairwise(group):
            if not visit_col[k]:
                continue
            # the lower index flies first and flies the longer route: any plan permutes to that
            rows.add([visit_col[k2][0], visit_col[k][0]], [1.0, -1.0], -math.inf, 0.0)
            rows.add(
                [*arc_col[k2].tolist(), *arc_col[k].tolist()],
                [*arc_costs[k2].tolist(), *(-arc_costs[k]).tolist()],
                -math.inf,
                0.0,
            )
    return model, rows


def _held_karp(cost: NDArray[np.float64], sites: NDArray[np.int64]) -> NDArray[np.float64]:
    """Return ``dp[mask, j]``: the cheapest path depot -> the sites of ``mask`` -> sites[j]
    (inf when j is not in mask), by popcount layers vectorised over the masks."""
    n = len(sites)
    inner = cost[np.ix_(sites, sites)]
    dp = np.full((1 << n, n), np.inf)
    for j in range(n):
        dp[1 << j, j] = cost[0, sites[j]]
    masks = np.arange(1 << n)
    popcount = np.array([bin(m).count("1") for m in range(1 << n)])
    for size in range(2, n + 1):
        layer = masks[popcount == size]
        for j in range(n):
            sel = layer[((layer >> j) & 1) == 1]
            prev = sel ^ (1 << j)
            dp[sel, j] = (dp[prev] + inner[:, j]).min(axis=1)
    return dp


@dataclass
class _RouteModel:
    """Route columns: ``lam[k, S]`` (binary) = r_k flies the cheapest tour of the site set S.

    Every set of sites r_k may visit is a column, at the cost of its cheapest tour (Held-Karp),
    dropped when that breaks r_k's budget: the tours, flow conservation, subtour elimination and
    the budgets hold inside each column, and the LP relaxation is that of a set partitioning,
    far tighter than any arc model's (MinMax included). Assignment ``y[t, k]`` as in the arc
    model; visits are sums of columns. Only for robots with few sites (2^n columns each).
    """

    nodes: list[NDArray[np.int64]]
    dp: list[NDArray[np.float64]]
    col_of: list[dict[int, int]]  # mask -> column, per robot
    route_col: list[NDArray[np.int64]]
    route_mask: list[NDArray[np.int64]]
    assign_col: dict[tuple[int, int], int]
    z_col: int | None
    num_cols: int
    arc_costs: NDArray[np.float64]  # cost of every route column, in route_col order
    cost_cols: NDArray[np.int64]

    def encode(self, problem: ProblemData, plan: Plan) -> NDArray[np.float64] | None:
        """Return the column values of ``plan``, or None when a route has no column (a site
        without a task the robot can do, or a site set whose cheapest tour breaks the budget)
        or a task goes to a robot without its sensor."""
        value = np.zeros(self.num_cols)
        longest = 0.0
        for k, route in enumerate(plan.routes):
            if not route:
                continue
            column = self.column(k, route)
            if column is None:
                return None
            value[column] = 1.0
            longest = max(longest, self.route_cost(problem, k, route))
        for t, k in enumerate(plan.assignment):
            if (t, k) not in self.assign_col:
                return None
            value[self.assign_col[(t, k)]] = 1.0
        if self.z_col is not None:
            value[self.z_col] = longest
        return value

    def _mask(self, k: int, route: Sequence[int]) -> int | None:
        position = {int(s): p for p, s in enumerate(self.nodes[k])}
        if not set(route) <= position.keys():
            return None
        return sum(1 << position[s] for s in set(route))

    def column(self, k: int, route: Sequence[int]) -> int | None:
        """Return the column of robot k's route (its site set), None if there is none."""
        mask = self._mask(k, route)
        return None if mask is None else self.col_of[k].get(mask)

    def route_cost(self, problem: ProblemData, k: int, route: Sequence[int]) -> float:
        """Return the cost the model gives robot k's route: the cheapest tour of its sites
        (not the route's own order); 0 for an empty route, inf for sites it cannot visit."""
        if not route:
            return 0.0
        mask = self._mask(k, route)
        return math.inf if mask is None else self._tour_cost(problem, k, mask)

    def _tour_cost(self, problem: ProblemData, k: int, mask: int) -> float:
        back = problem.cost[k][self.nodes[k], 0]
        return float((self.dp[k][mask] + back).min())

    def decode(self, problem: ProblemData, value: NDArray[np.float64]) -> Plan:
        routes = []
        for k in range(problem.num_robots):
            chosen = self.route_mask[k][value[self.route_col[k]] > 0.5]
            routes.append(self._tour(problem, k, int(chosen[0])) if len(chosen) else [])
        assignment = [-1] * problem.num_tasks
        for (t, k), c in self.assign_col.items():
            if value[c] > 0.5:
                assignment[t] = k
        return Plan.of(routes, assignment)

    def _tour(self, problem: ProblemData, k: int, mask: int) -> list[int]:
        """Return the cheapest tour of a site set, backwards through the Held-Karp table."""
        cost, sites, dp = problem.cost[k], self.nodes[k], self.dp[k]
        j = int(np.argmin(dp[mask] + cost[sites, 0]))
        order = []
        while True:
            order.append(int(sites[j]))
            prev = mask ^ (1 << j)
            if not prev:
                break
            j = int(np.argmin(dp[prev] + cost[sites, sites[j]]))
            mask = prev
        return order[::-1]


def _route_layout(problem: ProblemData) -> tuple[_RouteModel, _Rows]:
    """Return the route-column model of ``problem`` and its rows."""
    robots = problem.num_robots
    col = 0
    nodes, dps, col_of, route_col, route_mask, costs = [], [], [], [], [], []
    for k in range(robots):
        sites = np.unique(problem.task_site[problem.capable[k]]).astype(np.int64)
        nodes.append(sites)
        if len(sites) == 0:
            dps.append(np.zeros((1, 0)))
            col_of.append({})
            route_col.append(np.zeros(0, np.int64))
            route_mask.append(np.zeros(0, np.int64))
            costs.append(np.zeros(0))
            continue
        dp = _held_karp(problem.cost[k], sites)
        tour = (dp + problem.cost[k][sites, 0]).min(axis=1)
        tour[0] = np.inf  # the empty set: no column, the robot stays
        keep = np.isfinite(tour) & (tour <= problem.budget[k] * (1 + _BUDGET_TOLERANCE))
        masks = np.flatnonzero(keep)
        dps.append(dp)
        cols = np.arange(col, col + len(masks), dtype=np.int64)
        col += len(masks)
        col_of.append(dict(zip(masks.tolist(), cols.tolist(), strict=True)))
        route_col.append(cols)
        route_mask.append(masks)
        costs.append(tour[masks])
    assign_col, z_col, col = _assignment_columns(problem, col)
    model = _RouteModel(
        nodes,
        dps,
        col_of,
        route_col,
        route_mask,
        assign_col,
        z_col,
        col,
        np.concatenate(costs) if costs else np.zeros(0),
        np.concatenate(route_col) if route_col else np.zeros(0, np.int64),
    )
    rows = _Rows()
    _each_task_once(problem, assign_col, rows)
    for k in range(robots):
        cols, masks = route_col[k], route_mask[k]
        if not len(cols):
            continue
        rows.add(cols, 1.0, -math.inf, 1.0)  # one tour at most
        for p, site in enumerate(nodes[k].tolist()):
            visiting = cols[((masks >> p) & 1) == 1]
            tasks = [
                c for (t, kk), c in assign_col.items() if kk == k and problem.task_site[t] == site
            ]
            # a visit only with a task there; a task only with a visit
            rows.add(
                [*visiting, *tasks], [1.0] * len(visiting) + [-1.0] * len(tasks), -math.inf, 0.0
            )
            for c in tasks:
                rows.add([c, *visiting], [1.0] + [-1.0] * len(visiting), -math.inf, 0.0)
        if z_col is not None:
            rows.add([*cols.tolist(), z_col], [*costs[k].tolist(), -1.0], -math.inf, 0.0)
    for group in _identical_groups(problem):
        for k, k2 in itertools.pairwise(group):
            if not len(route_col[k]):
                continue
            rows.add(
                [*route_col[k2], *route_col[k]],
                [1.0] * len(route_col[k2]) + [-1.0] * len(route_col[k]),
                -math.inf,
                0.0,
            )
            rows.add([*route_col[k2], *route_col[k]], [*costs[k2], *(-costs[k])], -math.inf, 0.0)
    return model, rows


def _subtours(model: _Model, value: NDArray[np.float64]) -> list[tuple[int, list[int]]]:
    """Return (robot, sites) of every cycle of the solution that misses the depot."""
    found = []
    for k, (pairs, cols) in enumerate(zip(model.arcs, model.arc_col, strict=True)):
        chosen = pairs[value[cols] > 0.5]
        successor = {int(a): int(b) for a, b in chosen.tolist()}
        seen = {0}
        site = successor.get(0, 0)
        while site not in seen:
            seen.add(site)
            site = successor.get(site, 0)
        for first in successor:
            if first in seen:
                continue
            cycle = []
            site = first
            while site not in seen:
                seen.add(site)
                cycle.append(site)
                site = successor.get(site, first)
            found.append((k, cycle))
    return found


def _gsec_rows(model: _Model, cycles: list[list[int]]) -> _Rows:
    """Return the GSECs of each site set, for every robot whose sites contain it."""
    rows = _Rows()
    for cycle in cycles:
        members = set(cycle)
        for k, nodes in enumerate(model.nodes):
            if not members <= set(nodes.tolist()):
                continue
            lookup, visit = model.arc_lookup[k], model.visit_col[k]
            inside = [lookup[(a, b)] for a in cycle for b in cycle if (a, b) in lookup]
            everyone = [visit[s] for s in cycle]
            for m in cycle:
                rows.add(
                    [*inside, *everyone, visit[m]],
                    [1.0] * len(inside) + [-1.0] * len(everyone) + [1.0],
                    -math.inf,
                    0.0,
                )
    return rows


def _min_cut(
    capacity: NDArray[np.float64], sink: int, enough: float
) -> tuple[float, NDArray[np.bool_]]:
    """Return the max flow from node 0 to ``sink`` (stopping once it reaches ``enough``) and
    the sink side of a minimum cut (Edmonds-Karp on a dense matrix: a robot has few sites)."""
    residual = capacity.copy()
    n = len(residual)
    flow = 0.0
    while True:
        parent = np.full(n, -1)
        parent[0] = 0
        queue = [0]
        for u in queue:
            for w in np.flatnonzero((residual[u] > 1e-9) & (parent < 0)):
                parent[w] = u
                queue.append(int(w))
            if parent[sink] >= 0:
                break
        if parent[sink] < 0 or flow >= enough:
            return flow, parent < 0
        path, w = [], sink
        while w != 0:
            path.append((int(parent[w]), w))
            w = int(parent[w])
        push = min(residual[a, b] for a, b in path)
        for a, b in path:
            residual[a, b] -= push
            residual[b, a] += push
        flow += push


def _separate(model: _Model, value: NDArray[np.float64], tol: float = 1e-4) -> _Rows:
    """Return the GSECs (cut-set form: arcs into S >= v[m, k] for m in S) that an LP solution
    violates, one min cut from the depot to each visited site per robot."""
    rows = _Rows()
    for k, nodes in enumerate(model.nodes):
        if not len(nodes):
            continue
        stops = np.concatenate([[0], nodes])
        position = np.zeros(int(stops.max()) + 1, dtype=np.int64)
        position[stops] = np.arange(len(stops))
        pairs, cols = model.arcs[k], model.arc_col[k]
        a, b = position[pairs[:, 0]], position[pairs[:, 1]]
        capacity = np.zeros((len(stops), len(stops)))
        capacity[a, b] = value[cols]
        found: set[tuple[bytes, int]] = set()
        for p, site in enumerate(nodes.tolist(), start=1):
            visit = value[model.visit_col[k][site]]
            if visit < tol:
                continue
            flow, sink_side = _min_cut(capacity, p, visit)
            if flow >= visit - tol or (sink_side.tobytes(), p) in found:
                continue
            found.add((sink_side.tobytes(), p))
            entering = cols[~sink_side[a] & sink_side[b]]
            rows.add(
                [*entering.tolist(), model.visit_col[k][site]],
                [1.0] * len(entering) + [-1.0],
                0.0,
                math.inf,
            )
    return rows


def _repair(problem: ProblemData, model: _Model, value: NDArray[np.float64]) -> Plan | None:
    """Return the plan of a solution with subtours: each robot's sites in one tour (cheapest
    insertion into its depot tour), or None when a repaired tour breaks a budget."""
    assignment = [-1] * problem.num_tasks
    for (t, k), c in model.assign_col.items():
        if value[c] > 0.5:
            assignment[t] = k
    routes = []
    for k in range(problem.num_robots):
        cost = problem.cost[k]
        route = _depot_tour(model, k, value)
        wanted = {int(problem.task_site[t]) for t, kk in enumerate(assignment) if kk == k}
        for site in sorted(wanted - set(route)):
            stops = [0, *route, 0]
            extra = [
                cost[a, site] + cost[site, b] - cost[a, b] for a, b in itertools.pairwise(stops)
            ]
            best = int(np.argmin(extra))
            route.insert(best, site)
        routes.append(route)
    plan = Plan.of(routes, assignment)
    return plan if check_plan(problem, plan).ok else None


def _depot_tour(model: _Model, k: int, value: NDArray[np.float64]) -> list[int]:
    """Return robot k's route: its arcs followed from the depot."""
    chosen = model.arcs[k][value[model.arc_col[k]] > 0.5]
    successor = {int(a): int(b) for a, b in chosen.tolist()}
    route: list[int] = []
    site = successor.get(0, 0)
    while site != 0 and len(route) <= len(model.nodes[k]):
        route.append(site)
        site = successor.get(site, 0)
    return route


@contextlib.contextmanager
def _quiet_stdout() -> Iterator[None]:
    """Silence C-level stdout: HiGHS prints its banner there when first constructed."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 1)
            yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


def _import_highspy() -> Any:
    try:
        import highspy
    except ImportError as exc:  # a core dependency: only an outdated install lacks it
        raise MissingExtraError(
            "the MILP needs highspy: pip install 'highspy>=1.7' (or reinstall uavmrta)"
        ) from exc
    return highspy


def _highs(highspy: Any, stop: threading.Event | None, threads: int, deadline: float | None) -> Any:
    """Return a silent HiGHS instance that interrupts its solve once ``stop`` is set or the
    ``deadline`` (``time.perf_counter()``) has passed.

    The deadline is checked here as well as given as HiGHS's ``time_limit``: on 50 sites HiGHS
    overran its own limit by up to 0.3 s, its interrupt callbacks come often enough.
    Every instance gets the same ``threads``: HiGHS's thread scheduler is global, and an
    instance asking for another count than the first one's fails to solve.
    """
    with _quiet_stdout():
        h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    h.setOptionValue("threads", threads)
    if stop is not None or deadline is not None:

        def interrupt(event: Any) -> None:
            if (stop is not None and stop.is_set()) or (
                deadline is not None and time.perf_counter() > deadline
            ):
                event.interrupt()

        h.cbSimplexInterrupt += interrupt
        h.cbMipInterrupt += interrupt
    return h


def _start_vector(problem: ProblemData, model: _Model, plan: Plan) -> NDArray[np.float64] | None:
    """Return the column values of ``plan`` in the model's layout, or None when the model has
    no room for it: an arc it lacks (a site without a task the robot can do), a task given
    to a robot without its sensor, or a route over its budget beyond `_BUDGET_TOLERANCE`."""
    value = np.zeros(model.num_cols)
    for k, route in enumerate(plan.routes):
        lookup = model.arc_lookup[k]
        stops = [0, *route, 0] if route else []
        for a, b in itertools.pairwise(stops):
            if (a, b) not in lookup:
                return None
            value[lookup[(a, b)]] = 1.0
        if route and tour_cost(problem.cost[k], route) > problem.budget[k] * (
            1 + _BUDGET_TOLERANCE
        ):
            return None
        for s in route:
            value[model.visit_col[k][s]] = 1.0
        if route:
            value[model.visit_col[k][0]] = 1.0
        order = {int(s): p + 1 for p, s in enumerate(route)}
        for p, c in enumerate(model.order_col[k]):
            value[c] = order.get(int(model.nodes[k][p]), 1)
    for t, k in enumerate(plan.assignment):
        if (t, k) not in model.assign_col:
            return None
        value[model.assign_col[(t, k)]] = 1.0
    if model.z_col is not None:
        value[model.z_col] = max(tour_cost(problem.cost[k], r) for k, r in enumerate(plan.routes))
    return value


def _plan_of(problem: ProblemData, model: _Model, value: NDArray[np.float64]) -> Plan:
    """Return the plan a subtour-free MILP solution encodes."""
    routes = [_depot_tour(model, k, value) for k in range(problem.num_robots)]
    assignment = [-1] * problem.num_tasks
    for (t, k), c in model.assign_col.items():
        if value[c] > 0.5:
            assignment[t] = k
    return Plan.of(routes, assignment)


def _key(problem: ProblemData, plan: Plan) -> tuple[float, float]:
    return plan_key(
        problem.objective, [tour_cost(problem.cost[k], r) for k, r in enumerate(plan.routes)]
    )


def _start_values(
    problem: ProblemData, model: _Model | _RouteModel, plan: Plan
) -> NDArray[np.float64] | None:
    """Return the column values of ``plan`` for HiGHS's ``setSolution``, None if it has none."""
    if isinstance(model, _RouteModel):
        return model.encode(problem, plan)
    return _start_vector(problem, model, plan)


def _model_cost(
    problem: ProblemData, model: _Model | _RouteModel
) -> Callable[[int, Sequence[int]], float]:
    """Return the cost the model's symmetry rows see for robot k's route: the route's own
    for the arc model, the cheapest tour of its sites (its column's cost) for route columns."""
    if isinstance(model, _RouteModel):
        return lambda k, route: model.route_cost(problem, k, route)
    return lambda k, route: tour_cost(problem.cost[k], route)


def _usable_start(problem: ProblemData, model: _Model | _RouteModel, plan: Plan) -> Plan | None:
    """Return the start permuted for the symmetry rows (`_canonical`), or None (logged) when
    the model cannot take it: the solve then goes on without a start."""
    plan = _canonical(problem, plan, _model_cost(problem, model))
    if _start_values(problem, model, plan) is None:
        log.info(
            "starting plan ignored: the model has no room for it (a site without a task the "
            "robot can do, or a budget broken by more than %g relative)",
            _BUDGET_TOLERANCE,
        )
        return None
    return plan


def _canonical(
    problem: ProblemData, plan: Plan, cost: Callable[[int, Sequence[int]], float] | None = None
) -> Plan:
    """Return the plan with the routes of identical robots permuted as the symmetry breaking
    rows want them (longer first, by ``cost(k, route)``: the cost the model gives the route,
    by default its tour cost): otherwise HiGHS would reject it as a start."""
    if cost is None:
        cost = lambda k, route: tour_cost(problem.cost[k], route)  # noqa: E731
    routes = list(plan.routes)
    robot_of = list(range(problem.num_robots))
    for group in _identical_groups(problem):
        order = sorted(group, key=lambda k: (-cost(k, routes[k]), not routes[k], k))
        for new, old in zip(group, order, strict=True):
            robot_of[old] = new
        moved = [routes[old] for old in order]
        for new, route in zip(group, moved, strict=True):
            routes[new] = route
    return Plan.of(routes, [robot_of[k] for k in plan.assignment])


def _better(key: tuple[float, float], than: tuple[float, float] | None) -> bool:
    """Return whether a plan key beats another, objectives within HiGHS's tolerance tying (the
    MinMax second solve may lengthen the longest route by that much to shorten the sum)."""
    if than is None:
        return True
    tol = 1e-9 * abs(than[0]) + 2e-6
    if key[0] < than[0] - tol:
        return True
    return key[0] <= than[0] + tol and key[1] < than[1] - 1e-9 * abs(than[1])


def _warm_start_plan(
    problem: ProblemData,
    params: MILPParams,
    options: Mapping[str, Any],
    rng: np.random.Generator,
    time_limit: float | None,
    stop: threading.Event | None,
) -> Plan | None:
    """Return the plan to start from, if any, and only if it is feasible."""
    plan = options.get("start_plan")
    if plan is None and params.warm_start != "none":
        from uavmrta.planning.solvers.ga import solve_ga_paper
        from uavmrta.planning.solvers.lns import solve_ga_lns

        start_solver = solve_ga_lns if params.warm_start == "ga-lns" else solve_ga_paper
        limit = None if time_limit is None else time_limit * params.warm_start_share
        try:
            plan = start_solver(problem, rng=rng, time_limit=limit, stop=stop).plan
        except InfeasibleError:
            plan = None  # the MILP proves infeasibility, or finds a plan the GA missed
    if plan is None:
        return None
    if not isinstance(plan, Plan):
        raise ValueError("start_plan must be a Plan")
    report = check_plan(problem, plan)
    if not report.ok:
        log.info("starting plan ignored: %s", "; ".join(report.violations))
        return None
    return plan


@dataclass
class _Outcome:
    """What one (possibly multi-round) solve found."""

    plan: Plan | None
    status: str  # "optimal", "infeasible", "time limit", "interrupted", or HiGHS's word
    bound: float
    nodes: int
    rounds: int
    cuts: int


class _Solver:
    """Runs HiGHS on the model, adding GSECs until a solution has no subtour."""

    def __init__(
        self,
        highspy: Any,
        problem: ProblemData,
        model: _Model,
        lp: Any,
        params: MILPParams,
        seed: int,
        deadline: float | None,
        stop: threading.Event | None,
        child: HighsProcess | None = None,
        arrays: dict[str, Any] | None = None,
    ) -> None:
        self.highspy, self.problem, self.model, self.lp = highspy, problem, model, lp
        self.params, self.seed, self.deadline, self.stop = params, seed, deadline, stop
        self.child, self.arrays = child, arrays  # arrays: of the lp, for the child's jobs
        self.cuts = _Rows()

    def solve(self, start: Plan | None) -> _Outcome:
        """Return the best plan from ``start`` on (None if none), its status and the bound."""
        kind = self.highspy.HighsModelStatus
        h = self._fresh(incumbent=start is not None)
        best, best_key = start, None if start is None else _key(self.problem, start)
        bound, nodes, rounds = -math.inf, 0, 0
        while True:
            if self.stop is not None and self.stop.is_set():
                return _Outcome(best, "interrupted", bound, nodes, rounds, len(self.cuts.lower))
            left = self._left()
            if left is not None and left <= 0:
                return _Outcome(best, "time limit", bound, nodes, rounds, len(self.cuts.lower))
            try:
                status, info, value = self._run(h, best, left)
            except HighsProcessError as exc:
                if best is None:
                    raise
                # the child died (out of memory, a crash): the plan in hand is still checked
                # and valid, only unproven
                log.warning("%s: keeping the best plan so far", exc)
                return _Outcome(best, "error", bound, nodes, rounds, len(self.cuts.lower))
            rounds += 1
            nodes += int(info.mip_node_count)
            if status == kind.kInfeasible:
                # with a plan in hand (checked, and within the model's tolerances) this is
                # HiGHS's tolerances speaking, not a proof: keep the plan, unproven
                return _Outcome(best, "infeasible", bound, nodes, rounds, len(self.cuts.lower))
            if math.isfinite(info.mip_dual_bound):
                bound = max(bound, float(info.mip_dual_bound))
            optimal = status == kind.kOptimal
            stopped = self.stop is not None and self.stop.is_set()
            word = (
                "optimal"
                if optimal
                else "interrupted"
                if status == kind.kInterrupt and stopped
                else "time limit"
                if status in (kind.kTimeLimit, kind.kInterrupt)
                else "time limit"
                if status == kind.kTimeLimit
                else str(getattr(status, "name", status))
            )
            if value is None:
                return _Outcome(best, word, bound, nodes, rounds, len(self.cuts.lower))
            routes = isinstance(self.model, _RouteModel)
            gsec = self.params.subtours == "gsec" and not routes
            cycles = _subtours(self.model, value) if gsec else []  # type: ignore[arg-type]
            if routes:
                plan: Plan | None = self.model.decode(self.problem, value)  # type: ignore[attr-defined]
            elif not cycles:
                plan = _plan_of(self.problem, self.model, value)
            else:
                plan = _repair(self.problem, self.model, value)
                if plan is not None:
                    # the next round's start: its insertions may have reordered the route
                    # costs of identical robots, and a plan the model cannot take is no start
                    plan = _canonical(self.problem, plan)
                    if _start_values(self.problem, self.model, plan) is None:
                        plan = None
            if plan is not None:
                key = _key(self.problem, plan)
                if _better(key, best_key):
                    best, best_key = plan, key
            if not cycles:
                return _Outcome(best, word, bound, nodes, rounds, len(self.cuts.lower))
            new = _gsec_rows(self.model, [c for _, c in cycles])
            self._add(h, new)
            if not optimal:
                return _Outcome(best, word, bound, nodes, rounds, len(self.cuts.lower))

    def root_cuts(self, until: float | None, max_rounds: int = 50) -> float:
        """Add the GSECs that the LP relaxation violates, round by round, until it violates
        none (or ``until``); return the last LP bound.

        Without them the relaxation ignores subtours, its bound stays 10-20% below the
        optimum and the MIP finds one subtour solution after another; the LPs take
        milliseconds, the separation one small max flow per visited site and robot.
        """
        if self.params.subtours != "gsec" or isinstance(self.model, _RouteModel):
            return -math.inf
        integrality = self.lp.integrality_
        self.lp.integrality_ = []
        h = _highs(self.highspy, self.stop, self.params.threads, until)
        h.passModel(self.lp)
        self.lp.integrality_ = integrality
        if self.cuts.lower:
            self._add(h, self.cuts, keep=False)
        bound = -math.inf
        for _ in range(max_rounds):
            if self.stop is not None and self.stop.is_set():
                break
            if until is not None:
                left = until - time.perf_counter()
                if left <= 0:
                    break
                h.setOptionValue("time_limit", left)
            h.run()
            if h.getModelStatus() != self.highspy.HighsModelStatus.kOptimal:
                break
            bound = float(h.getInfo().objective_function_value)
            new = _separate(self.model, np.array(h.getSolution().col_value))
            if not new.lower:
                break
            self._add(h, new)
        return bound

    def _left(self) -> float | None:
        return None if self.deadline is None else self.deadline - time.perf_counter()

    def _fresh(self, incumbent: bool) -> Any:
        """Return a HiGHS instance with the model and the cuts so far (a `_InChild` when HiGHS
        runs in the child process); ``incumbent``: a plan exists already (a start, or the best
        so far)."""
        options: dict[str, Any] = {"mip_rel_gap": self.params.mip_gap, "random_seed": self.seed}
        if incumbent:
            # HiGHS's feasibility jump would only look for an incumbent, and on 50 sites it ran
            # 0.2 s past the time limit without an interrupt check
            options["mip_heuristic_run_feasibility_jump"] = False
        if isinstance(self.model, _RouteModel):
            # HiGHS's MIP presolve spends some 2 s on the route model's 10^4 columns (10 sites,
            # 4 robots) for hardly a reduction: off, the whole solve takes a few tenths
            options["presolve"] = "off"
        if self.child is not None:
            return _InChild({"threads": self.params.threads, **options})
        h = _highs(self.highspy, self.stop, self.params.threads, self.deadline)
        h.passModel(self.lp)
        for name, value in options.items():
            h.setOptionValue(name, value)
        if self.cuts.lower:
            self._add(h, self.cuts, keep=False)
        return h

    def _add(self, h: Any, rows: _Rows, keep: bool = True) -> None:
        if keep:
            self.cuts.extend(rows)
        if isinstance(h, _InChild):  # the child gets the cuts with each job
            return
        matrix = rows.csr(self.model.num_cols)
        h.addRows(
            len(rows.lower),
            np.array(rows.lower),
            np.array(rows.upper),
            matrix.nnz,
            matrix.indptr[:-1].astype(np.int32),
            matrix.indices.astype(np.int32),
            matrix.data,
        )

    def _run(
        self, h: Any, start: Plan | None, left: float | None
    ) -> tuple[Any, Any, NDArray[np.float64] | None]:
        """Run HiGHS once from ``start``; return its status, info and solution (if any).

        The one place that knows where HiGHS runs: in this process, or (a `_InChild` from
        `_fresh`) in the child process, which is killed at the deadline or on ``stop``, the
        result then being the last incumbent and bound it reported.
        """
        if left is not None and not isinstance(h, _InChild):  # the child has the deadline
            h.setOptionValue("time_limit", max(left, 1e-3))
        values = None if start is None else _start_values(self.problem, self.model, start)
        if start is not None and values is None:
            log.debug("the best plan so far does not fit the model: solving without it")
            start = None
        if isinstance(h, _InChild):
            assert self.child is not None
            result = self.child.solve(
                {
                    **(self.arrays or {}),
                    # the MinMax tie-break changes these two in the lp
                    "col_cost": np.asarray(self.lp.col_cost_),
                    "col_upper": np.asarray(self.lp.col_upper_),
                    "cuts": self._cut_arrays(),
                    "options": h.options,
                    "start": values,
                },
                self.deadline,
                self.stop,
            )
            status = getattr(self.highspy.HighsModelStatus, result.status)
            info, value = result, result.col_value
        else:
            if values is not None:
                solution = self.highspy.HighsSolution()
                solution.col_value = values.tolist()
                solution.value_valid = True
                h.setSolution(solution)
            h.run()
            status, info = h.getModelStatus(), h.getInfo()
            found = info.primal_solution_status == 2  # kSolutionStatusFeasible
            value = np.array(h.getSolution().col_value) if found else None
        if (
            start is not None
            and value is not None
            and not math.isclose(
                float(np.dot(self.lp.col_cost_, value)),
                info.objective_function_value,
                rel_tol=1e-7,
                abs_tol=1e-6,
            )
        ):
            # HiGHS 1.16 can report the optimum of a MIP started with setSolution yet return
            # the start's values; solve again without it rather than return a wrong plan.
            log.info("HiGHS returned its starting values, not its solution: solving without them")
            h = self._fresh(incumbent=True)
            return self._run(h, None, self._left())
        return status, info, value

    def _cut_arrays(self) -> dict[str, Any] | None:
        """Return the cuts so far as the plain arrays of a child job."""
        if not self.cuts.lower:
            return None
        matrix = self.cuts.csr(self.model.num_cols)
        return {
            "lower": np.array(self.cuts.lower),
            "upper": np.array(self.cuts.upper),
            "start": matrix.indptr[:-1].astype(np.int32),
            "index": matrix.indices.astype(np.int32),
            "value": matrix.data,
        }


@dataclass
class _InChild:
    """Stands for a HiGHS instance when the MIP runs in the child process (`HighsProcess`):
    the options of its solves; the model and the cuts go with each job."""

    options: dict[str, Any]


def _hlp(
    highspy: Any, model: _Model | _RouteModel, rows: _Rows, problem: ProblemData
) -> tuple[Any, dict[str, Any]]:
    """Return the HighsLp of the model, and its plain arrays (a child job's, `HighsProcess`:
    reading them back from the HighsLp, as lists, would take 0.1 s on 100 sites)."""
    col_cost = np.zeros(model.num_cols)
    col_lower = np.zeros(model.num_cols)
    col_upper = np.ones(model.num_cols)
    integer = np.ones(model.num_cols, dtype=np.int8)  # 1: integer, 0: continuous
    for k, cols in enumerate(getattr(model, "order_col", [])):
        col_lower[cols] = 1.0
        col_upper[cols] = max(1.0, float(len(model.nodes[k])))
        integer[cols] = 0
    if model.z_col is not None:
        # z is at least every task's cheapest round trip: a free bound for the LP
        round_trip = problem.cost[:, 0, problem.task_site] + problem.cost[:, problem.task_site, 0]
        round_trip = np.where(problem.capable, round_trip, np.inf)
        col_lower[model.z_col] = float(round_trip.min(axis=0).max()) if problem.num_tasks else 0.0
        col_upper[model.z_col] = math.inf
        integer[model.z_col] = 0
        col_cost[model.z_col] = 1.0
    else:
        col_cost[model.cost_cols] = model.arc_costs
    matrix = rows.csr(model.num_cols).tocsc()
    arrays = {
        "num_col": model.num_cols,
        "num_row": len(rows.lower),
        "col_cost": col_cost,
        "col_lower": col_lower,
        "col_upper": col_upper,
        "row_lower": np.array(rows.lower),
        "row_upper": np.array(rows.upper),
        "a_start": matrix.indptr.astype(np.int32),
        "a_index": matrix.indices.astype(np.int32),
        "a_value": matrix.data,
        "integrality": integer,
    }
    kinds = np.array([highspy.HighsVarType.kContinuous, highspy.HighsVarType.kInteger])
    lp = highspy.HighsLp()
    lp.num_col_ = model.num_cols
    lp.num_row_ = len(rows.lower)
    lp.col_cost_ = col_cost
    lp.col_lower_ = col_lower
    lp.col_upper_ = col_upper
    lp.row_lower_ = arrays["row_lower"]
    lp.row_upper_ = arrays["row_upper"]
    lp.integrality_ = kinds[integer].tolist()
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.start_ = arrays["a_start"]
    lp.a_matrix_.index_ = arrays["a_index"]
    lp.a_matrix_.value_ = arrays["a_value"]
    lp.a_matrix_.num_col_ = lp.num_col_
    lp.a_matrix_.num_row_ = lp.num_row_
    return lp, arrays


def _stopped_before_the_model(
    problem: ProblemData, params: MILPParams, start: Plan, started: float, formulation: str
) -> SolveResult:
    """Return the warm start's (checked) plan as an interrupted MILP result: no model, no
    bound."""
    objective = _key(problem, start)[0]
    return SolveResult(
        plan=start,
        solver="milp",
        params=asdict(params),
        run_time_s=time.perf_counter() - started,
        stats={
            "status": "interrupted",
            "highs_status": "not run",
            "objective": objective,
            "objective_bound": None,
            "gap": None,
            "start_objective": objective,
            "nodes": 0,
            "rounds": 0,
            "subtour_cuts": 0,
            "columns": None,
            "rows": None,
            "minmax_tie_break": "skipped" if problem.objective == "minmax" else "none",
            "formulation": formulation,
            "interrupted": True,
        },
    )


def solve_milp(
    problem: ProblemData,
    *,
    rng: np.random.Generator,
    time_limit: float | None = None,
    progress: Progress | None = None,
    options: Mapping[str, Any] | None = None,
    stop: threading.Event | None = None,
) -> SolveResult:
    """Return the MILP's best plan: optimal, or the incumbent at the time limit with its gap.

    Raise `InfeasibleError` when HiGHS proves that no plan meets every budget, or finds no plan
    before the time limit; `KeyboardInterrupt` when ``stop`` is set before any plan exists.
    """
    options = dict(options or {})
    params = MILPParams.from_mapping(options)
    started = time.perf_counter()
    route_columns = sum(
        2 ** len(np.unique(problem.task_site[problem.capable[k]]))
        for k in range(problem.num_robots)
    )
    formulation = params.formulation
    if formulation == "auto":
        formulation = "routes" if route_columns <= ROUTE_MAX_COLUMNS else "arcs"
    # the arc model's MIP runs in a child process, killed at the deadline or on stop (HiGHS's
    # MIP root does not stop); spawned now, its start-up runs alongside the warm start
    child = None
    if formulation == "arcs" and (time_limit is not None or stop is not None):
        child = HighsProcess()
    try:
        if child is not None:
            child.start()
        return _solve_milp(
            problem, params, options, rng, time_limit, progress, stop, started, formulation, child
        )
    finally:
        if child is not None:
            child.close()


def _solve_milp(
    problem: ProblemData,
    params: MILPParams,
    options: Mapping[str, Any],
    rng: np.random.Generator,
    time_limit: float | None,
    progress: Progress | None,
    stop: threading.Event | None,
    started: float,
    formulation: str,
    child: HighsProcess | None,
) -> SolveResult:
    deadline = None
    if time_limit is not None:
        deadline = started + time_limit - max(_MARGIN_MIN_S, _MARGIN_SHARE * time_limit)
    highspy = _import_highspy()
    start = _warm_start_plan(problem, params, options, rng, time_limit, stop)
    if stop is not None and stop.is_set():
        # stopped during the warm start: building the model (0.3-0.6 s on 100 sites, where the
        # stop latency was 0.6-0.9 s) would only delay the answer
        if start is None:
            raise KeyboardInterrupt("the MILP was stopped before it found a plan")
        if progress is not None:
            progress(1.0, _key(problem, start)[0])
        return _stopped_before_the_model(problem, params, start, started, formulation)
    model: _Model | _RouteModel
    if formulation == "routes":
        model, rows = _route_layout(problem)
    else:
        model, rows = _layout(problem, mtz=params.subtours == "mtz")
    lp, arrays = _hlp(highspy, model, rows, problem)
    start_objective = None
    if start is not None:
        start = _usable_start(problem, model, start)
    if start is not None:
        start_objective = _key(problem, start)[0]
    seed = int(rng.integers(0, 2**31 - 1))
    margin = (
        _CHILD_MARGIN_S
        if child is not None
        else _ROUTE_MARGIN_S
        if model.num_cols > _ROUTE_SMALL_COLUMNS
        else 0.0
    )
    if deadline is not None and margin:
        # (no margin once the warm start has overrun the deadline: it would move it later)
        deadline -= max(0.0, min(margin, 0.25 * (deadline - time.perf_counter())))
    solver = _Solver(highspy, problem, model, lp, params, seed, deadline, stop, child, arrays)
    now = time.perf_counter()
    root_bound = solver.root_cuts(
        None if deadline is None else now + _ROOT_SHARE * (deadline - now)
    )
    first = solver.solve(start)
    if first.status == "infeasible" and first.plan is None:
        raise InfeasibleError(
            "the MILP proves that no plan meets every budget"
            + ("" if np.isinf(problem.budget).all() else f" (budgets {problem.budget.tolist()})")
        )
    if first.plan is None:
        if first.status == "interrupted":
            raise KeyboardInterrupt("the MILP was stopped before it found a plan")
        raise InfeasibleError(
            f"the MILP found no plan within {time_limit:g} s (HiGHS: {first.status}); "
            "the model is not proven infeasible: give more time"
            if time_limit is not None
            else f"the MILP found no plan (HiGHS: {first.status})"
        )
    plan = first.plan
    optimal = first.status == "optimal"
    objective = _key(problem, plan)[0]
    bound = objective if optimal else min(max(first.bound, root_bound), objective)
    nodes, rounds = first.nodes, first.rounds
    interrupted = first.status == "interrupted"
    tie_break = "none"
    if model.z_col is not None:
        tie_break = "skipped"
        left = solver._left()
        if optimal and (left is None or left > 0.01) and not interrupted:
            # second solve: the sum of route costs, C_2 held at its optimum (HiGHS's row
            # tolerance, 1e-6, lets z sit that far below the longest route: allow as much)
            col_upper = np.array(lp.col_upper_)
            col_upper[model.z_col] = objective * (1 + 1e-9) + 2e-6
            lp.col_upper_ = col_upper
            second_cost = np.zeros(model.num_cols)
            second_cost[model.cost_cols] = model.arc_costs
            lp.col_cost_ = second_cost
            second = solver.solve(plan)
            if second.plan is not None:
                plan = second.plan
                # the tie-break may lengthen the longest route within HiGHS's tolerance
                objective = _key(problem, plan)[0]
            nodes, rounds = nodes + second.nodes, rounds + second.rounds
            interrupted = second.status == "interrupted"
            tie_break = "optimal" if second.status == "optimal" else second.status
    gap: float | None = (
        0.0 if optimal else (abs(objective - bound) / abs(objective) if objective else 0.0)
    )
    if not math.isfinite(bound):  # no dual bound: None, not -inf / inf (not JSON)
        bound_stat, gap = None, None
    else:
        bound_stat = bound
    if progress is not None:
        progress(1.0, objective)
    status = (
        "optimal"
        if optimal
        else "interrupted"
        if interrupted
        else "unproven"
        if first.status in ("infeasible", "error")
        else "time limit"
    )
    return SolveResult(
        plan=plan,
        solver="milp",
        params=asdict(params),
        run_time_s=time.perf_counter() - started,
        stats={
            "status": status,
            "highs_status": first.status,
            "objective": objective,
            "objective_bound": bound_stat,
            "gap": gap,
            "start_objective": start_objective,
            "nodes": nodes,
            "rounds": rounds,
            "subtour_cuts": len(solver.cuts.lower),
            "columns": model.num_cols,
            "rows": len(rows.lower),
            "minmax_tie_break": tie_break,
            "formulation": formulation,
            "interrupted": interrupted,
        },
    )
