"""The compiled core of ``ga-lns``: ruin-and-recreate moves with annealing, in numba.

The search follows SISR (Christiaens and Vanden Berghe, "Slack induction by string removals for
vehicle routing problems", Transportation Science 54(2), 2020), the simplest method known to
reach the best vehicle-routing results, adapted to this problem's tasks and per-robot costs:

* ruin removes tasks, never bare sites: a string of consecutive sites from each of a few routes
  near a random site (all the robot's tasks there go), a few random tasks (so the measurements of
  one site can change robot one at a time), or every task of one to three robots;
* recreate puts the removed tasks back, site by site (random order, far from the depot first or
  close first), each where it adds least to the objective per task (a robot already at the site
  takes it for free; a budget is never exceeded by an insertion: a task that fits none is left
  out at a price and tried again by later moves), skipping each candidate position but the first
  with a small "blink" probability so that equal-looking plans are not always rebuilt the same
  way;
* or, instead of a ruin, a merge: every task of one or two robots goes to one other robot that
  can do them all (`_merge_routes`), which a ruin's reinsertion, pricing site by site, never
  chooses when specialists are cheaper per task;
* 2-opt, then or-opt, run on the routes the move changed;
* a trial plan is kept when ``f(trial) < f(current) - T ln U`` (simulated annealing), T falling
  geometrically over the run; the best plan seen is kept aside.

Plans live in flat arrays so that a move costs microseconds: ``routes[k, :lens[k]]`` the sites
robot k visits in order (depot left out), ``assign[t]`` the robot of task t, ``tasks_at[k, i]``
how many of robot k's tasks are at site i (k visits i exactly when it is positive),
``route_cost[k]``; the five travel together as a `PlanArrays`. The kernels take typed
NamedTuples, which numba passes as structs of arrays (and caches): the problem
(`SearchProblem`, read only), the tunables (`SearchParams`) and the plans (`SearchState`: the
current plan and the best seen, changed in place). Numba increfs every array of a struct
argument on each call, so the helpers called per task or per position (`_unassign`,
`_cheapest_position`...) take only the arrays they touch, and the two small per-move helpers
that take structs (`_key`, `_copy_plan`) are inlined; so arranged, the search runs as fast as
it did with loose arrays. The Python driver (`uavmrta.planning.solvers.lns`) builds the
structs once and calls `anneal` in chunks of moves so that it can watch the clock and the
user's stop request between them.

On costs without the triangle inequality (precomputed instances may have them) removing a site
can lengthen a route, even past its budget: such a plan has a positive excess, is priced for it,
and can never become the best plan, which is compared on left-out tasks, then excess, first.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit
from numpy.typing import NDArray

from uavmrta.planning.solvers.granular import changed_sites, granular_or_opt, granular_two_opt
from uavmrta.planning.solvers.two_opt import _two_opt

_TOLERANCE = 1e-9
_EXCESS_WEIGHT = 10.0

# Move kinds, in the order of their probabilities in `anneal`'s ``ruin_weights``: three ruins,
# then the merge of whole routes.
STRING, RANDOM_TASKS, WHOLE_ROUTES, MERGE = 0, 1, 2, 3


class SearchProblem(NamedTuple):
    """The problem as the compiled search reads it, built once per search (CSR lists for the
    per-task loops); never written."""

    cost: NDArray[np.float64]
    """``cost[k, i, j]``: robot k flying from site i to site j (site 0 the depot)."""
    task_site: NDArray[np.int64]
    capable: NDArray[np.bool_]
    """``capable[k, t]``: robot k carries task t's sensor and can reach its site in budget."""
    site_ptr: NDArray[np.int64]
    site_tasks: NDArray[np.int64]
    """The tasks at site i are ``site_tasks[site_ptr[i] : site_ptr[i + 1]]``."""
    budget: NDArray[np.float64]
    penalty: NDArray[np.float64]
    """Price of leaving a task out: the cheapest round trip to its site, times ten in the search."""
    neighbours: NDArray[np.int64]
    """``neighbours[i]``: the other sites (depot left out), nearest to site i first."""
    depot_distance: NDArray[np.float64]
    minmax: bool
    """The objective is the longest route (else the sum of the routes)."""


class SearchParams(NamedTuple):
    """The search's tunables (`uavmrta.planning.solvers.lns.LNSParams`) as the kernels read them."""

    ruin_weights: NDArray[np.float64]
    """Relative weights of the moves STRING, RANDOM_TASKS, WHOLE_ROUTES and MERGE."""
    order_weights: NDArray[np.float64]
    """Relative weights of the insertion orders: random, far from the depot first, close first."""
    mean_removed: float
    """SISR's c-bar."""
    max_string: int
    """SISR's L_max."""
    blink: float
    sum_weight: float
    budget_weight: float
    two_opt: bool
    near: int
    """Granular polish: the nearest sites of a route a 2-opt or or-opt move may join (0: full)."""


class PlanArrays(NamedTuple):
    """One plan in flat arrays (see the module docstring), changed in place by the kernels."""

    routes: NDArray[np.int64]
    lens: NDArray[np.int64]
    assign: NDArray[np.int64]
    tasks_at: NDArray[np.int64]
    route_cost: NDArray[np.float64]


class SearchState(NamedTuple):
    """The plans the search changes: the current plan, and the best plan seen."""

    current: PlanArrays
    best: PlanArrays


@njit(cache=True)
def seed_numba(seed: int) -> None:
    """Seed the generator numba's compiled code draws from (separate from numpy's)."""
    np.random.seed(seed)


@njit(cache=True)
def _route_cost(cost_k: NDArray[np.float64], route: NDArray[np.int64], length: int) -> float:
    """Cost of depot -> route -> depot; an empty route costs nothing (the robot stays)."""
    if length == 0:
        return 0.0
    total = 0.0
    previous = 0
    for p in range(length):
        total += cost_k[previous, route[p]]
        previous = route[p]
    return total + cost_k[previous, 0]


@njit(cache=True, inline="always")
def _key(problem: SearchProblem, plan: PlanArrays) -> tuple[float, float, float, float, float]:
    """Return a plan's sort key: (tasks left out, budget excess, objective, sum of route costs),
    and last the left-out tasks' penalty (for `_value`, not compared).

    A task is left out when no robot could take it back within its budget: SISR keeps such
    "absent" customers in the plan at a price rather than rejecting the move, so that the search
    moves on through tight budgets; every later move tries them again. The excess is positive
    only when the GA's plan was over a budget (reinsertion never breaks one), and the search
    then first removes it.
    """
    budget, penalty, minmax = problem.budget, problem.penalty, problem.minmax
    assign, route_cost = plan.assign, plan.route_cost
    missing = 0.0
    missing_penalty = 0.0
    for t in range(assign.shape[0]):
        if assign[t] < 0:
            missing += 1.0
            missing_penalty += penalty[t]
    excess = 0.0
    for k in range(route_cost.shape[0]):
        if route_cost[k] > budget[k] * (1.0 + _TOLERANCE):
            excess += route_cost[k] - budget[k]
    total = route_cost.sum()
    return missing, excess, (route_cost.max() if minmax else total), total, missing_penalty


@njit(cache=True)
def _value(
    key: tuple[float, float, float, float, float],
    minmax: bool,
    sum_weight: float,
    budget_weight: float,
) -> float:
    """The annealed value of a key: the objective plus the prices of left-out tasks and of
    cost over budgets."""
    plain = key[2] + sum_weight * key[3] if minmax else key[3]
    weight = budget_weight if budget_weight < np.inf else _EXCESS_WEIGHT
    return _EXCESS_WEIGHT * key[4] + weight * key[1] + plain


@njit(cache=True)
def _better(
    a: tuple[float, float, float, float, float], b: tuple[float, float, float, float, float]
) -> bool:
    """True when key ``a`` is lower than ``b`` beyond rounding, term by term (penalty aside)."""
    for i in range(4):
        scale = _TOLERANCE * max(1.0, abs(b[i])) if np.isfinite(b[i]) else 0.0
        if a[i] < b[i] - scale:
            return True
        if a[i] > b[i] + scale:
            return False
    return False


@njit(cache=True)
def _drop_site(routes: NDArray[np.int64], lens: NDArray[np.int64], k: int, site: int) -> None:
    n = lens[k]
    p = 0
    while routes[k, p] != site:
        p += 1
    for q in range(p, n - 1):
        routes[k, q] = routes[k, q + 1]
    lens[k] = n - 1


@njit(cache=True)
def _unassign(
    t: int,
    task_site: NDArray[np.int64],
    routes: NDArray[np.int64],
    lens: NDArray[np.int64],
    assign: NDArray[np.int64],
    tasks_at: NDArray[np.int64],
    changed: NDArray[np.bool_],
    removed: NDArray[np.int64],
    n_removed: int,
) -> int:
    """Take task t off its robot (and the site off the route if it was its last task there)."""
    k = assign[t]
    site = task_site[t]
    assign[t] = -1
    tasks_at[k, site] -= 1
    if tasks_at[k, site] == 0:
        _drop_site(routes, lens, k, site)
    changed[k] = True
    removed[n_removed] = t
    return n_removed + 1


@njit(cache=True)
def _unassign_robot_at(
    k: int,
    site: int,
    site_ptr: NDArray[np.int64],
    site_tasks: NDArray[np.int64],
    task_site: NDArray[np.int64],
    routes: NDArray[np.int64],
    lens: NDArray[np.int64],
    assign: NDArray[np.int64],
    tasks_at: NDArray[np.int64],
    changed: NDArray[np.bool_],
    removed: NDArray[np.int64],
    n_removed: int,
) -> int:
    """Take off robot k every task it has at ``site``."""
    for q in range(site_ptr[site], site_ptr[site + 1]):
        t = site_tasks[q]
        if assign[t] == k:
            n_removed = _unassign(
                t, task_site, routes, lens, assign, tasks_at, changed, removed, n_removed
            )
    return n_removed


@njit(cache=True)
def _ruin_strings(
    problem: SearchProblem,
    plan: PlanArrays,
    mean_removed: float,
    max_string: int,
    changed: NDArray[np.bool_],
    removed: NDArray[np.int64],
) -> int:
    """SISR's adjacent string removal: strings of sites from the routes nearest a random site."""
    site_ptr, site_tasks = problem.site_ptr, problem.site_tasks
    task_site, neighbours = problem.task_site, problem.neighbours
    routes, lens, assign, tasks_at = plan.routes, plan.lens, plan.assign, plan.tasks_at
    robots = lens.shape[0]
    used = 0
    total = 0
    for k in range(robots):
        if lens[k] > 0:
            used += 1
            total += lens[k]
    if used == 0:
        return 0
    string_max = min(float(max_string), total / used)
    routes_max = 4.0 * mean_removed / (1.0 + string_max) - 1.0
    routes_to_ruin = min(used, int(np.random.random() * routes_max) + 1)
    task_seed = task_site[np.random.randint(task_site.shape[0])]
    ruined = np.zeros(robots, dtype=np.bool_)
    n_ruined = 0
    n_removed = 0
    for c in neighbours[task_seed]:
        if n_ruined >= routes_to_ruin:
            break
        for k in range(robots):
            if ruined[k] or tasks_at[k, c] == 0:
                continue
            n = lens[k]
            p = 0
            while routes[k, p] != c:
                p += 1
            longest = min(float(n), string_max)
            length = int(np.random.random() * longest) + 1
            first = max(0, p - length + 1)
            last = min(p, n - length)
            start = first + np.random.randint(last - first + 1)
            sites = routes[k, start : start + length].copy()
            for site in sites:
                n_removed = _unassign_robot_at(
                    k, site, site_ptr, site_tasks, task_site, routes, lens, assign, tasks_at,
                    changed, removed, n_removed,
                )  # fmt: skip
            ruined[k] = True
            n_ruined += 1
            break
    return n_removed


@njit(cache=True)
def _ruin_random_tasks(
    problem: SearchProblem,
    plan: PlanArrays,
    mean_removed: float,
    changed: NDArray[np.bool_],
    removed: NDArray[np.int64],
) -> int:
    task_site = problem.task_site
    routes, lens, assign, tasks_at = plan.routes, plan.lens, plan.assign, plan.tasks_at
    tasks = assign.shape[0]
    wanted = min(tasks, int(np.random.random() * 2.0 * mean_removed) + 1)
    n_removed = 0
    for t in np.random.permutation(tasks)[:wanted]:
        if assign[t] < 0:
            continue
        n_removed = _unassign(
            t, task_site, routes, lens, assign, tasks_at, changed, removed, n_removed
        )
    return n_removed


@njit(cache=True)
def _ruin_routes(
    problem: SearchProblem, plan: PlanArrays, changed: NDArray[np.bool_], removed: NDArray[np.int64]
) -> int:
    """Take every task off one, two or three random robots that have some.

    Emptying two routes at once lets a robot carrying both their sensors take over both: one
    at a time, each route's tasks go back to a specialist that is cheaper per task.
    """
    task_site = problem.task_site
    routes, lens, assign, tasks_at = plan.routes, plan.lens, plan.assign, plan.tasks_at
    used = np.flatnonzero(lens > 0)
    if used.size == 0:
        return 0
    wanted = 1 + int(np.random.random() < 0.5) + int(np.random.random() < 0.25)
    victims = np.random.permutation(used)[: min(wanted, used.size)]
    n_removed = 0
    for t in range(assign.shape[0]):
        if assign[t] >= 0 and np.any(victims == assign[t]):
            n_removed = _unassign(
                t, task_site, routes, lens, assign, tasks_at, changed, removed, n_removed
            )
    return n_removed


@njit(cache=True)
def _merge_routes(problem: SearchProblem, plan: PlanArrays, changed: NDArray[np.bool_]) -> int:
    """Give every task of one or two random robots to one other robot that can do them all.

    The other robot's route (empty if it was idle) is followed by the given routes, a site
    they share kept once; the robot chosen is the one for which that joined tour is cheapest,
    and the polish that follows the move reorders it. Ruin and recreate cannot make this move:
    with specialists' routes emptied, reinsertion gives each site back to the robot cheapest per
    task there, a specialist again, never to the idle robot carrying both their sensors, whose
    single tour saves a whole route (15% of the plan on one 100-site case of the quality suite).
    With one robot's route given to an idle one, the move also swaps a route onto a robot with
    a lower cost factor. Returns the robot that took the tasks, -1 when none can.
    """
    cost, capable = problem.cost, problem.capable
    routes, lens, assign, tasks_at = plan.routes, plan.lens, plan.assign, plan.tasks_at
    used = np.flatnonzero(lens > 0)
    if used.size == 0:
        return -1
    robots, sites = tasks_at.shape
    given = np.random.permutation(used)[: 1 + int(used.size > 1 and np.random.random() < 0.5)]
    is_given = np.zeros(robots, dtype=np.bool_)
    is_given[given] = True
    tour = np.empty(sites, dtype=np.int64)
    best_robot, best_cost = -1, np.inf
    for k in range(robots):
        if is_given[k]:
            continue
        able = True
        for t in range(assign.shape[0]):
            if assign[t] >= 0 and is_given[assign[t]] and not capable[k, t]:
                able = False
                break
        if not able:
            continue
        n = _joined_tour(plan, k, given, tour)
        joined = _route_cost(cost[k], tour, n)
        if joined < best_cost:
            best_robot, best_cost = k, joined
    if best_robot < 0:
        return -1
    k = best_robot
    n = _joined_tour(plan, k, given, tour)
    routes[k, :n] = tour[:n]
    lens[k] = n
    changed[k] = True
    for g in given:
        tasks_at[k] += tasks_at[g]
        tasks_at[g] = 0
        lens[g] = 0
        changed[g] = True
    for t in range(assign.shape[0]):
        if assign[t] >= 0 and is_given[assign[t]]:
            assign[t] = k
    return k


@njit(cache=True)
def _joined_tour(
    plan: PlanArrays, k: int, given: NDArray[np.int64], tour: NDArray[np.int64]
) -> int:
    """Write robot k's route followed by the ``given`` robots' routes into ``tour``, every site
    once; return its length."""
    routes, lens = plan.routes, plan.lens
    seen = np.zeros(tour.shape[0], dtype=np.bool_)
    n = 0
    for r in range(given.shape[0] + 1):
        j = k if r == 0 else given[r - 1]
        for p in range(lens[j]):
            site = routes[j, p]
            if not seen[site]:
                seen[site] = True
                tour[n] = site
                n += 1
    return n


@njit(cache=True)
def _insertion_order(
    problem: SearchProblem,
    order_weights: NDArray[np.float64],
    removed: NDArray[np.int64],
    n_removed: int,
) -> NDArray[np.int64]:
    """Order the removed tasks site by site: random sites, far from the depot first, or close
    first; the tasks of one site stay together so that the second can join the first's robot."""
    task_site, depot_distance = problem.task_site, problem.depot_distance
    tasks = removed[:n_removed]
    draw = np.random.random() * order_weights.sum()
    site_key = np.random.random(depot_distance.size)
    if draw >= order_weights[0]:
        sign = -1.0 if draw < order_weights[0] + order_weights[1] else 1.0
        site_key = sign * depot_distance + 1e-9 * site_key
    key = np.empty(n_removed, dtype=np.float64)
    jitter = np.random.random(n_removed)
    for q in range(n_removed):
        site = task_site[tasks[q]]
        # sites far apart in key, tasks of one site adjacent in random order
        key[q] = site_key[site] * 1e6 + site + 1e-3 * jitter[q]
    return tasks[np.argsort(key)]


@njit(cache=True)
def _cheapest_position(
    cost_k: NDArray[np.float64], route: NDArray[np.int64], n: int, site: int, blink: float
) -> tuple[float, int]:
    """Return (added cost, position) of the cheapest place for ``site`` in a route, each
    position but the first priced skipped with probability ``blink``."""
    delta = np.inf
    position = -1
    for p in range(n + 1):
        if delta < np.inf and np.random.random() < blink:
            continue
        before = route[p - 1] if p > 0 else 0
        after = route[p] if p < n else 0
        d = cost_k[before, site] + cost_k[site, after] - cost_k[before, after]
        if d < delta:
            delta = d
            position = p
    return delta, position


@njit(cache=True)
def _recreate(
    problem: SearchProblem,
    plan: PlanArrays,
    order: NDArray[np.int64],
    capable: NDArray[np.bool_],
    blink: float,
    budget_weight: float,
    changed: NDArray[np.bool_],
) -> None:
    """Put the tasks of ``order`` back, site by site; a task no robot can take within its budget
    stays out (``assign`` -1). Robot k may take task t when ``capable[k, t]`` (the problem's, or
    fewer for `construct`'s per-robot tries).

    With a finite ``budget_weight`` a visit may take a route over its budget, priced at that
    weight per unit over (PyVRP's penalised infeasible space: a nearly full cheap route can
    take a site and shed another later); with ``inf`` budgets are hard.

    A robot already at the site takes what it can do for free. The rest go to the robot whose
    visit costs least per task it can take there, all of them at once: a robot carrying every
    sensor a site needs is then priced as one visit, not as the first of several. Under MinMax
    the longest route after the visit comes first.
    """
    cost, task_site, budget = problem.cost, problem.task_site, problem.budget
    minmax = problem.minmax
    routes, lens, assign, tasks_at, route_cost = plan
    robots = lens.shape[0]
    q = 0
    while q < order.size:
        site = task_site[order[q]]
        end = q
        while end < order.size and task_site[order[end]] == site:
            end += 1
        pending = order[q:end]
        done = np.zeros(pending.size, dtype=np.bool_)
        left = pending.size
        for i in range(pending.size):
            for k in range(robots):
                if tasks_at[k, site] > 0 and capable[k, pending[i]]:
                    assign[pending[i]] = k
                    tasks_at[k, site] += 1
                    done[i] = True
                    left -= 1
                    break
        while left > 0:
            highest = route_cost.max()
            best_key0 = np.inf
            best_key1 = np.inf
            best_robot = -1
            best_position = -1
            for k in range(robots):
                covered = 0
                for i in range(pending.size):
                    if not done[i] and capable[k, pending[i]]:
                        covered += 1
                if covered == 0:
                    continue
                delta, position = _cheapest_position(cost[k], routes[k], lens[k], site, blink)
                new_cost = route_cost[k] + delta
                over = max(0.0, new_cost - budget[k]) - max(0.0, route_cost[k] - budget[k])
                price = 0.0
                if over > _TOLERANCE * budget[k]:
                    if budget_weight == np.inf:
                        continue
                    price = budget_weight * over
                per_task = (delta + price) / covered
                key0 = max(new_cost, highest) + price if minmax else per_task
                if key0 < best_key0 - _TOLERANCE or (
                    key0 <= best_key0 + _TOLERANCE and per_task < best_key1
                ):
                    best_key0, best_key1 = key0, per_task
                    best_robot, best_position = k, position
            if best_robot < 0:
                break  # left out: fits no budget now; the next moves try again
            k = best_robot
            for i in range(pending.size):
                if not done[i] and capable[k, pending[i]]:
                    assign[pending[i]] = k
                    tasks_at[k, site] += 1
                    done[i] = True
                    left -= 1
            n = lens[k]
            for p in range(n, best_position, -1):
                routes[k, p] = routes[k, p - 1]
            routes[k, best_position] = site
            lens[k] = n + 1
            route_cost[k] = _route_cost(cost[k], routes[k], lens[k])
            changed[k] = True
        q = end


@njit(cache=True)
def _or_opt(tour: NDArray[np.int64], cost_k: NDArray[np.float64]) -> None:
    """Improve ``tour`` (depot at both ends) in place by moving segments of one to three sites
    elsewhere in it, kept in their direction, until no move shortens it: the exchange 2-opt
    lacks when a site is simply in the wrong place of a long tour."""
    n = tour.shape[0]
    buffer = np.empty(n, dtype=np.int64)
    improved = True
    while improved:
        improved = False
        # A move must gain a share of the whole tour, not of its own terms: those cancel, and
        # an absolute or move-relative margin below their rounding error cycles for ever.
        total = 0.0
        for q in range(n - 1):
            total += cost_k[tour[q], tour[q + 1]]
        margin = _TOLERANCE * max(1.0, total) if np.isfinite(total) else _TOLERANCE
        for length in range(1, 4):
            for i in range(1, n - length):
                j = i + length - 1  # segment tour[i..j]
                a, b = tour[i - 1], tour[j + 1]
                first, last = tour[i], tour[j]
                gain = cost_k[a, first] + cost_k[last, b] - cost_k[a, b]
                for p in range(n - 1):  # insert between tour[p] and tour[p + 1]
                    if p >= i - 1 and p <= j:
                        continue
                    u, v = tour[p], tour[p + 1]
                    added = cost_k[u, first] + cost_k[last, v] - cost_k[u, v]
                    if added < gain - max(margin, _TOLERANCE * abs(gain)):
                        segment = tour[i : j + 1].copy()
                        m = 0
                        for q in range(n):
                            if q < i or q > j:
                                buffer[m] = tour[q]
                                m += 1
                                if q == p:
                                    for r in range(length):
                                        buffer[m] = segment[r]
                                        m += 1
                        tour[:] = buffer
                        improved = True
                        break
                if improved:
                    break
            if improved:
                break


@njit(cache=True)
def _polish_changed(
    problem: SearchProblem,
    plan: PlanArrays,
    changed: NDArray[np.bool_],
    near: int,
    before: PlanArrays,
) -> None:
    """2-opt, then or-opt, the changed routes, and price them again; routes of more than
    ``2 near`` sites (``near`` > 0) by the granular versions (`granular`), which look only
    where a route differs from its version in ``before``, the others in full."""
    cost = problem.cost
    routes, lens, route_cost = plan.routes, plan.lens, plan.route_cost
    for k in range(lens.shape[0]):
        if not changed[k]:
            continue
        n = lens[k]
        if n >= 2:  # two sites: the reverse order may be cheaper on asymmetric costs
            tour = np.zeros(n + 2, dtype=np.int64)
            tour[1 : n + 1] = routes[k, :n]
            if near > 0 and 2 * near < n:
                active = changed_sites(tour, before.routes[k], before.lens[k])
                granular_two_opt(tour, cost[k], problem.neighbours, near, active)
                active = changed_sites(tour, before.routes[k], before.lens[k])  # and 2-opt's
                granular_or_opt(tour, cost[k], problem.neighbours, near, active)
            else:
                _two_opt(tour, cost[k])
                _or_opt(tour, cost[k])
            routes[k, :n] = tour[1 : n + 1]
        route_cost[k] = _route_cost(cost[k], routes[k], n)


@njit(cache=True, inline="always")
def _copy_plan(plan: PlanArrays, into: PlanArrays) -> None:
    """Copy a plan's five arrays into another plan's, in place."""
    into.routes[:] = plan.routes
    into.lens[:] = plan.lens
    into.assign[:] = plan.assign
    into.tasks_at[:] = plan.tasks_at
    into.route_cost[:] = plan.route_cost


@njit(cache=True)
def anneal(
    problem: SearchProblem,
    params: SearchParams,
    state: SearchState,
    moves: int,
    temperature_start: float,
    temperature_end: float,
) -> int:
    """Make ``moves`` ruin-and-recreate moves from ``state.current``; update ``state.best`` in
    place.

    The temperature falls geometrically from ``temperature_start`` to ``temperature_end`` over
    the moves. Under MinMax the annealed value is max + ``params.sum_weight`` x sum, so that
    moves shortening the other routes are not invisible. Returns how many moves were accepted.
    """
    current, best = state
    assign = current.assign
    cost, budget = problem.cost, problem.budget
    ruin_weights, order_weights = params.ruin_weights, params.order_weights
    mean_removed, max_string = params.mean_removed, params.max_string
    blink, budget_weight = params.blink, params.budget_weight
    robots = current.lens.shape[0]
    trial = PlanArrays(
        current.routes.copy(), current.lens.copy(), assign.copy(), current.tasks_at.copy(),
        current.route_cost.copy(),
    )  # fmt: skip
    trial_routes, trial_lens, trial_cost = trial.routes, trial.lens, trial.route_cost
    removed = np.empty(assign.shape[0], dtype=np.int64)
    left_out = np.flatnonzero(assign < 0)
    changed = np.zeros(robots, dtype=np.bool_)
    value = _value(_key(problem, current), problem.minmax, params.sum_weight, budget_weight)
    best_key = _key(problem, best)
    ratio = temperature_end / temperature_start if temperature_start > 0 else 1.0
    weights = ruin_weights.cumsum()
    accepted = 0
    for move in range(moves):
        temperature = temperature_start * ratio ** (move / max(moves, 1))
        _copy_plan(current, trial)
        changed[:] = False
        merged = -1
        draw = np.random.random() * weights[-1]
        if draw < weights[STRING]:
            n_removed = _ruin_strings(problem, trial, mean_removed, max_string, changed, removed)
        elif draw < weights[RANDOM_TASKS]:
            n_removed = _ruin_random_tasks(problem, trial, mean_removed, changed, removed)
        elif draw < weights[WHOLE_ROUTES]:
            n_removed = _ruin_routes(problem, trial, changed, removed)
        else:
            n_removed = 0
            merged = _merge_routes(problem, trial, changed)
            if merged < 0:
                continue
        for t in left_out:  # the tasks left out before this move are tried again
            removed[n_removed] = t
            n_removed += 1
        for k in range(robots):
            if changed[k]:
                trial_cost[k] = _route_cost(cost[k], trial_routes[k], trial_lens[k])
        order = _insertion_order(problem, order_weights, removed, n_removed)
        _recreate(problem, trial, order, problem.capable, blink, budget_weight, changed)
        if params.two_opt or merged >= 0:  # a joined tour is not worth pricing unpolished
            _polish_changed(problem, trial, changed, params.near, current)
        if (
            merged >= 0
            and budget_weight == np.inf
            and trial_cost[merged] > budget[merged] * (1 + _TOLERANCE)
        ):
            continue  # budgets hard (the default): insertions never break one, nor do merges
        trial_key = _key(problem, trial)
        trial_value = _value(trial_key, problem.minmax, params.sum_weight, budget_weight)
        if trial_value < value - temperature * np.log(np.random.random()):
            _copy_plan(trial, current)
            value = trial_value
            left_out = np.flatnonzero(assign < 0)
            accepted += 1
            if _better(trial_key, best_key):
                best_key = trial_key
                _copy_plan(current, best)
    return accepted


@njit(cache=True)
def construct(problem: SearchProblem, params: SearchParams, tries: int, plan: PlanArrays) -> bool:
    """Replace ``plan`` with the best plan built from nothing by `_recreate`: ``tries`` with
    the whole fleet, then one per robot k in which k takes every task it can do.

    Returns False (``plan`` unchanged) when every try left a task out. Plans built from empty
    routes try what moves out of the GA's plan may never reach: a robot carrying every sensor
    doing the whole mission, when specialised robots are cheaper per task but need two visits
    per site (on one 100-site case of the quality suite, one all-sensor robot's single tour is
    23% cheaper than the two specialists' the search otherwise settles on). The whole fleet's
    greedy starts the specialists there, so each robot also gets a try of its own.
    """
    task_site, capable = problem.task_site, problem.capable
    robots = plan.lens.shape[0]
    all_tasks = np.arange(task_site.shape[0])
    best_key = (0.0, 0.0, 0.0, 0.0, 0.0)  # read only once ``found``
    found = False
    for attempt in range(tries + robots):
        allowed = capable
        if attempt >= tries:  # robot k takes every task it can, the others the rest
            k = attempt - tries
            allowed = capable.copy()
            for t in range(task_site.shape[0]):
                if capable[k, t]:
                    allowed[:, t] = False
                    allowed[k, t] = True
        trial = PlanArrays(
            np.zeros_like(plan.routes), np.zeros_like(plan.lens), np.full_like(plan.assign, -1),
            np.zeros_like(plan.tasks_at), np.zeros_like(plan.route_cost),
        )  # fmt: skip
        changed = np.zeros(robots, dtype=np.bool_)
        order = _insertion_order(problem, params.order_weights, all_tasks, all_tasks.size)
        _recreate(problem, trial, order, allowed, params.blink, np.inf, changed)
        if np.any(trial.assign < 0):
            continue
        nothing = PlanArrays(  # every leg new
            trial.routes, np.zeros_like(trial.lens), trial.assign, trial.tasks_at, trial.route_cost
        )
        _polish_changed(problem, trial, changed, params.near, nothing)
        key = _key(problem, trial)
        if not found or _better(key, best_key):
            best_key = key
            found = True
            _copy_plan(trial, plan)
    return found
