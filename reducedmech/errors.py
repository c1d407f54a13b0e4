"""The errors reducedmech raises for a user's mistake or an impossible pose.

Each carries where it comes from (the spec file and the field path) so that the CLI can
print one line and exit with code 2.
"""

__all__ = ["ReducedMechError", "SpecError", "AssemblyError", "MobilityError", "SingularPoseError"]


class ReducedMechError(Exception):
    """Base class: a problem with the user's input, reported without a traceback."""

    def __init__(self, message: str, *, source: str | None = None, where: str | None = None,
                 hint: str | None = None) -> None:
        self.message = message
        self.source = source
        self.where = where
        self.hint = hint
        super().__init__(self.format())

    def format(self) -> str:
        head = ": ".join(str(p) for p in (self.source, self.where) if p)
        text = f"{head}: {self.message}" if head else self.message
        if self.hint:
            text += f" ({self.hint})"
        return text


class SpecError(ReducedMechError):
    """The spec is malformed: syntax, a missing or unknown field, a bad reference or value."""


class AssemblyError(ReducedMechError):
    """The loops cannot close at the given driver values and guesses."""


class MobilityError(ReducedMechError):
    """The drivers do not match the mechanism's mobility, or do not control it."""


class SingularPoseError(ReducedMechError):
    """The loop-closure Jacobian is singular at the pose (dead centre, branch point).

    Attributes
    ----------
    indicator : float
        The smallest singularity indicator of the Jacobian's blocks (see kinematics).
    cond : float
        The condition number of the column-equilibrated loop-closure Jacobian.
    """

    def __init__(self, message: str, *, indicator: float = float("nan"), cond: float = float("inf"),
                 **kw: str | None) -> None:
        self.indicator = indicator
        self.cond = cond
        super().__init__(message, **kw)
