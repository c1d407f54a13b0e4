"""Planar vectors (2-tuples of mpf) and the positions and velocities of every body at one
vector of absolute coordinates ``z = (x_b, y_b, theta_b)``."""

import mpmath
from mpmath import mpf

__all__ = ["State", "cross", "dot", "perp", "rot"]


def rot(th_cs, p):
    c, s = th_cs
    return (c * p[0] - s * p[1], s * p[0] + c * p[1])


def perp(v):
    """J v: rotation by +90 degrees."""
    return (-v[1], v[0])


def dot(a, b):
    return a[0] * b[0] + a[1] * b[1]


def cross(a, b):
    return a[0] * b[1] - a[1] * b[0]


class State:
    """Positions and velocities of every body (the ground included, fixed)."""

    def __init__(self, model, index, z, zd=None):
        zero = mpf(0)
        self.X, self.th, self.cs, self.V, self.w = {}, {}, {}, {}, {}
        self.X["ground"], self.th["ground"] = (zero, zero), zero
        self.cs["ground"] = (mpf(1), zero)
        self.V["ground"], self.w["ground"] = (zero, zero), zero
        for b, i in index.items():
            self.X[b] = (z[i], z[i + 1])
            self.th[b] = z[i + 2]
            self.cs[b] = (mpmath.cos(z[i + 2]), mpmath.sin(z[i + 2]))
            if zd is not None:
                self.V[b] = (zd[i], zd[i + 1])
                self.w[b] = zd[i + 2]

    def r(self, b, p):
        """World vector from the origin of ``b`` to its local point ``p``."""
        return rot(self.cs[b], p)

    def pos(self, b, p):
        r = self.r(b, p)
        return (self.X[b][0] + r[0], self.X[b][1] + r[1])

    def vel(self, b, p):
        r, w = self.r(b, p), self.w[b]
        return (self.V[b][0] - w * r[1], self.V[b][1] + w * r[0])

