"""The joint kinds: what each pair contributes to every stage of the analysis.

After the joints of :mod:`sympy.physics.mechanics` (one class per kind over a common
base), each kind here says, for itself:

- **spanning tree** (:mod:`reducedmech.kinematics`, docs/method.md section 1): whether it
  can be a tree edge (:attr:`JointKind.tree_edge`) and, when it is one, the coordinate it
  introduces and the pose of the body it hangs (:meth:`JointKind.place`);
- **loop closure**: its rows of ``Phi = 0`` when it is a chord (:meth:`JointKind.closure`);
- **reactions**: the names of the components reported (:attr:`JointKind.reaction_names`),
  the number of reaction unknowns (:attr:`JointKind.n_reactions`, also its number of
  constraint rows in absolute coordinates) and its rows and columns in the classical
  Newton-Euler method (docs/method.md section 7; :mod:`reducedmech.classical`);
- whether it **pins** two points together (the spec's coincidence test of spring and
  damper ends);
- whether it is **drivable** (:attr:`JointKind.driver_kind`: a prismatic pair's
  displacement may be a driver), and the loads that drive it;
- how it is **read** from a ``[[joints]]`` table of the spec (:meth:`JointKind.read`,
  through the spec's field helpers; docs/spec.md).

:data:`JOINT_KINDS` maps the spec's key of each kind (``revolute``, ``prismatic``,
``gear``) to its class. A new kind is one class here and one entry there.

The classical rows work on a numeric frame of the pose (``fr``, see
:class:`reducedmech.classical.Frame`): ``world(ref)``, ``arm(body, point)``,
``turn(body, vector)``, ``omega_of(body)``, ``vpoint(body, point)``, ``apoint(body, point)``,
``material_row(body, point, direction)``, ``column(body)`` (the first of the body's three
unknowns, or ``None`` for the ground), ``force_column(E, col, body, point, F)`` and
``moment_column(E, col, body, M)``; ``jp`` are the joint's :meth:`JointKind.classical_parameters`
at the parameters' values.
"""

from .base import Coordinate, JointKind, Placement, perp, rot
from .gear import GearPair
from .lower import Prismatic, Revolute

__all__ = ["Coordinate", "Placement", "JointKind", "Revolute", "Prismatic", "GearPair", "JOINT_KINDS", "rot",
           "perp"]

JOINT_KINDS: dict[str, type[JointKind]] = {cls.kind: cls for cls in (Revolute, Prismatic, GearPair)}
