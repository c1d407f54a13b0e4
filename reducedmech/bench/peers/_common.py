"""Shared data of the peer models: the paper five-bar's parameters, its reference pose,
the velocity analysis every peer needs for the dependent rates, and the exact reference
accelerations from reducedmech.

States are ``(n, 6)`` arrays ``[phi1, phi4, phi_rod, phi_beam, omega1, omega4]`` (rad,
rad/s): all four angles assembled (a position analysis already done), the two driver
rates. Body angles are those of the frame x axis along the link from its first joint:
crank A->B, rod B->D, beam D->E, rocker H->E.
"""

import math

import numpy as np

#: The paper five-bar as reconstructed in docs/method.md section 12, SI units.
DEFAULTS = {
    "L": 0.1,      # m
    "J1A": 0.08,   # kg m^2, crank about its pivot A
    "m3": 4.0,     # kg, beam, at its middle C3
    "JC3": 0.05,   # kg m^2, beam about C3
    "J4H": 0.2,    # kg m^2, rocker about its pivot H
    "M1": 200.0,   # N m on the crank
    "M4": 300.0,   # N m on the rocker
}

#: The paper pose with omega1 = 40, omega4 = 60 rad/s.
PAPER_STATE = np.array([math.pi / 2, math.pi, 0.0, -math.pi / 2, 40.0, 60.0])
#: Its exact driver accelerations [eps1, eps4] (rad/s^2).
PAPER_EXACT = np.array([-353.312302839117, 14.2857142857143])


def parameters(params=None):
    """The defaults with any of ``params`` (a dict by name) replaced."""
    p = dict(DEFAULTS)
    unknown = set(params or {}) - set(p)
    if unknown:
        raise KeyError(f"unknown parameter(s) {sorted(unknown)}; known: {sorted(p)}")
    p.update(params or {})
    return p


def as_states(states):
    """``states`` as a float ``(n, 6)`` array (one state of 6 values is accepted)."""
    s = np.asarray(states, dtype=float)
    if s.ndim == 1:
        s = s[None, :]
    if s.ndim != 2 or s.shape[1] != 6:
        raise ValueError(f"states must be (n, 6) [phi1, phi4, phi_rod, phi_beam, omega1, omega4], got {s.shape}")
    return s


def dependent_rates(states, L):
    """Velocity analysis of the loop ``B + BD + DE = H + HE``: ``(omega_rod, omega_beam)``
    for each state (vectorised, Cramer's rule on the 2x2 block)."""
    s = as_states(states)
    p1, p4, p2, p3, w1, w4 = s.T
    # d/dt loop: 3L w1 e'(p1) + 4L w2 e'(p2) + 4L w3 e'(p3) - 4L w4 e'(p4) = 0, e' = (-sin, cos)
    ax, ay = -np.sin(p2), np.cos(p2)
    bx, by = -np.sin(p3), np.cos(p3)
    rx = w4 * -np.sin(p4) - 0.75 * w1 * -np.sin(p1)
    ry = w4 * np.cos(p4) - 0.75 * w1 * np.cos(p1)
    det = ax * by - ay * bx
    w2 = (rx * by - ry * bx) / det
    w3 = (ax * ry - ay * rx) / det
    return w2, w3


def loop_residual(states, L):
    """Loop-closure residual (x, y) in metres, per state: a check of the assembly."""
    s = as_states(states)
    p1, p4, p2, p3 = s[:, 0], s[:, 1], s[:, 2], s[:, 3]
    rx = 3 * L * np.cos(p1) + 4 * L * np.cos(p2) + 4 * L * np.cos(p3) - (8 * L + 4 * L * np.cos(p4))
    ry = 3 * L * np.sin(p1) + 4 * L * np.sin(p2) + 4 * L * np.sin(p3) - (-L + 4 * L * np.sin(p4))
    return np.stack([rx, ry], axis=1)


# ---------------------------------------------------------------- reducedmech references

def _mechanism():
    import reducedmech

    mech = reducedmech.load()
    return mech, mech.derive()


def random_states(n=1000, seed=0, spread=0.3, rate_spread=20.0, params=None):
    """``n`` random feasible states near the paper pose, assembled by reducedmech's
    position analysis (the paper's branch): drivers within ``spread`` rad of the paper
    pose, rates within ``rate_spread`` rad/s of (40, 60). Returns the ``(n, 6)`` array."""
    mech, _ = _mechanism()
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        a = math.pi / 2 + rng.uniform(-spread, spread)
        b = math.pi + rng.uniform(-spread, spread)
        w1 = 40.0 + rng.uniform(-rate_spread, rate_spread)
        w4 = 60.0 + rng.uniform(-rate_spread, rate_spread)
        inst = mech.instant(drivers={"crank": a, "rocker": b}, guess={"rod": 0.0, "beam": -math.pi / 2},
                            rates={"crank": w1, "rocker": w4})
        try:
            st = mech.assemble(inst, params=params)
        except Exception:  # noqa: BLE001 - an infeasible draw: skip it
            continue
        c = st.coords  # (crank, rocker, rod, beam)
        if abs(c[2]) > 1.0 or abs(c[3] + math.pi / 2) > 1.0:  # another branch: skip
            continue
        out.append([c[0], c[1], c[2], c[3], w1, w4])
    return np.array(out)


def exact_accelerations(states, params=None):
    """reducedmech's exact driver accelerations ``[eps1, eps4]`` for each state."""
    from reducedmech import State

    mech, eqs = _mechanism()
    pvec = mech.parameter_vector(params)
    out = []
    for s in as_states(states):
        st = State(coords=tuple(float(v) for v in s[:4]), rates=(float(s[4]), float(s[5])), params=pvec)
        acc = eqs.evaluate(st).accelerations
        out.append([acc["crank"], acc["rocker"]])
    return np.array(out)


def relative_errors(values, exact):
    """Per-driver max relative error ``max |v - x| / |x|`` over the states (NaN-aware:
    a NaN anywhere gives NaN), and the count of non-finite results."""
    v, x = np.asarray(values, float), np.asarray(exact, float)
    rel = np.abs(v - x) / np.abs(x)
    bad = int(np.count_nonzero(~np.isfinite(v).all(axis=1)))
    return rel.max(axis=0), bad


def mp_accelerations(states, dps=40, params=None):
    """reducedmech's own high-precision evaluation (mpmath, ``dps`` digits) of the driver
    accelerations: the floor against which its double-precision reference is judged."""
    import mpmath

    from ...quantities import Kind, Quantity

    mech, eqs = _mechanism()
    f = eqs.mpmath_function()
    out = []
    with mpmath.workdps(dps):
        pv = [mpmath.mpf(x) for x in mech.parameter_vector(params)]
        for s in as_states(states):
            args = ([mpmath.mpf(float(x)) for x in s[:4]], [mpmath.mpf(float(s[4])), mpmath.mpf(float(s[5]))], pv)
            try:
                r = f(*args)
            except TypeError:  # newer reducedmech: a time argument as well
                r = f(*args, (mpmath.mpf(0),))
            out.append([float(r[Quantity(Kind.ACC, driver=q, coordinate=q)]) for q in ("crank", "rocker")])
    return np.array(out)
