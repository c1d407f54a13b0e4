"""Loop closure and position analysis in relative (minimal) coordinates
(docs/method.md section 1).

A spanning tree of the joint graph, grown breadth-first from the ground over the joints
that can be tree edges, fixes every body's pose in terms of the coordinates: each tree
edge places the body it hangs and introduces one coordinate
(:meth:`reducedmech.joints.JointKind.place`): the absolute angle ``phi_<body>`` of a body
hung on a revolute pair, the displacement ``s_<joint>`` of a prismatic pair (a slider
turns with its guide, so it has no angle of its own: paper Fig. 3, docs/method.md
section 9). Each joint outside the tree closes a loop and gives its constraint rows
``Phi = 0`` (:meth:`~reducedmech.joints.JointKind.closure`): two for a revolute pair,
three for a prismatic one, one for a gear pair (never a tree edge). The cycle basis of
the joint graph is the set of these chords.
"""

import math
from functools import cached_property

import numpy as np
import sympy as sp

from .errors import AssemblyError, MobilityError, SpecError
from .joints import rot
from .model import GROUND
from .position import PositionSolver
from .program import block_triangular
from .sparse import jacobian_rows, matvec, rows_matrix
from .tolerances import MASS_RDET_TOL, NEWTON_MAX_ITER, SINGULAR_TOL

__all__ = ["Chain", "rot", "SINGULAR_TOL", "MASS_RDET_TOL"]


class Chain:
    """The mechanism's coordinates, body poses and loop-closure equations.

    Attributes
    ----------
    coords : tuple[sympy.Symbol]
        All coordinates, drivers first (in driver order), then the dependent ones.
    coord_names : tuple[str]
        The body or joint name behind each coordinate.
    coord_is_angle : tuple[bool]
        Per coordinate: an angle [rad] (else a displacement [m]).
    drivers, dependent : tuple[sympy.Symbol]
    theta : dict[str, sympy.Expr]
        Every body's absolute angle, linear in the coordinates.
    origin : dict[str, sympy.Matrix]
        Every body's frame origin in the world.
    Phi : sympy.Matrix
        The loop-closure residual, one row block per chord joint (``row_joint`` names
        the joint of each row).
    tree, chords : tuple[reducedmech.joints.JointKind]
        The spanning tree's edges and the other joints.
    """

    def __init__(self, model):
        self.model = model
        src = model.source
        theta = {GROUND: sp.Integer(0)}
        origin = {GROUND: sp.zeros(2, 1)}
        coordinates = []  # every Coordinate, in order of discovery
        angle_coord = {}
        tree, chords = [], []
        for b in model.bodies:
            if not any(b in j.bodies for j in model.joints):
                raise SpecError(f"body {b!r} is joined to nothing", source=src, where=f"bodies.{b}",
                                hint="add a joint or remove the body")

        def world(ref):
            return self._world(ref, theta, origin)

        # Grow the tree from the ground over the joints that can be tree edges, by their
        # preference (a slider hung on its guide needs one coordinate, s, instead of an
        # angle and a displacement), then in order of discovery, then of the spec.
        order = {GROUND: 0}  # body -> order of discovery
        used = set()
        while True:
            cands = []
            for index, j in enumerate(model.joints):
                if j.name in used or not j.tree_edge:
                    continue
                known = [b for b in (j.first.body, j.second.body) if b in theta]
                if len(known) != 1:
                    continue
                cands.append((j.tree_preference, order[known[0]], index, j, known[0]))
            if not cands:
                break
            *_, j, known = min(cands, key=lambda c: c[:3])
            used.add(j.name)
            tree.append(j)
            placed = j.place(known, world, theta, model.point_local)
            order[placed.body] = len(order)
            theta[placed.body] = placed.theta
            origin[placed.body] = placed.origin
            coordinates.append(placed.coordinate)
            if placed.coordinate.angle:
                angle_coord[placed.coordinate.name] = placed.coordinate.symbol
        missing = [b for b in model.bodies if b not in theta]
        if missing:
            raise SpecError(f"bodies {', '.join(map(repr, missing))} are not connected to the ground",
                            source=src, where=f"bodies.{missing[0]}",
                            hint="a spec holds one mechanism: join them to it or remove them")
        rows, row_joint = [], []
        for j in model.joints:
            if j.name in used:
                continue
            chords.append(j)
            if j.coordinate is not None:
                coordinates.append(j.coordinate)
            res = j.closure(world, theta)
            rows += res
            row_joint += [j.name] * len(res)
        self.theta, self.origin = theta, origin
        self.tree, self.chords = tuple(tree), tuple(chords)
        self.Phi = sp.Matrix(rows) if rows else sp.zeros(0, 1)
        self.row_joint = tuple(row_joint)

        # Angles first, then displacements, each in order of discovery.
        coordinates = [c for c in coordinates if c.angle] + [c for c in coordinates if not c.angle]
        by_name = {c.name: c.symbol for c in coordinates}
        drivers = []
        for i, d in enumerate(model.drivers):
            if d.kind == "angle" and d.name not in angle_coord:
                raise MobilityError(
                    f"the angle of {d.name!r} is not a coordinate: its prismatic pair makes it turn with its guide",
                    source=src, where=f"drivers.list[{i}]", hint="drive the guide's angle or the pair's displacement")
            drivers.append(by_name[d.name])
        dependent = [c.symbol for c in coordinates if c.symbol not in drivers]
        self.drivers, self.dependent = tuple(drivers), tuple(dependent)
        self.coords = self.drivers + self.dependent
        names = {v: k for k, v in by_name.items()}
        self.coord_names = tuple(names[c] for c in self.coords)
        self.dependent_names = tuple(names[c] for c in self.dependent)
        is_angle = {c.symbol: c.angle for c in coordinates}
        self.coord_is_angle = tuple(is_angle[c] for c in self.coords)
        self.n_rows = len(rows)
        gruebler = len(self.coords) - self.n_rows
        if gruebler != len(drivers):
            raise MobilityError(
                f"the mechanism has mobility {gruebler} ({len(self.coords)} coordinates, {self.n_rows} loop-closure "
                f"equations) but the spec names {len(drivers)} driver(s)",
                source=src, where="drivers.list",
                hint=f"name exactly {gruebler} driver(s)" if gruebler > 0
                else "the mechanism cannot move: check the joints")
        # The Jacobian in all coordinates, row by row (reducedmech.sparse), and its blocks.
        nd = len(drivers)
        self.Phi_x_rows = jacobian_rows(self.Phi, self.coords)
        self.Phi_x = rows_matrix(self.Phi_x_rows, len(self.coords))
        if self.dependent:
            self.Phi_d = rows_matrix([{j - nd: a for j, a in row.items() if j >= nd} for row in self.Phi_x_rows],
                                     len(self.dependent))
            self.Phi_i = rows_matrix([{j: a for j, a in row.items() if j < nd} for row in self.Phi_x_rows], nd)
        else:
            self.Phi_d, self.Phi_i = sp.zeros(0, 0), sp.zeros(0, nd)
        try:
            self.blocks = block_triangular(self.Phi_d) if self.dependent else []
        except ValueError:
            raise MobilityError("the drivers do not control the mechanism: the loop-closure equations cannot be "
                                "solved for the other coordinates (dependent drivers)",
                                source=src, where="drivers.list",
                                hint="choose drivers that move independently of each other") from None
        self._numeric = None

    def velocity_product(self, xd):
        """``gamma = (Phi_x xd)_x xd``, the velocity-product term of ``Phi'' = Phi_x xdd +
        gamma`` (docs/method.md section 2), for the coordinate rates ``xd``."""
        return matvec(jacobian_rows(matvec(self.Phi_x_rows, xd), self.coords), xd)

    def _world(self, ref, theta, origin):
        local = self.model.point_local(ref)
        if ref.body == GROUND:
            return sp.Matrix(local)
        return origin[ref.body] + rot(theta[ref.body], local)

    def world(self, ref):
        """World position of a point reference (or ``(body, (x, y))`` local point)."""
        return self._world(ref, self.theta, self.origin)

    def world_local(self, body, local):
        if body == GROUND:
            return sp.Matrix(local)
        return self.origin[body] + rot(self.theta[body], local)

    # -- numeric position analysis -------------------------------------------------
    def _lambdified(self):
        if self._numeric is None:
            from .compiled import lambdified

            args = (self.coords, self.model.parameters)
            f = lambdified(self.model, "Chain.residual", lambda: (args, list(self.Phi)), cse=True)
            J = lambdified(self.model, "Chain.jacobian", lambda: (args, self.Phi_x.tolist()), cse=True)
            self._numeric = (f, J)
        return self._numeric

    def residual(self, x, pvals):
        f, _ = self._lambdified()
        return np.array(f(x, pvals), dtype=float).reshape(-1)

    def jacobian(self, x, pvals):
        _, J = self._lambdified()
        return np.array(J(x, pvals), dtype=float).reshape(self.n_rows, len(self.coords))

    @cached_property
    def pose_function(self):
        """``f(coords, params) -> [x, y, theta] per body``: every body's frame origin and
        angle, in the spec's order of bodies (kept in the cache: :mod:`reducedmech.compiled`)."""
        from .compiled import lambdified

        return lambdified(self.model, "Chain.body_poses", lambda: (
            (self.coords, self.model.parameters),
            [e for b in self.model.bodies for e in (self.origin[b][0], self.origin[b][1], self.theta[b])]))

    def length_scale(self, pvals):
        """The largest point coordinate of the spec [m] (1 if all are zero)."""
        if not hasattr(self, "_scale_fn"):
            from .compiled import lambdified

            pts = [v for b in self.model.bodies.values() for v in b.points.values()] + list(self.model.ground.values())
            self._scale_fn = lambdified(self.model, "Chain.length_scale",
                                        lambda: ((self.model.parameters,), [c for p in pts for c in p]))
        vals = [abs(float(v)) for v in self._scale_fn(list(pvals)[:len(self.model.parameters)])]
        return max([v for v in vals if v > 0] or [1.0])

    def assemble(self, driver_values, guess, pvals, *, max_iter=NEWTON_MAX_ITER, where="instant"):
        """Newton's method on ``Phi(x_dep; x_drv) = 0`` from the guesses.

        Parameters
        ----------
        driver_values : sequence of float
            Driver coordinates [rad or m], in driver order.
        guess : sequence of float
            Dependent coordinates' starting values, in ``dependent`` order; they pick the
            assembly branch.
        pvals : sequence of float
            Parameter values, in ``model.parameters`` order.

        Returns
        -------
        numpy.ndarray
            All coordinates (drivers first), assembled.
        """
        nd = len(self.drivers)
        x = np.concatenate([np.asarray(driver_values, float), np.asarray(guess, float)])
        if not self.dependent:
            return x
        tr = PositionSolver.for_chain(self, pvals)
        res = tr.newton(driver_values, guess, max_iter=max_iter)
        x = res.x
        if not res.converged:
            r = np.abs(res.residual)
            k = int(np.nanargmax(r))
            raise AssemblyError(
                f"the loops cannot close: joint {self.row_joint[k]!r} stays open by {r[k]:.3g} m",
                source=self.model.source, where=where,
                hint=self._assembly_hint())
        is_angle = np.asarray(tr.dep_angle, dtype=bool)
        for i in range(nd, len(x)):
            if is_angle[i - nd]:
                x[i] = guess[i - nd] + math.remainder(x[i] - guess[i - nd], 2 * math.pi)
        moved = np.abs(x[nd:] - np.asarray(guess, float))
        if is_angle.any() and moved[is_angle].max() > math.pi / 2:
            k = int(np.argmax(np.where(is_angle, moved, 0)))
            raise AssemblyError(
                f"the pose assembled far from the guesses ({self.dependent_names[k]!r} moved "
                f"{math.degrees(moved[k]):.0f} deg): the guesses may not pick a branch",
                source=self.model.source, where=f"{where}.guess.{self.dependent_names[k]}",
                hint="give guesses closer to the intended pose")
        return x

    def _assembly_hint(self):
        if self.model.angle_unit == "rad" and any(abs(v) > 2 * math.pi for v in self.model.instant.drivers.values()):
            return "the angles look like degrees: set angle_unit = \"deg\""
        values = self.model.instant.drivers.values()
        if self.model.angle_unit == "deg" and all(abs(math.degrees(v)) <= 2 * math.pi for v in values):
            return "the angles look like radians: set angle_unit = \"rad\", or check the link lengths"
        return "check the link lengths, the driver values and instant.guess"

    def check_mobility(self, x, pvals):
        """Mobility from the rank of the constraint Jacobian at ``x`` (not only Gruebler's
        count): the number of coordinates less the rank."""
        J = self.jacobian(x, pvals)
        if J.size == 0:
            return len(self.coords)
        sv = np.linalg.svd(J / np.maximum(np.linalg.norm(J, axis=0), 1e-300), compute_uv=False)
        return len(self.coords) - int(np.sum(sv > 1e-9 * sv[0]))
