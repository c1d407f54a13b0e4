"""Design analysis on top of the partial reduced mechanisms.

Four tools, each a function returning a plain result object (and a CLI subcommand in
:mod:`reducedmech.cli`):

:func:`torque` (:mod:`.torque`)
    Inverse dynamics along a prescribed driver motion (:mod:`.motion`): the driving
    moment (force, for a slider) ``tau_q`` every driver needs at every instant,
    ``tau = M qdd - Q - Q_in`` (the generated NumPy module's ``inverse_dynamics``), and
    the joint reactions under that motion from the classical Newton-Euler route with
    ``tau`` applied as extra loads (:func:`driven_mechanism`). Both routes are checked:
    the forward dynamics with ``tau`` added reproduces the prescribed accelerations.
:func:`cycle` (:mod:`.cycle`)
    A driver swept over a full turn (or its feasible range) with the other drivers held
    (:func:`sweep`, :mod:`.sweep`): ``J*_q(phi)``, the mixed ``J*_{q,r}``, the coupling
    ratio, the singularity indicators of the loop-closure Jacobian's blocks and its
    condition number, the torque for a constant speed; the feasible range and the
    dead-centre (limit) poses located by Newton's method on the loop closure extended by
    ``det Phi_d = 0``; a flywheel estimate (:func:`flywheel`, :mod:`.flywheel`).
:func:`members` (:mod:`.members`)
    Each member's share of ``J*_q`` (``m_j |dr_Cj/dphi_q|^2 + J_Cj K_jq^2``) and of the
    reduced moments ``M*_ext,q`` and ``M*_in,omega,q`` over the cycle.
:func:`prune` (:mod:`.prune`)
    Which members can be treated as massless (or as point masses) so that the driver
    accelerations over the cycle change by less than a tolerance; writes the reduced spec
    and reports the measured error and the speed of the specialised generated code.

The position analysis along the sweeps and motions is :mod:`reducedmech.position`; the
plots are in :mod:`reducedmech.plots`. Units are SI (m, kg, s, N, N m) and rad
throughout; driver values of a prescribed motion are rad (angles) or m (displacements),
whatever the spec's ``angle_unit``. The reduced mechanism vocabulary (``mu``, ``J*``,
``M*``) is the one of :mod:`reducedmech.reduced`; all results here take ``mu_q = 1``
unless the parameter vector says otherwise.
"""

from ..plots import plot_cycle, plot_members, plot_torque
from .common import DesignError
from .cycle import CycleResult, cycle
from .flywheel import Flywheel, energy_fluctuation, flywheel
from .members import MembersResult, members
from .motion import Motion, parse_motion
from .prune import PruneCandidate, PruneResult, dump_toml, prune
from .sweep import DeadCentre, Sweep, sweep
from .torque import TorqueResult, driven_mechanism, torque

__all__ = [
    "DesignError",
    "Motion",
    "parse_motion",
    "driven_mechanism",
    "TorqueResult",
    "torque",
    "DeadCentre",
    "Sweep",
    "sweep",
    "Flywheel",
    "flywheel",
    "energy_fluctuation",
    "CycleResult",
    "cycle",
    "MembersResult",
    "members",
    "PruneCandidate",
    "PruneResult",
    "prune",
    "dump_toml",
    "plot_torque",
    "plot_cycle",
    "plot_members",
]
