"""The reference solver's errors (:mod:`reducedmech.reference.absolute` re-exports them)."""

__all__ = ["ReferenceError_", "SpecFormatError", "ConvergenceError", "SingularSystemError"]


class ReferenceError_(Exception):
    """Base class of the reference solver's errors."""


class SpecFormatError(ReferenceError_):
    """The spec file is malformed (unknown field value, missing point, bad expression)."""


class ConvergenceError(ReferenceError_):
    """Newton's method on the position constraints did not converge."""


class SingularSystemError(ReferenceError_):
    """A linear system (Newton, velocity or KKT) is numerically singular."""
