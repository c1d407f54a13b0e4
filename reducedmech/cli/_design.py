"""What the design subcommands (torque, cycle, members, prune) share: the design module,
the checks of ``--points`` and ``--rate``, and the plotting requirement."""

from __future__ import annotations

from ._numbers import check_range

__all__ = ["design", "check_points", "check_rate", "require_plots", "MAX_POINTS", "MAX_RATE"]

#: The most poses of a sweep, and the largest speed [rad/s or m/s] accepted.
MAX_POINTS = 100_000
MAX_RATE = 1e6


def design():
    """The design-analysis module (:mod:`reducedmech.design`), imported when needed."""
    from .. import design as module

    return module


def check_points(command, points, low=4):
    check_range(command, "--points", points, low=low, high=MAX_POINTS, hint="e.g. --points 360")


def check_rate(command, rate):
    check_range(command, "--rate", rate, low=-MAX_RATE, high=MAX_RATE,
                hint="the driver's constant speed in rad/s or m/s, e.g. --rate 20")


def require_plots(command, no_plots):
    """Refuse (before any work) plots without matplotlib."""
    if not no_plots:
        from ..extras import require

        require("matplotlib", "plot", f"{command} (its plots; --no-plots skips them)")
