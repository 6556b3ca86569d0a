"""Exceptions of wbc_qp: one root, so callers can catch everything the library raises."""

from __future__ import annotations


class WbcError(Exception):
    """Root of every wbc_qp error."""


class ConfigurationError(WbcError, ValueError):
    """A constructor or call argument is invalid (also a ``ValueError``)."""


class NoSolutionFound(WbcError):
    """The QP solver returned no acceptable solution.

    Attributes:
        problem: the QP that was being solved.
        status: the solver's status string.
    """

    def __init__(self, problem: object, status: str) -> None:
        super().__init__(f"QP not solved: {status}")
        self.problem = problem
        self.status = status
