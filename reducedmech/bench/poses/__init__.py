"""Poses near dead centres, built exactly in mpmath from the geometry alone (they do not
use reducedmech's position analysis).

Two kinds of builders:

* closed forms for two mechanisms (kept for the benchmark): the paper five-bar with its
  rod and beam at an angle ``delta`` from collinear, and the bundled four-bar driven by
  its rocker with crank and coupler at ``delta`` from collinear;
* a generic dead-centre finder for any spec of revolute and prismatic pairs
  (:func:`find_dead_centres`): in absolute coordinates (every body's frame origin and
  angle, read by the independent reference's own spec reader,
  :func:`reducedmech.reference.absolute.load_model`) the driver chart fails where the
  constraint Jacobian ``C`` bordered by the drivers' gradients is singular; that is where
  the dependent block ``Phi_d`` of the loop-closure Jacobian is singular. The pose is
  followed along a chart that stays regular there (another coordinate, e.g. a crank that
  turns fully), the sign changes of the driver chart's determinant are bracketed in
  floating point and refined in mpmath, and poses at a given distance from a dead centre
  are built on the feasible side (:func:`pose_at_distance`), the drivers rounded once to
  doubles and the pose closed exactly for those doubles.

A dead centre of the driver chart is a property of the coordinates, not of the physics:
the physics stays regular where the full constraint Jacobian has full row rank and the
mass matrix is positive definite on its null space; :func:`physics_regularity` measures
both. The expected answers come from the 50-digit reference asked in that regular chart
(:class:`ChartReference`: the same state, its dynamics does not depend on the chart),
since in the driver chart its position and velocity analysis are as ill-conditioned as
the dead centre makes them, and exactly at one the driver rates cannot state the
velocities at all. :func:`sweep` puts it together: poses at given distances, at rest and
moving, with the reference's answer and how much one ulp of the moving driver moves it.
"""

from .closed import exact_state, fivebar_near_collinear, fourbar_near_dead_centre
from .deadcentres import (
                          DeadCentre,
                          Regularity,
                          chart_scan,
                          find_dead_centres,
                          physics_regularity,
                          pose_at_distance,
                          rechart_spec,
)
from .kinematics import DPS, Kinematics, double
from .sweeps import ChartReference, SweepPoint, normwise, reference_at_dead_centre, state_of, sweep

__all__ = ["fivebar_near_collinear", "fourbar_near_dead_centre", "exact_state", "Kinematics", "DeadCentre",
           "Regularity", "chart_scan", "find_dead_centres", "pose_at_distance", "physics_regularity", "state_of",
           "ChartReference", "reference_at_dead_centre", "rechart_spec", "double", "SweepPoint", "normwise",
           "sweep", "DPS"]
