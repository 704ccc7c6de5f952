"""Decentralised improvement of an agreed allocation: own-route local search, then task transfers.

The consensus auction (`uavmrta.planning.cbba`) is greedy: a bundle grows one cheapest insertion
at a time, so routes come out longer and less balanced than a central search's. After it, the
agents improve the allocation themselves, as the authors' follow-up gossip planner does for
MinMax (2-opt and task exchange between pairs of UAVs), with the same rule as the auction: each
agent computes with its own cost row, capability and budget only; what it shares is in the
messages below, over the same lossy one-hop mesh (each message dropped with probability
``loss`` by a seeded generator).

1. **Own route.** Each agent re-orders its route with the project's local search: 2-opt
   (`uavmrta.planning.solvers.two_opt`) then or-opt (`uavmrta.planning.solvers.granular`, every
   neighbour looked at), until neither shortens it. It does so again after every change.
2. **Transfer rounds.** Each round has three message phases:

   - ``STATUS`` (broadcast by every agent): its tour cost ``L``, its view of every task's
     ``(version, owner)``, and, when it offers this round, its *items*: the tasks it holds at
     one site, with ``L`` once that site is left out of its route. An agent offers with
     probability 1/2 (its own seeded draw: the roles break the symmetry of two agents bidding
     for each other's items); under MinMax the agent that knows its tour is the longest always
     offers. Views merge by version: the higher one wins.
   - ``BID`` (one per non-offering agent, to one offerer): for every item it can do (sensors,
     budget: its cheapest insertion stays within ``budget[k]``), the agent prices its tour with
     the item, and bids for the single item that improves the pair most: MinMax the pair's
     (longest tour, sum) lexicographically, MinSum its sum. That key is a potential (the
     descending vector of tour costs, or their sum, only decreases), so transfers cannot cycle.
   - ``AWARD`` (an offerer to its best bidder): the tasks, each at ``version + 1``. The offerer
     freezes them (offers them no more) and keeps them in its route until it learns the
     outcome; the bidder that receives the award owns them at the new version and says so in
     its next ``STATUS``. The offerer then leaves them out; if instead it hears a ``STATUS``
     from the bidder without them, the award was lost and it takes them back. A task is thus
     held by its old owner, its new one, or briefly both, never by nobody, and only the holder
     of the current version ever hands it on, so versions stay unique.

   Transfers stop when no agent's state changed for `quiet_exchange` rounds, or at the cap
   (`uavmrta.planning.cbba.round_cap`); then ``STATUS`` alone is broadcast until no task is
   frozen and every view is unchanged for `uavmrta.planning.cbba.quiet_rounds` rounds (also
   capped). The outcome is checked as the auction's is: every agent holds the same
   ``(version, owner)`` view, and its tasks are exactly those the view gives it (``agreed``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from uavmrta.planning.cbba import NOBODY, quiet_rounds, round_cap
from uavmrta.planning.plan import Plan, tour_cost
from uavmrta.planning.problem import ProblemData
from uavmrta.planning.solvers.granular import granular_or_opt
from uavmrta.planning.solvers.two_opt import two_opt

#: Rounds past `quiet_rounds` an agent waits without a transfer before it takes the exchange as
#: done: with random roles, a pair that could still trade meets as offerer and bidder in a round
#: with chance about 1/2 (MinMax) to 1/4, so 6 more quiet rounds miss it with chance <= 0.18.
ROLE_QUIET = 6

#: Relative gain below which a transfer is not worth a message (and rounding cannot cycle).
_GAIN = 1e-6


def polish_route(route: list[int], cost: NDArray[np.float64]) -> list[int]:
    """Return ``route`` (sites, depot left out) after 2-opt and or-opt under one robot's matrix
    c(i, i', k), repeated until neither shortens it; never costlier than the input."""
    if len(route) < 2:
        return list(route)
    sites = cost.shape[0]
    neighbours = np.argsort(cost[:, 1:], axis=1, kind="stable").astype(np.int64) + 1
    current = list(route)
    while True:
        before = tour_cost(cost, current)
        current = two_opt(current, cost)
        tour = np.array([0, *current, 0], dtype=np.int64)
        active = np.zeros(sites, dtype=np.bool_)
        active[tour[1:-1]] = True
        granular_or_opt(tour, np.ascontiguousarray(cost), neighbours, sites, active)
        current = [int(i) for i in tour[1:-1]]
        if tour_cost(cost, current) >= before * (1 - 1e-12):
            return current


def quiet_exchange(loss: float) -> int:
    """Return the rounds without a change after which an agent ends the transfer rounds."""
    return quiet_rounds(loss) + ROLE_QUIET


@dataclass(frozen=True)
class Exchange:
    """A transfer phase's outcome.

    Attributes:
        plan: each robot's route and each task's robot (NOBODY: held by none at the start).
        agreed: every agent ended with the same view, its tasks exactly those it owns in it.
        rounds: transfer rounds plus settling rounds run.
        transfers: the awards that took effect.
        messages, dropped: messages sent, and those the loss model dropped.
    """

    plan: Plan
    agreed: bool
    rounds: int
    transfers: int
    messages: int
    dropped: int


@dataclass(frozen=True)
class _Status:
    sender: int
    tour: float
    version: NDArray[np.int64]
    owner: NDArray[np.int64]
    items: tuple[tuple[int, tuple[int, ...], float], ...]  # (site, tasks, tour without it)


class _Trader:
    """One UAV in the transfer rounds: its own costs, its route and its view of the owners."""

    def __init__(self, k: int, problem: ProblemData, route: list[int], owner: NDArray[np.int64],
                 seed: int) -> None:  # fmt: skip
        self.k, self.minmax = k, problem.objective == "minmax"
        self.cost = np.ascontiguousarray(problem.cost[k])
        self.capable = problem.capable[k]
        self.budget = float(problem.budget[k])
        self.site = problem.task_site
        self.version = np.zeros(problem.num_tasks, dtype=np.int64)
        self.owner = owner.copy()
        self.tasks = {int(t) for t in np.flatnonzero(owner == k)}
        self.route = polish_route(route, self.cost)
        self.tours = np.full(problem.num_robots, -math.inf)  # others' tour costs as last heard
        self.frozen: dict[int, int] = {}  # task -> the bidder awarded it
        self.rng = np.random.default_rng([seed, k])
        self.offering = False

    @property
    def tour(self) -> float:
        return tour_cost(self.cost, self.route)

    def view(self) -> tuple[tuple[int, ...], tuple[int, ...], tuple[int, ...]]:
        """Return what changes count: the owners' view and the route."""
        return tuple(self.version.tolist()), tuple(self.owner.tolist()), tuple(self.route)

    def status(self, trading: bool) -> _Status:
        """Return this round's STATUS, with items when the agent offers."""
        self.tours[self.k] = self.tour
        longest = self.minmax and self.tours[self.k] >= self.tours.max()
        self.offering = trading and bool(self.tasks) and (longest or self.rng.random() < 0.5)
        items: list[tuple[int, tuple[int, ...], float]] = []
        if self.offering:
            by_site: dict[int, list[int]] = {}
            for t in sorted(self.tasks - set(self.frozen)):
                by_site.setdefault(int(self.site[t]), []).append(t)
            held = {int(self.site[t]) for t in self.frozen}
            for s, tasks in by_site.items():
                if s in held:
                    continue
                without = tour_cost(self.cost, [i for i in self.route if i != s])
                items.append((s, tuple(tasks), without))
        return _Status(self.k, self.tours[self.k], self.version.copy(), self.owner.copy(),
                       tuple(items))  # fmt: skip

    def receive_status(self, message: _Status) -> None:
        """Merge a STATUS: note the sender's tour; a higher version of a task wins."""
        self.tours[message.sender] = message.tour
        newer = message.version > self.version
        self.version[newer] = message.version[newer]
        self.owner[newer] = message.owner[newer]
        for t, bidder in list(self.frozen.items()):
            if (
                self.owner[t] != self.k or message.sender == bidder
            ):  # the bidder has it: leave it out
                del self.frozen[t]
        lost = {t for t in self.tasks if self.owner[t] != self.k}
        if lost:
            self.tasks -= lost
            sites = {int(self.site[t]) for t in self.tasks}
            self.route = polish_route([i for i in self.route if i in sites], self.cost)

    def bid(self, heard: list[_Status]) -> tuple[int, int, float, float] | None:
        """Return the best BID (offerer, site, this tour with it, pair gain), or None."""
        if self.offering:
            return None
        mine = self.tour
        best: tuple[float, int, int, float] | None = None
        for message in heard:
            for s, tasks, without in message.items:
                if not all(self.capable[t] for t in tasks):
                    continue
                with_it = self._with_site(s)
                if with_it is None:
                    continue
                gain = self._gain(message.tour, without, mine, with_it[0])
                if gain > _GAIN * max(1.0, message.tour) and (best is None or gain > best[0]):
                    best = (gain, message.sender, s, with_it[0])
        if best is None:
            return None
        gain, offerer, s, total = best
        return offerer, s, total, gain

    def _gain(self, theirs: float, without: float, mine: float, with_it: float) -> float:
        # The pair's improvement: MinMax its longest tour (then its sum), MinSum its sum.
        if not self.minmax:
            return (theirs + mine) - (without + with_it)
        before, after = max(theirs, mine), max(without, with_it)
        if after < before:
            return before - after
        if after == before:  # same longest: the sum, scaled down so a max gain always wins
            return 1e-3 * ((theirs + mine) - (without + with_it))
        return -math.inf

    def _with_site(self, site: int) -> tuple[float, list[int]] | None:
        # The cheapest insertion of ``site``, or None past the budget.
        if site in self.route:
            return self.tour, list(self.route)
        best: tuple[float, list[int]] | None = None
        for n in range(len(self.route) + 1):
            route = [*self.route[:n], site, *self.route[n:]]
            total = tour_cost(self.cost, route)
            if best is None or total < best[0]:
                best = (total, route)
        if best is None or not math.isfinite(best[0]) or best[0] > self.budget * (1 + 1e-9):
            return None
        return best

    def award(
        self, bids: list[tuple[int, int, float, float]]
    ) -> tuple[int, tuple[int, ...]] | None:
        """Choose the best bid (bidder, site, ..., gain) for an item still held: freeze its
        tasks and return the AWARD (bidder, tasks)."""
        best = max(bids, key=lambda b: (b[3], -b[0]), default=None)
        if best is None:
            return None
        bidder, site = best[0], best[1]
        tasks = tuple(
            sorted(t for t in self.tasks if self.site[t] == site and t not in self.frozen)
        )
        if not tasks:
            return None
        for t in tasks:
            self.frozen[t] = bidder
        return bidder, tasks

    def receive_award(self, tasks: tuple[int, ...], versions: NDArray[np.int64]) -> None:
        """Take the awarded tasks: own them at the new version, in the cheapest place."""
        priced = self._with_site(int(self.site[tasks[0]]))
        if priced is None:  # cannot happen: the bid was priced on this very route
            return
        self.route = polish_route(priced[1], self.cost)
        for t, v in zip(tasks, versions, strict=True):
            self.tasks.add(t)
            self.version[t], self.owner[t] = v, self.k


def exchange(problem: ProblemData, plan: Plan, *, loss: float = 0.0, seed: int = 0) -> Exchange:
    """Return ``plan`` (an agreed allocation of ``problem``) improved by each agent's own local
    search and by transfer rounds over a mesh losing each message with probability ``loss``
    (see the module docstring); deterministic for a seed."""
    owner = np.array(plan.assignment, dtype=np.int64)
    rng = np.random.default_rng([seed, 1])
    agents = [
        _Trader(k, problem, list(plan.routes[k]), owner, seed) for k in range(problem.num_robots)
    ]
    messages = dropped = transfers = rounds = 0

    def delivered() -> bool:
        nonlocal messages, dropped
        messages += 1
        if loss > 0.0 and rng.random() < loss:
            dropped += 1
            return False
        return True

    cap = round_cap(problem.num_tasks, loss)
    for trading, quiet in ((True, quiet_exchange(loss)), (False, quiet_rounds(loss))):
        still = [0] * len(agents)
        phase_rounds = 0
        while phase_rounds < cap and (min(still) < quiet or any(a.frozen for a in agents)):
            phase_rounds += 1
            before = [a.view() for a in agents]
            sent = [a.status(trading) for a in agents]
            heard: list[list[_Status]] = [[] for _ in agents]
            for message in sent:
                for a in agents:
                    if a.k != message.sender and delivered():
                        a.receive_status(message)
                        heard[a.k].append(message)
            bids: list[list[tuple[int, int, float, float]]] = [[] for _ in agents]
            for a in agents:
                made = a.bid(heard[a.k]) if trading else None
                if made is not None and delivered():
                    offerer, site, total, gain = made
                    bids[offerer].append((a.k, site, total, gain))
            for a in agents:
                awarded = a.award(bids[a.k])
                if awarded is None:
                    continue
                bidder, tasks = awarded
                if delivered():
                    versions = a.version[list(tasks)] + 1
                    agents[bidder].receive_award(tasks, versions)
                    transfers += 1
            for n, a in enumerate(agents):
                still[n] = still[n] + 1 if a.view() == before[n] else 0
        rounds += phase_rounds
    return Exchange(_plan(problem, agents), _agreed(agents), rounds, transfers, messages, dropped)


def _agreed(agents: list[_Trader]) -> bool:
    # Every agent holds the same view, and its tasks are exactly those the view gives it.
    first = agents[0]
    for a in agents:
        if not (np.array_equal(a.version, first.version) and np.array_equal(a.owner, first.owner)):
            return False
        if a.tasks != {int(t) for t in np.flatnonzero(a.owner == a.k)}:
            return False
    return True


def _plan(problem: ProblemData, agents: list[_Trader]) -> Plan:
    """Return the agents' routes and tasks as a plan; a task two agents still hold (no
    agreement) goes to the higher version, a site no longer needed is left out."""
    assignment = [NOBODY] * problem.num_tasks
    version = [-1] * problem.num_tasks
    for a in agents:
        for t in a.tasks:
            if a.version[t] > version[t]:
                assignment[t], version[t] = a.k, int(a.version[t])
    routes = []
    for a in agents:
        sites = {int(problem.task_site[t]) for t, k in enumerate(assignment) if k == a.k}
        routes.append([i for i in a.route if i in sites])
    return Plan.of(routes, assignment)
