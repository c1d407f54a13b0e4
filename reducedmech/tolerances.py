"""Tolerances of the position analysis and the singularity tests, in one place.

The generated code's runtime uses the same numbers (macros of the C header and
constants of the NumPy module, rendered from this module).

Lengths are relative to the spec's length scale (its largest point coordinate [m],
:meth:`~reducedmech.kinematics.Chain.length_scale`), angles are in rad, driver values in
rad or m. The position solver (:mod:`reducedmech.position`) reads them from here; they
are plain module constants so that a test or a caller can read them, not settings.
"""

__all__ = [
    "ACCURACY_BOUND",
    "UNIT_ROUNDOFF",
    "REDUCED_ERROR_FACTOR",
    "MASS_ERROR_FACTOR",
    "AUGMENTED_ERROR_FACTOR",
    "CHART_SWITCH_COND",
    "RETURN_COND",
    "RK4_SWITCH_COND",
    "SINGULAR_TOL",
    "BLOCK_SINGULAR_TOL",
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

ACCURACY_BOUND = 1e-10
"""What status OK guarantees: the driver accelerations and the bodies' angular
accelerations are each within this relative error, normwise (the largest error over the
largest value), of the exact answer for the inputs as received. Every route checks an
estimate of its own error against it (docs/method.md section 13) and reports instead of
answering beyond it."""

UNIT_ROUNDOFF = 2.0**-53
"""Half the spacing of doubles at 1: the relative rounding error of one operation."""

REDUCED_ERROR_FACTOR = 3000.0
"""The driver chart's solve (``K`` from ``Phi_d``, then ``T^T M T``) loses up to
``REDUCED_ERROR_FACTOR * u * cond(Phi_d)^2`` near a dead centre: the reduced mass matrix
squares the condition of the dependent block (``cond`` of the column-equilibrated
block). Measured towards the dead centres of the paper five-bar the drivers' and bodies'
accelerations lose up to ``2.2 u cond^2``, but moving, with three loops and three drivers
(the seven-bar of the benchmark) up to ``2400 u cond^2``: the driver chart answers only
while ``cond(Phi_d)`` is below about 17, and the augmented equations answer closer in."""

MASS_ERROR_FACTOR = 4.0
"""The reduced route's solve with the generalized mass matrix adds up to
``MASS_ERROR_FACTOR * u * cond(M)`` (``M`` equilibrated to a unit diagonal)."""

AUGMENTED_ERROR_FACTOR = 10.0
"""The augmented system's LU solve (partial pivoting, symmetric equilibration) loses up to
``AUGMENTED_ERROR_FACTOR * u * cond`` of the equilibrated system."""

CHART_SWITCH_COND = 1e3
"""The active chart is replaced once the condition number of its (column-equilibrated)
dependent block exceeds this: the rates it completes would lose 3 digits more than a
well-chosen chart's. The bundled mechanisms' best charts stay below 20 at their driver
chart's dead centres."""

RK4_SWITCH_COND = 20.0
"""The generated fixed-step RK4 leaves the driver chart for all coordinates once its
dependent block's condition passes this (and comes back below RETURN_COND): a fixed step
cannot shrink where the driver chart's equations bend sharply near a dead centre. On the
paper five-bar at a step of 1e-5 s the drivers stay within 1e-8 rad of an independent
run through its dead centre with 20, against 4e-4 rad with CHART_SWITCH_COND."""

RETURN_COND = 10.0
"""The integration (reducedmech's and the generated RK4) goes back to the driver chart
once its dependent block's condition is below this. Near a fold of the driver chart the
drivers' feasible range ends, so an adaptive step taken there can land where its loops
cannot close; the margin keeps the trial points away from it (for a dyad about 0.2 rad
from its dead centre)."""

SINGULAR_TOL = 0.12
"""The generated code answers in the driver chart only while every block of the
loop-closure Jacobian has a squared singularity indicator (``det^2 / prod |column|^2``;
for a 1 x 1 block its share of its row) of at least ``SINGULAR_TOL**2``; closer in, its
augmented route answers. A 2 x 2 block with unit columns at an angle ``delta`` has
indicator ``|sin delta|`` and condition ``cot(delta / 2) ~ 2 / delta``: at 0.12 the
condition is about 17, where the driver chart's measured loss (REDUCED_ERROR_FACTOR)
meets ACCURACY_BOUND, the same hand-over as ``evaluate``'s. (At a former 6e-3, sweeps
towards the dead centres of the benchmark's mechanisms, moving, found errors to 1.1e-9.)"""

BLOCK_SINGULAR_TOL = 1e-8
"""The generated kernels that state no accuracy bound (the Newton step, the influence
coefficients, the velocities, the energy, the inverse dynamics) refuse a block only
where its indicator is below this: the block is singular to working precision. The
position analysis thus converges right up to a dead centre, where the accelerations
hand over to the augmented route (SINGULAR_TOL)."""

MASS_RDET_TOL = 1e-5
"""The generated code also reports a pose where the generalized mass matrix in driver
coordinates, equilibrated to a unit diagonal, has a determinant below this: a 2 x 2 such
matrix has condition about ``2 / det``, so the solve's ``MASS_ERROR_FACTOR * u * cond``
stays within ACCURACY_BOUND above about 9e-6."""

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

ENERGY_BALANCE_TOL = 1e-6
"""A run whose energy balance ``E(t) - E(0) - work(t)`` strays by more than this, relative
to the run's energy scale, is flagged (:meth:`reducedmech.simulate.Trajectory.accuracy_warning`):
the balance holds for the exact motion, so a larger error says the integration is not
resolving it (a fixed step too coarse for the speeds reached, a tolerance too loose)."""

DYAD_REACH_TOL = 1e-9
"""The closed-form position analysis of a dyad (docs/method.md section 14) reports that
the loops cannot close when ``1 - (C / hypot(A, B))^2 < -DYAD_REACH_TOL``: beyond rounding,
the dyad's links cannot reach (the gap left is far above RESIDUAL_TOL). Closer in, the
dead-centre band below decides."""

DYAD_MARGIN_TOL = 1e-2
"""The closed form of a dyad is used while ``sqrt(1 - (C / hypot(A, B))^2)``, the sine of
the half-opening of its two assembly branches, is at least this; nearer a dead centre of
the group (where the branches meet and ``acos`` loses digits) Newton's method answers as
before, from the guess."""

CLOSED_FORM_MAX = 1e4
"""The closed-form position analysis is taken as it is (it closes the loops to rounding by
construction) while every coordinate is at most this in magnitude [rad or m]; with larger
ones (an angle of many turns, a wild input) the acceptance test of the Newton route
decides, as rounding in the coordinates then reaches RESIDUAL_TOL. The static runtimes
carry it as a literal (REDUCEDMECH_CLOSED_FORM_MAX, CLOSED_FORM_MAX; tested equal)."""
