"""Domain exceptions: each names the offending item and, where known, where it is written.

They subclass the built-in exceptions so that callers who only know ``ValueError`` still catch
them; the CLI turns every one of them into a one-line message and exit status 2.
"""

from __future__ import annotations


class InputError(ValueError):
    """Something a user wrote is wrong: a mission, an instance or a plan file.

    ``item`` names the thing at fault (``"sites[3].cell"``, ``"robot r2"``) and ``location`` says
    where it is written (``"mission.yaml:14"``), when the parser knows.
    """

    def __init__(self, message: str, *, item: str | None = None, location: str | None = None):
        self.message = message
        self.item = item
        self.location = location
        super().__init__(self.__str__())

    def __str__(self) -> str:
        where = f"{self.location}: " if self.location else ""
        what = f"{self.item}: " if self.item else ""
        return f"{where}{what}{self.message}"


class MissionError(InputError):
    """A mission file (YAML or JSON) is malformed or describes an impossible mission."""


class InstanceError(InputError):
    """A precomputed-cost instance file is malformed."""


class PlanError(InputError):
    """A plan file is malformed or does not belong to the mission it is checked against."""


class InfeasibleError(RuntimeError):
    """The solver found no plan satisfying every hard constraint (budgets).

    ``best`` holds the least-violating plan found so that the caller can say which budget it
    exceeds and by how much.
    """

    def __init__(self, message: str, best: object | None = None):
        self.best = best
        super().__init__(message)


class SolverError(RuntimeError):
    """A solver failed for a reason outside the problem (the process it ran in died) before it
    had any plan; the CLI reports it in one line, exit status 1."""


class MissingExtraError(ImportError, ValueError):
    """A solver needs a package that is not installed; the message says what to install.

    It is an ImportError, and a ValueError so that the CLI reports it as bad input (exit 2, one
    line) like any other solver refusing a problem.
    """
