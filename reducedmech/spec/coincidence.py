"""Which pairs of points always coincide (a spring or damper between them has no
direction)."""

import sympy as sp

__all__ = ["Coincidence"]


class Coincidence:
    """Which pairs of points always coincide: the same point, two points of one body (or
    of the ground) at exactly the same coordinates, or points pinned together by
    revolute joints (through any chain of those)."""

    def __init__(self, exact_points, joints):
        self.parent = {}
        self.reason = {}
        by_coords = {}
        for (body, point), xy in exact_points.items():
            key = (body, tuple(c if isinstance(c, sp.Rational) else str(sp.N(c, 100)) for c in xy))
            if key in by_coords:
                self._union((body, point), by_coords[key])
            else:
                by_coords[key] = (body, point)
        for j in joints:
            if j.pins:
                self._union((j.first.body, j.first.point), (j.second.body, j.second.point))

    def _find(self, p):
        while self.parent.get(p, p) != p:
            p = self.parent[p]
        return p

    def _union(self, a, b):
        ra, rb = self._find(a), self._find(b)
        if ra != rb:
            self.parent[ra] = rb

    def why(self, a, b):
        """None if the points ``a``, ``b`` may be apart, else why they coincide."""
        ka, kb = (a.body, a.point), (b.body, b.point)
        if ka == kb:
            return f"both are {a}"
        if self._find(ka) != self._find(kb):
            return None
        if a.body == b.body:
            return f"{a} and {b} have the same coordinates"
        return f"{a} and {b} are pinned together by revolute joints"

