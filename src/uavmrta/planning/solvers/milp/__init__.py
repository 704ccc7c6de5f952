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
- **arcs** (``"arcs"``, larger missions), the paper's model, described in `arc`.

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
(`highs.HighsProcess`) that is killed at the deadline or once ``stop`` is set: HiGHS
1.16's MIP root calls neither the interrupt callbacks nor checks its own time limit for long
stretches, and overran a 5 s limit by 11% on 50 sites (10 s by 69% on 100). The child streams
every incumbent HiGHS finds and its dual bound, so a killed run gives what an interrupted one
would; the margin is then `_CHILD_MARGIN_S`, for the work after the kill. The child is spawned
when the solve starts, its start-up (some 0.2 s) alongside the warm start. Only `_Solver._run`
knows where HiGHS runs; the LP rounds of the root separation stay in this process (the simplex
calls its interrupt callback), as do the route model and solves without a limit.

The modules: `solve` (`solve_milp`, the top-level solve), `params` (`MILPParams`), one per
formulation, `arc` (the arc model, its GSEC separation and the repair of subtours) and
`route_columns` (the route columns and Held-Karp), `formulation` (the `Formulation` protocol both
implement, all the rest sees of a model), `rows` (the rows and columns both share, and the
symmetry between identical robots), `warm_start` (the start plan), `rounds` (the rounds of HiGHS
solves, root separation and cuts included) and `highs` (HiGHS instances, the model as HiGHS
takes it, and the child process). The child's entry, `uavmrta.planning.highs_child`, sits
outside the package so that the child starts without importing it (see `highs`).
"""

from uavmrta.planning.solvers.milp.params import MILPParams
from uavmrta.planning.solvers.milp.rounds import _Solver
from uavmrta.planning.solvers.milp.route_columns import ROUTE_MAX_COLUMNS, _route_layout
from uavmrta.planning.solvers.milp.rows import _canonical
from uavmrta.planning.solvers.milp.solve import solve_milp
from uavmrta.planning.solvers.milp.warm_start import _start_values, _usable_start

__all__ = [
    "ROUTE_MAX_COLUMNS",
    "MILPParams",
    "_Solver",
    "_canonical",
    "_route_layout",
    "_start_values",
    "_usable_start",
    "solve_milp",
]
