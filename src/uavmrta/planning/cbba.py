"""A consensus-based bundle auction (CBBA) over a simulated lossy mesh (``--replan decentralised``).

After Choi, Brunet and How, "Consensus-based decentralized auctions for robust task allocation",
IEEE T-RO 25(4), 2009. Each robot k of a `ProblemData` (in flight: the remaining problem of
`uavmrta.planning.remaining`, node 0 its own start) is one agent that reads only its own rows:
``cost[k]``, ``capable[k]`` (its sensors and reach), ``budget[k]``. No agent sees another's
costs; all they exchange is the auction state below.

Each round has two phases:

1. **Bundle** (each agent alone): while some task improves on the agent's view of its winning
   bid, the agent inserts the task of best bid at its cheapest place in its own route and adds
   it to its bundle. A task at a site already in the route costs no detour (one stop does all
   of a robot's tasks there). A task whose insertion would take the tour over the budget gets
   no bid. Bids are costs, the lower the better (ties: the lower robot index):

   - MinSum: the marginal cost of the insertion (the tour's cost increase);
   - MinMax: the tour's whole cost after the insertion, so that a robot with a long route
     bids high and the longest route is what the auction keeps short.

   Each bid is warped to at least the previous bid in the bundle (bid warping, Johnson, Ponda,
   Choi and How, 2010): the bids along a bundle then never improve, the diminishing-gain
   condition CBBA's convergence proof needs. MinMax bids already satisfy it (a tour only grows).
2. **Consensus**: every agent broadcasts its state every round, to every other (the multicast
   mesh: diameter 1); each message is dropped with probability ``loss`` by a seeded RNG. A
   message carries, per task, the sender's winning bid ``y`` and winner ``z``, and per agent the
   round of the latest information the sender has from it, ``s``. The receiver applies the
   update / reset / leave rules of Choi et al.'s Table 1 (`_resolve`), then releases the first
   task of its bundle it no longer wins and every task after it (those bids were made on a
   route that included the lost one; their winners are reset where they were its own).

The auction ends when no agent's state changed for `quiet_rounds` rounds in a row: the
diameter, plus, under loss, the rounds for which 1e-6 bounds the chance that a message is lost
every round (``ceil(log 1e-6 / log loss)``), or at `round_cap`. The outcome is then checked:
every agent holds the same winners and its bundle is exactly the tasks it wins (``agreed``).
Each agent finally re-orders its route with 2-opt (`uavmrta.planning.solvers.two_opt`).

The module is pure and deterministic: the same problem, loss and seed give the same auction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from uavmrta.planning.plan import Plan, tour_cost
from uavmrta.planning.problem import ProblemData
from uavmrta.planning.solvers.two_opt import two_opt

#: No winner (the paper's empty z).
NOBODY = -1

#: The chance, bounded above, that a quiet spell under loss hides a message still to come.
_MISS = 1e-6

#: The network's diameter in hops: the multicast mesh reaches every UAV in one.
DIAMETER = 1


@dataclass(frozen=True)
class Auction:
    """A CBBA outcome.

    Attributes:
        plan: each robot's route (2-opt re-ordered) and each task's robot (NOBODY: no agent
            could bid for it within its budget, or the agents did not agree on it).
        agreed: every agent ended with the same winners, its bundle exactly what it wins.
        rounds: the rounds run (bundle phase, then one broadcast each).
        messages: the messages sent and those the loss model dropped.
        dropped: the messages dropped.
    """

    plan: Plan
    agreed: bool
    rounds: int
    messages: int
    dropped: int


def quiet_rounds(loss: float) -> int:
    """Return the rounds without change after which an agent takes the auction as settled."""
    if loss <= 0.0:
        return DIAMETER
    return DIAMETER + math.ceil(math.log(_MISS) / math.log(loss))


def round_cap(num_tasks: int, loss: float) -> int:
    """Return the auction's round cap: CBBA settles within tasks x diameter rounds without
    loss; a lost message delays by a round, so under loss the cap scales by 1 / (1 - loss)."""
    settle = max(1, num_tasks) * DIAMETER
    return math.ceil(settle / (1.0 - loss)) * 2 + quiet_rounds(loss)


class _Agent:
    """One UAV's auction state and its own costs only."""

    def __init__(self, k: int, problem: ProblemData, minmax: bool) -> None:
        self.k, self.minmax = k, minmax
        self.cost = problem.cost[k]
        self.capable = problem.capable[k]
        self.budget = float(problem.budget[k])
        self.site = problem.task_site
        tasks = problem.num_tasks
        self.y = np.full(tasks, math.inf)  # winning bids as this agent knows them
        self.z = np.full(tasks, NOBODY, dtype=np.int64)  # winners
        self.s = np.zeros(problem.num_robots, dtype=np.int64)  # round of latest news per agent
        self.bundle: list[int] = []
        self.bids: list[float] = []
        self.route: list[int] = []  # sites, in visiting order

    def state(self) -> tuple[tuple[float, ...], tuple[int, ...], tuple[int, ...]]:
        """Return what changes count: the views of bids and winners, and the bundle."""
        return tuple(self.y.tolist()), tuple(self.z.tolist()), tuple(self.bundle)

    def build_bundle(self) -> None:
        """Phase 1: add the best-bid task while one beats this agent's view of its winner."""
        while True:
            best: tuple[float, int, list[int]] | None = None
            current = tour_cost(self.cost, self.route)
            floor = self.bids[-1] if self.bids else -math.inf
            for t in (int(u) for u in np.flatnonzero(self.capable)):
                if t in self.bundle:
                    continue
                priced = self._insertion(int(self.site[t]), current)
                if priced is None:
                    continue
                score, route = priced
                bid = max(score, floor)
                if not self._beats(bid, self.k, float(self.y[t]), int(self.z[t])):
                    continue
                if best is None or bid < best[0]:
                    best = (bid, t, route)
            if best is None:
                return
            bid, t, self.route = best
            self.bundle.append(t)
            self.bids.append(bid)
            self.y[t], self.z[t] = bid, self.k

    def _insertion(self, site: int, current: float) -> tuple[float, list[int]] | None:
        # The bid score of a task at ``site`` and the route with it, or None past the budget.
        if site in self.route:
            return (current if self.minmax else 0.0), self.route
        cheapest: tuple[float, list[int]] | None = None
        for n in range(len(self.route) + 1):
            route = [*self.route[:n], site, *self.route[n:]]
            total = tour_cost(self.cost, route)
            if cheapest is None or total < cheapest[0]:
                cheapest = (total, route)
        if cheapest is None or not math.isfinite(cheapest[0]):
            return None
        if cheapest[0] > self.budget * (1 + 1e-9):
            return None
        total, route = cheapest
        return (total if self.minmax else total - current), route

    @staticmethod
    def _beats(bid: float, bidder: int, y: float, z: int) -> bool:
        # A bid beats the winning one: lower, or equal from a lower robot index.
        return z == NOBODY or bid < y or (bid == y and bidder < z)

    def receive(self, sender: int, y: NDArray[np.float64], z: NDArray[np.int64],
                s: NDArray[np.int64], now: int) -> None:  # fmt: skip
        """Phase 2: apply one message of ``sender`` (received at round ``now``)."""
        for t in range(self.y.shape[0]):
            action = _resolve(self.k, sender, self, float(y[t]), int(z[t]), s, t)
            if action == "update":
                self.y[t], self.z[t] = y[t], z[t]
            elif action == "reset":
                self.y[t], self.z[t] = math.inf, NOBODY
        np.maximum(self.s, s, out=self.s)
        self.s[sender] = now

    def release_outbid(self) -> None:
        """Drop the first bundle task this agent no longer wins and all after it."""
        for n, t in enumerate(self.bundle):
            if int(self.z[t]) != self.k:
                for later in self.bundle[n + 1 :]:
                    if int(self.z[later]) == self.k:
                        self.y[later], self.z[later] = math.inf, NOBODY
                kept = self.bundle[:n]
                sites = {int(self.site[u]) for u in kept}
                self.bundle, self.bids = kept, self.bids[:n]
                self.route = [i for i in self.route if i in sites]
                return


def _resolve(
    i: int, k: int, me: _Agent, y_k: float, z_k: int, s_k: NDArray[np.int64], t: int
) -> str:
    """Return what receiver i does with sender k's view (y_k, z_k) of task t: "update",
    "reset" or "leave" (Choi, Brunet and How 2009, Table 1, bids lower-is-better)."""
    y_i, z_i = float(me.y[t]), int(me.z[t])
    s_i = me.s

    def newer(m: int) -> bool:
        return bool(s_k[m] > s_i[m])

    def better() -> bool:
        return _Agent._beats(y_k, z_k, y_i, z_i) and (y_k, z_k) != (y_i, z_i)

    if z_k == k:
        if z_i == i:
            return "update" if better() else "leave"
        if z_i in (k, NOBODY):
            return "update"
        return "update" if newer(z_i) or better() else "leave"
    if z_k == i:
        if z_i == k:
            return "reset"
        if z_i not in (i, NOBODY) and newer(z_i):
            return "reset"
        return "leave"
    if z_k != NOBODY:  # m, a third agent
        m = z_k
        if z_i == i:
            return "update" if newer(m) and better() else "leave"
        if z_i == k:
            return "update" if newer(m) else "reset"
        if z_i == m:
            return "update" if newer(m) else "leave"
        if z_i == NOBODY:
            return "update" if newer(m) else "leave"
        n = z_i
        if newer(m) and (newer(n) or better()):
            return "update"
        if newer(n) and bool(s_i[m] > s_k[m]):
            return "reset"
        return "leave"
    # the sender knows no winner
    if z_i == k:
        return "update"
    if z_i not in (i, NOBODY) and newer(z_i):
        return "update"
    return "leave"


def auction(problem: ProblemData, *, loss: float = 0.0, seed: int = 0) -> Auction:
    """Return the CBBA allocation of ``problem`` over a mesh that drops each message with
    probability ``loss`` (0 <= loss < 1), deterministic for a seed (see the module docstring)."""
    if not 0.0 <= loss < 1.0:
        raise ValueError(f"loss must be in [0, 1), not {loss}")
    rng = np.random.default_rng(seed)
    agents = [_Agent(k, problem, problem.objective == "minmax") for k in range(problem.num_robots)]
    quiet, cap = quiet_rounds(loss), round_cap(problem.num_tasks, loss)
    still = [0] * len(agents)
    rounds = messages = dropped = 0
    while rounds < cap and min(still) < quiet:
        rounds += 1
        before = [a.state() for a in agents]
        for a in agents:
            a.build_bundle()
            a.s[a.k] = rounds
        sent = [(a.y.copy(), a.z.copy(), a.s.copy()) for a in agents]
        for sender in range(len(agents)):
            for receiver in agents:
                if receiver.k == sender:
                    continue
                messages += 1
                if loss > 0.0 and rng.random() < loss:
                    dropped += 1
                    continue
                receiver.receive(sender, *sent[sender], rounds)
        for n, a in enumerate(agents):
            a.release_outbid()
            still[n] = still[n] + 1 if a.state() == before[n] else 0
    agreed = _agreed(agents)
    return Auction(_plan(problem, agents), agreed, rounds, messages, dropped)


def _agreed(agents: list[_Agent]) -> bool:
    # Every agent holds the same winners, and its bundle is exactly the tasks it wins.
    winners = agents[0].z
    for a in agents:
        if not np.array_equal(a.z, winners):
            return False
        if sorted(a.bundle) != [int(t) for t in np.flatnonzero(a.z == a.k)]:
            return False
    return True


def _plan(problem: ProblemData, agents: list[_Agent]) -> Plan:
    """Return the plan of the agents' bundles, each route 2-opt re-ordered. A task in two
    bundles (no agreement) goes to the better bid; a bundle's site no longer needed is left out."""
    assignment = [NOBODY] * problem.num_tasks
    best = [math.inf] * problem.num_tasks
    for a in agents:
        for t, bid in zip(a.bundle, a.bids, strict=True):
            if assignment[t] == NOBODY or bid < best[t]:
                assignment[t], best[t] = a.k, bid
    routes = []
    for a in agents:
        sites = {int(problem.task_site[t]) for t, k in enumerate(assignment) if k == a.k}
        route = [i for i in a.route if i in sites]
        routes.append(two_opt(route, problem.cost[a.k]))
    return Plan.of(routes, assignment)
