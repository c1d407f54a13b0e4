"""Tolerances of the position analysis and the singularity tests, in one place.

The generated code's runtime uses the same numbers (macros of the C header and
constants of the NumPy module, rendered from this module).

Lengths are relative to the spec's length scale (its largest point coordinate [m],
:meth:`~reducedmech.kinematics.Chain.length_scale`), angles are in rad, driver values in
rad or m. The position solver (:mod:`reducedmech.position`) reads them from here; they
are plain module constants so that a test or a caller can read them, not settings.
"""

__all__ = [
    "SINGULAR_TOL",
    "MASS_RDET_TOL",
    "RESIDUAL_TOL",
    "NEWTON_STOP_TOL",
    "STEP_TOL",
    "MAX_ANGLE_STEP",
    "NEWTON_MAX_ITER",
    "TRACK_MAX_ITER",
    "EXTRAPOLATION_CAP",
    "MAX_ANGLE_JUMP",
    "MIN_CONTINUATION_STEP",
    "FOLD_FD_STEP",
    "FOLD_MAX_STEP",
    "FOLD_MAX_ITER",
    "FOLD_STOP_INDICATOR",
    "FOLD_INDICATOR_TOL",
    "FOLD_AHEAD_TOL",
]

SINGULAR_TOL = 1e-8
"""A pose is singular when a block of the loop-closure Jacobian has a squared singularity
indicator ``det^2 / prod |column|^2`` below ``SINGULAR_TOL**2``: its columns are within
about ``SINGULAR_TOL`` rad of linear dependence."""

MASS_RDET_TOL = 4e-12
"""A pose is also reported as near-singular when the generalized mass matrix in driver
coordinates, equilibrated to a unit diagonal, has a determinant below this. Near a dead
centre ``M = T^T M_abs T`` squares the conditioning of the loop-closure Jacobian; the
classical route in absolute coordinates does not."""

RESIDUAL_TOL = 1e-11
"""The one acceptance test: the loops close at ``x`` when every loop-closure residual is
finite and ``max |Phi(x)| <= RESIDUAL_TOL * length_scale``. Newton's method reaches
rounding (about 1e-16 of the length scale on every bundled and test spec); a pose that
stays above 1e-11 is one that cannot close (a driver just past a dead centre leaves a
gap of that order) or a solve that stalled."""

NEWTON_STOP_TOL = 1e-14
"""Newton's iteration stops early once ``max |Phi| <= NEWTON_STOP_TOL * length_scale``
(the next step would change the pose by rounding only). Also the fold search's residual
test for convergence."""

STEP_TOL = 1e-15
"""Newton's iteration stops when its step is below ``STEP_TOL * (1 + max |x|)``: the
pose no longer changes beyond rounding."""

MAX_ANGLE_STEP = 0.5
"""Largest change [rad] of a dependent angle in one Newton step; a longer step is
shortened (all its components alike) so that Newton stays on the assembly branch of its
starting pose instead of jumping across to the other one."""

NEWTON_MAX_ITER = 60
"""Newton iterations of an assembly from the spec's guesses (they may be far off)."""

TRACK_MAX_ITER = 40
"""Newton iterations of one continuation step (warm-started, extrapolated): a step that
needs more is halved rather than iterated on."""

EXTRAPOLATION_CAP = 0.3
"""A continuation step's first-order prediction ``K dq`` of the dependent coordinates is
used only while its largest component is below this [rad or m]; a larger one (near a dead
centre ``K`` blows up) is dropped and Newton starts from the last pose."""

MAX_ANGLE_JUMP = 0.6
"""A continuation step whose dependent angles moved more than this [rad] from the last
pose is taken as a jump (to another branch, or around a fold) and halved."""

MIN_CONTINUATION_STEP = 1e-9
"""The continuation gives up when its step along the driver path falls below this
[rad or m]: a dead centre or the end of the feasible range lies there."""

FOLD_FD_STEP = 1e-6
"""Central-difference step of the fold search's derivative of the singularity indicator:
1e-6 rad for angles, 1e-6 length scales for displacements."""

FOLD_MAX_STEP = 0.2
"""Largest component of one step of the fold search [rad or m]; a longer one is shortened."""

FOLD_MAX_ITER = 60
"""Iterations of the fold search (Newton on the loop closure and the indicator)."""

FOLD_STOP_INDICATOR = 1e-10
"""The fold search has converged when the loops close to ``NEWTON_STOP_TOL`` and the
signed singularity indicator ``det Phi_d / prod |columns|`` is below this."""

FOLD_INDICATOR_TOL = 1e-8
"""A fold (dead centre) is accepted when the loops close (``RESIDUAL_TOL``) and its
singularity indicator is below this."""

FOLD_AHEAD_TOL = 1e-9
"""A located fold must not lie behind the last pose the continuation reached, by more
than this fraction of ``max(1, |value|)``, along the direction of the sweep; one behind it
is the other end of the range, found by mistake."""
