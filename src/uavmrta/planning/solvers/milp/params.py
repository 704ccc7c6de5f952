"""The MILP's options (`MILPParams`): what ``--option`` and ``options`` may set.

In a module of their own, so that the modules that read them (the warm start, the HiGHS rounds,
the solve loop) import them without importing each other.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any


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

    route_bound_share: float | None = None
    """Share of the time left after the warm start given to the route-column LP's bound
    (`route_bound`) on arc-model missions of at least ``route_bound_sites`` sites, where the
    arc model's search no longer improves on the warm start. None: 0.5 for MinSum, 0 for
    MinMax, whose LP lets robots share routes fractionally and stayed at the trivial bound on
    every 50- and 100-site case while taking HiGHS's time (benchmarks/results/milp.md).
    0 turns it off."""
    route_bound_sites: int = 30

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
        if params.route_bound_share is not None and not 0.0 <= params.route_bound_share < 1.0:
            raise ValueError(f"route_bound_share must be in [0, 1), not {params.route_bound_share}")
        return params
