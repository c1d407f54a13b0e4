"""The mechanism drawn to scale at a pose: bodies, joints (labelled), the ground hatched,
prismatic guides with their slider blocks, gear pitch circles, springs as zigzags,
dampers as dashpots, named points and centres of mass. One routine for ``reducedmech
draw``, ``poses.png``, the GIF's frames and the notebooks.

:class:`Scene` evaluates the spec's geometry at the parameters once; :meth:`Scene.draw`
draws one pose onto a Matplotlib ``Axes`` and returns the artists it made (the GIF draws
them over a saved background and removes them).
"""

from __future__ import annotations

import math

import numpy as np
import sympy as sp

from .model import GROUND

__all__ = ["Scene", "COLORS"]

COLORS = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:olive",
          "tab:cyan", "tab:gray"]


def _num(expr, subs) -> float:
    return float(sp.sympify(expr).xreplace(subs))


def _rot(theta, v):
    c, s = math.cos(theta), math.sin(theta)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])


class Scene:
    """A mechanism's drawing at the parameter values ``params`` (the spec's first)."""

    def __init__(self, mech, params):
        model = self.model = mech.model
        npar = len(model.parameters)
        self.params = tuple(float(v) for v in params[:npar])
        subs = dict(zip(model.parameters, self.params))
        self.local = {b: {p: np.array([_num(c, subs) for c in xy]) for p, xy in body.points.items()}
                      for b, body in model.bodies.items()}
        self.com = {b: np.array([_num(c, subs) for c in body.com]) for b, body in model.bodies.items()
                    if body.com is not None}
        self.ground = {p: np.array([_num(c, subs) for c in xy]) for p, xy in model.ground.items()}
        self.color = {b: COLORS[i % len(COLORS)] for i, b in enumerate(model.bodies)}
        self.axis = {j.name: np.array([_num(c, subs) for c in j.axis]) for j in model.joints if j.kind == "prismatic"}
        self.ratio = {j.name: _num(j.ratio, subs) for j in model.joints if j.kind == "gear"}
        self._poses = mech._pose_fn  # every body's origin and angle (Mechanism.body_poses)

    def poses(self, coords):
        """Every body's ``(origin, angle)`` at the pose ``coords``."""
        v = self._poses(list(coords), list(self.params))
        return {b: (np.array([v[3 * i], v[3 * i + 1]]), v[3 * i + 2]) for i, b in enumerate(self.model.bodies)}

    def world(self, poses, body, local):
        if body == GROUND:
            return np.asarray(local, dtype=float)
        origin, theta = poses[body]
        return origin + _rot(theta, local)

    def point(self, poses, ref):
        local = self.ground[ref.point] if ref.body == GROUND else self.local[ref.body][ref.point]
        return self.world(poses, ref.body, local)

    def size(self, coords_list) -> float:
        """The scene's extent [m] over poses (for the symbols' sizes)."""
        xy = [self.world(self.poses(c), b, p) for c in coords_list for b in self.local for p in self.local[b].values()]
        xy += list(self.ground.values())
        xy = np.array(xy) if xy else np.zeros((1, 2))
        return float(max(np.ptp(xy[:, 0]), np.ptp(xy[:, 1]), 1e-9))

    def draw(self, ax, coords, size, *, alpha=1.0, labels=True, static=True, animated=False):
        """Draw the pose ``coords``; ``static`` also draws what never moves (the ground,
        the ground's guides). Returns the artists."""
        poses = self.poses(coords)
        art = []
        r = 0.012 * size

        def keep(a):
            for x in a if isinstance(a, list) else [a]:
                x.set_animated(animated)
                art.append(x)

        if static:
            self._ground(ax, size, labels)
        for j in self.model.joints:
            if j.kind == "prismatic":
                keep(self._prismatic(ax, poses, j, size, alpha, static))
            elif j.kind == "gear":
                keep(self._gear(ax, poses, j, alpha))
        for ld in self.model.loads:
            symbol = getattr(ld, "symbol", None)  # a load between two points says how it is drawn
            if symbol in _SYMBOLS:
                keep(_SYMBOLS[symbol](ax, self.point(poses, ld.a), self.point(poses, ld.b), size, alpha))
        for b, pts in self.local.items():
            xy = np.array([self.world(poses, b, p) for p in pts.values()])
            if len(xy) >= 3:
                xy = np.vstack([xy, xy[:1]])
            keep(ax.plot(xy[:, 0], xy[:, 1], "-", color=self.color[b], lw=2.5, alpha=alpha,
                         label=b if alpha == 1.0 else None, solid_capstyle="round")[0])
            if b in self.com:
                c = self.world(poses, b, self.com[b])
                keep(ax.plot([c[0]], [c[1]], "o", ms=6, mfc="white", mec=self.color[b], mew=1.5, alpha=alpha)[0])
                keep(ax.plot([c[0]], [c[1]], "+", ms=6, color=self.color[b], alpha=alpha)[0])
            if labels:
                keep(ax.annotate(b, xy.mean(axis=0), textcoords="offset points", xytext=(0, 6), fontsize=8,
                                 color=self.color[b], ha="center", alpha=alpha))
        for j in self.model.joints:
            if j.kind != "revolute":
                continue
            pw = self.point(poses, j.first)
            keep(ax.add_patch(_circle(pw, r, alpha)))
            if labels:
                keep(ax.annotate(j.name, pw, textcoords="offset points", xytext=(5, 5), fontsize=8, alpha=alpha))
        return art

    def _ground(self, ax, size, labels):
        """A hatched base under every ground point a joint uses, and the ground's names."""
        used = {ref.point for j in self.model.joints for ref in (j.first, j.second) if ref.body == GROUND}
        w, h = 0.05 * size, 0.02 * size
        for name, g in self.ground.items():
            if name in used:
                ax.plot([g[0] - w / 2, g[0] + w / 2], [g[1] - h, g[1] - h], "k-", lw=1.2)
                for k in range(6):
                    x0 = g[0] - w / 2 + k * w / 5
                    ax.plot([x0, x0 - h], [g[1] - h, g[1] - 2 * h], "k-", lw=0.8)
                ax.plot([g[0] - h / 2, g[0], g[0] + h / 2], [g[1] - h, g[1], g[1] - h], "k-", lw=1.2)
            else:
                ax.plot([g[0]], [g[1]], "kx", ms=5)
                if labels:  # (a pivot is labelled by its joint)
                    ax.annotate(name, g, textcoords="offset points", xytext=(5, -12), fontsize=8)

    def _prismatic(self, ax, poses, j, size, alpha, static):
        """The guide's line along the axis through its point, and the slider's block."""
        art = []
        guide = j.second.body
        theta_g = 0.0 if guide == GROUND else poses[guide][1]
        u = _rot(theta_g, self.axis[j.name])
        q, pw = self.point(poses, j.second), self.point(poses, j.first)
        ends = np.array([q - 0.6 * size * u, q + 0.6 * size * u])
        if guide != GROUND or static:
            line = ax.plot(ends[:, 0], ends[:, 1], "--", color="0.45", lw=1.0, alpha=alpha)[0]
            if guide != GROUND:
                art.append(line)
        n = np.array([-u[1], u[0]])
        a, b = 0.05 * size, 0.03 * size
        corners = np.array([pw + sa * a * u + sb * b * n for sa, sb in ((-1, -1), (1, -1), (1, 1), (-1, 1), (-1, -1))])
        body = j.first.body
        art.append(ax.fill(corners[:, 0], corners[:, 1], facecolor="white", edgecolor=self.color.get(body, "k"),
                           lw=1.5, alpha=alpha)[0])
        return art

    def _gear(self, ax, poses, j, alpha):
        """The two pitch circles: ``r_a = d / |1 + ratio|``, ``r_b = |ratio| r_a``."""
        oa, ob = self.point(poses, j.first), self.point(poses, j.second)
        d = float(np.linalg.norm(ob - oa))
        ratio = self.ratio[j.name]
        ra = d / abs(1 + ratio)
        art = []
        for centre, radius, body in ((oa, ra, j.first.body), (ob, abs(ratio) * ra, j.second.body)):
            circle = _circle(centre, radius, alpha, fill=False, color=self.color.get(body, "k"), ls=":")
            art.append(ax.add_patch(circle))
        return art


def _circle(centre, radius, alpha, fill=True, color="k", ls="-"):
    from matplotlib.patches import Circle

    return Circle(tuple(centre), radius, facecolor="white" if fill else "none", edgecolor=color, lw=1.2,
                  ls=ls, alpha=alpha, zorder=3 if fill else 1)


def _zigzag(ax, a, b, size, alpha, turns=6):
    d = b - a
    length = float(np.linalg.norm(d))
    if length == 0:
        return []
    u, n = d / length, np.array([-d[1], d[0]]) / length
    lead = 0.15
    s = np.r_[0.0, lead, np.linspace(lead, 1 - lead, 2 * turns + 1)[1:-1], 1 - lead, 1.0]
    w = np.r_[0.0, 0.0, 0.02 * size * (-1) ** np.arange(2 * turns - 1), 0.0, 0.0]
    xy = a + np.outer(s * length, u) + np.outer(w, n)
    return ax.plot(xy[:, 0], xy[:, 1], "-", color="0.3", lw=1.0, alpha=alpha)


def _dashpot(ax, a, b, size, alpha):
    d = b - a
    length = float(np.linalg.norm(d))
    if length == 0:
        return []
    n = np.array([-d[1], d[0]]) / length
    w = 0.02 * size
    m1, m2 = a + 0.4 * d, a + 0.6 * d
    cup = np.array([m1 + w * n, m2 + w * n, m2 - w * n, m1 - w * n])  # open towards a
    rod = np.array([a, a + 0.5 * d])
    piston = np.array([a + 0.5 * d + 0.8 * w * n, a + 0.5 * d - 0.8 * w * n])
    tail = np.array([m2, b])
    out = []
    for xy in (rod, piston, cup, tail):
        out += ax.plot(xy[:, 0], xy[:, 1], "-", color="0.3", lw=1.0, alpha=alpha)
    return out


#: The drawings of the loads between two points, by their ``symbol``.
_SYMBOLS = {"zigzag": _zigzag, "dashpot": _dashpot}
