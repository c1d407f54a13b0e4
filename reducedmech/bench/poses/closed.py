"""Closed-form poses near dead centres for two mechanisms (kept for the benchmark and the
tests): the paper five-bar with rod and beam near collinear and the four-bar driven by
its rocker with crank and coupler near collinear."""


import mpmath


def _u(a):
    return mpmath.matrix([mpmath.cos(a), mpmath.sin(a)])


def fivebar_near_collinear(delta, crank_deg=100):
    """Paper five-bar (L = 0.1): driver angles and dependent angles, exact (mpf)."""
    with mpmath.workdps(50):
        L = mpmath.mpf("0.1")
        H = mpmath.matrix([8 * L, -L])
        phi1 = mpmath.radians(crank_deg)
        B = 3 * L * _u(phi1)
        delta = mpmath.mpf(delta)

        def E(phi2):
            return B + 4 * L * _u(phi2) + 4 * L * _u(phi2 + delta)

        g = lambda phi2: mpmath.norm(E(phi2) - H) ** 2 - 16 * L**2  # noqa: E731
        grid = [mpmath.mpf(k) / 50 * 2 * mpmath.pi for k in range(50)]
        start = next(a for a, b in zip(grid, grid[1:]) if g(a) * g(b) < 0)
        phi2 = mpmath.findroot(g, start + mpmath.pi / 50)
        e = E(phi2) - H
        phi4 = mpmath.atan2(e[1], e[0])
        return {"crank": phi1, "rocker": phi4}, {"rod": phi2, "beam": phi2 + delta}


def fourbar_near_dead_centre(delta):
    """The bundled four-bar (a, b, c, d = 0.06, 0.20, 0.15, 0.18) driven by its rocker."""
    with mpmath.workdps(50):
        a, b, c, d = (mpmath.mpf(v) for v in ("0.06", "0.20", "0.15", "0.18"))
        D = mpmath.matrix([d, 0])
        delta = mpmath.mpf(delta)

        def C(phi1):
            return a * _u(phi1) + b * _u(phi1 + delta)

        g = lambda phi1: mpmath.norm(C(phi1) - D) ** 2 - c**2  # noqa: E731
        phi1 = mpmath.findroot(g, mpmath.radians(60))
        e = C(phi1) - D
        return {"rocker": mpmath.atan2(e[1], e[0])}, {"crank": phi1, "coupler": phi1 + delta}


def exact_state(mech, builder, delta, rates):
    """A :class:`reducedmech.State` of the exact pose rounded once to floats (no float
    position analysis), and the exact driver values as strings for a reference solver."""
    from ...mechanism import State

    drivers, guess = builder(delta)
    names = [d.name for d in mech.model.drivers] + list(mech.chain.dependent_names)
    exact = {**drivers, **guess}
    st = State(tuple(float(exact[n]) for n in names), tuple(float(r) for r in rates), mech.parameter_vector())
    return st, {k: mpmath.nstr(v, 60) for k, v in drivers.items()}
