"""Scalable benchmark mechanisms: chains of four-bar loops in series.

:func:`stacked_fourbars` builds the spec dict (the schema of docs/spec.md) of a 1-DOF
chain of ``n`` four-bar loops (``n = 1..MAX_LOOPS``): ``1 + 2n`` moving bodies, ``2 + 3n``
revolute joints, ``n`` independent loops, driver the crank angle.

Loop 1 is a Grashof crank-rocker: ground ``O1 - crank - coupler1 - rocker1 - O2``.
Each further loop ``k`` is driven by the previous (ternary) rocker: the arm point ``E{k-1}``
of ``rocker{k-1}`` drives ``coupler{k}``, which moves ``rocker{k}`` about the ground pivot
``O{k+1}``::

        A1 ---- coupler1 ---- C1        A2 = E1 -- coupler2 -- C2   ...
       /                       \\        /                       \\
    crank                    rocker1 --'                     rocker2 --' ...
     O1                        O2                              O3

Loops 1-3 are exactly the geometry of ``tests/data/specs/chain_sevenbody.toml`` (its
spring and damper left out, a moment on the crank instead). Loops 4-6 continue it; their
arm angles, rocker lengths and ground pivots were chosen (a grid search over the whole
crank turn) so that every loop assembles over the full crank revolution with its
transmission angle (between coupler and rocker) within:

====  ==============================  ====================
loop  transmission angle, full turn   rocker swing [deg]
====  ==============================  ====================
1     41.3 .. 81.7 deg                44.6
2     68.6 .. 122.9 deg               54.2
3     66.0 .. 133.7 deg               66.6
4     86.8 .. 108.3 deg               36.3
5     80.4 .. 104.6 deg               35.3
6     72.6 .. 106.1 deg               35.2
====  ==============================  ====================

so the crank turns fully without a dead centre and every loop is well conditioned at the
instant (crank = 118 deg). All bodies have a mass and an inertia; gravity acts; a moment
``M1`` drives the crank. The dependent coordinates' guesses are the exact pose at the
instant, computed loop by loop by a closed-form circle intersection.

Beyond loop 6 (``n > 6``) a pair of loops repeats. Loop A (7, 9, ...) is a four-bar with
input arm ``R_IN`` (the previous rocker's arm), coupler ``B_REP``, ground pivots ``D_REP``
apart along x and rocker ``R_OUT``; loop B (8, 10, ...) is the same four-bar read
backwards and turned by 180 deg (input arm ``R_OUT``, rocker ``R_IN``). Each of their
rockers is a lever through its pivot (the arm ``E`` opposite ``C``), so the pair maps its
input angle ``psi`` to ``psi + 360 deg``: every later pair repeats the swing of loop 7's
input (the arm ``E6`` on rocker 6, ``psi`` = 87.4 .. 122.5 deg; ``|E6|`` is 0.06002 m,
so loop 9 differs from loop 7 by a little, and loops 9, 11, ... are the same) and every
loop assembles over the full crank turn with both transmission angles (at ``A_k`` and
``C_k``) within about 70 .. 110 deg. The chains with ``n <= 6`` are unchanged by this.
"""

import math

__all__ = ["stacked_fourbars", "stacked_pose", "HAND_LOOPS", "MAX_LOOPS"]

#: The loops of hand-chosen geometry; later ones repeat a pair (see above).
HAND_LOOPS = 6
#: The longest chain built.
MAX_LOOPS = 1024

#: Ground pivots O1..O7 (world, m). O1..O4 are those of chain_sevenbody.
_GROUND = ((0.0, 0.0), (0.14, 0.04), (0.337, -0.078), (0.558, -0.015),
           (0.816, -0.107), (1.050, -0.006), (1.202, 0.007))
_A = 0.04                                     # crank O1A1
_B = (0.16, 0.16, 0.16, 0.16, 0.16, 0.16)     # couplers A_k C_k
_C = (0.12, 0.075, 0.075, 0.1, 0.075, 0.09)   # rockers O_{k+1} C_k
#: The arm point E_k of rocker k (its frame: x from the pivot to C_k), driving loop k+1;
#: about 0.09 m from the pivot (E1 and E2 are chain_sevenbody's E and G).
_ARM = ((-0.0865, 0.0248), (0.0636, -0.0636), (-0.0078, 0.0897), (-0.0308, -0.0846),
        (0.0579, -0.0689))
#: The assembly branch of each loop: the side of the line A_k -> O_{k+1} on which C_k lies
#: (+1 left, -1 right).
_BRANCH = (1, 1, -1, 1, 1, 1)
#: Centres of mass of loops 1-3 (chain_sevenbody); later ones follow a rule (see below).
_COUPLER_COM = ((0.08, 0.015), ("b2/2", 0), ("b3/2", 0))
_ROCKER_COM = ((0.015, 0.008), (0.045, -0.02), (0.06, 0.005))

#: The repeated pair (loops 7, 8, 9, ...): arms, coupler and pivot spacing [m].
R_IN, R_OUT, B_REP, D_REP = 0.06, 0.09, 0.12, 0.12
#: The arm E6 of rocker 6 when a seventh loop follows (radius about R_IN).
_ARM6 = (0.059, 0.011)
#: The assembly branches of loops A and B of the repeated pair.
_BRANCH_REP = (1, -1)

CRANK_DEG = 118.0   # the crank angle at the instant
CRANK_RATE = 6.0    # rad/s


def _circle_intersection(A, b, O, c, branch):
    """The point X with |X - A| = b and |X - O| = c on the ``branch`` side of A -> O."""
    dx, dy = O[0] - A[0], O[1] - A[1]
    d = math.hypot(dx, dy)
    if not abs(b - c) <= d <= b + c:
        raise ValueError(f"the loop cannot close: |AO| = {d:.4f} with links {b}, {c}")
    along = (b * b - c * c + d * d) / (2 * d)
    h = math.sqrt(max(b * b - along * along, 0.0))
    ux, uy = dx / d, dy / d
    return (A[0] + along * ux - branch * h * uy, A[1] + along * uy + branch * h * ux)


def _ground(i):
    """Ground pivot ``O{i + 1}`` (``i`` from 0)."""
    if i < len(_GROUND):
        return _GROUND[i]
    return (round(_GROUND[-1][0] + (i + 1 - len(_GROUND)) * D_REP, 6), _GROUND[-1][1])


def _loop(k):
    """Loop ``k`` (from 1): coupler ``b_k``, rocker ``c_k`` and assembly branch."""
    if k <= HAND_LOOPS:
        return _B[k - 1], _C[k - 1], _BRANCH[k - 1]
    a_loop = (k - HAND_LOOPS) % 2 == 1
    return B_REP, (R_OUT if a_loop else R_IN), _BRANCH_REP[0 if a_loop else 1]


def _arm(k):
    """The arm point ``E_k`` of rocker ``k`` (its frame), which drives loop ``k + 1``."""
    if k < HAND_LOOPS:
        return _ARM[k - 1]
    if k == HAND_LOOPS:
        return _ARM6
    return (-_loop(k)[1], 0.0)  # a lever through the pivot, E opposite C


def stacked_pose(n, crank_deg=CRANK_DEG):
    """The pose of the ``n``-loop chain at crank angle ``crank_deg``: body -> angle [deg],
    by circle intersection loop by loop (on the spec's assembly branch)."""
    _check_n(n)
    th = math.radians(crank_deg)
    A = (_A * math.cos(th), _A * math.sin(th))
    pose = {"crank": crank_deg}
    for k in range(1, n + 1):
        O = _ground(k)
        b, c, branch = _loop(k)
        X = _circle_intersection(A, b, O, c, branch)
        phi_c = math.atan2(X[1] - A[1], X[0] - A[0])
        phi_r = math.atan2(X[1] - O[1], X[0] - O[0])
        pose[f"coupler{k}"] = math.degrees(phi_c)
        pose[f"rocker{k}"] = math.degrees(phi_r)
        if k < n:  # the arm point E_k of this rocker drives the next loop
            ex, ey = _arm(k)
            cs, sn = math.cos(phi_r), math.sin(phi_r)
            A = (O[0] + cs * ex - sn * ey, O[1] + sn * ex + cs * ey)
    return pose


def _check_n(n):
    if not isinstance(n, int) or isinstance(n, bool) or not 1 <= n <= MAX_LOOPS:
        raise ValueError(f"n must be an integer in 1..{MAX_LOOPS}, got {n!r}")


def stacked_fourbars(n):
    """The spec dict of a chain of ``n`` four-bar loops in series (``n = 1..MAX_LOOPS``)."""
    _check_n(n)
    params = {"a": _A}
    for k in range(1, n + 1):
        b, c, _ = _loop(k)
        params[f"b{k}"] = b
        params[f"c{k}"] = c
    params.update({
        "m1": 0.25,      # kg, crank
        "J1O": 1.5e-4,   # kg m^2, crank about its pivot O1
        "mb": 0.45,      # kg, each coupler
        "JCb": 1.1e-3,   # kg m^2, each coupler about its centre of mass
        "mc": 0.4,       # kg, each rocker
        "JCc": 7.0e-4,   # kg m^2, each rocker about its centre of mass
        "M1": 2.0,       # N m, driving moment on the crank
    })
    ground = {f"O{i + 1}": list(_ground(i)) for i in range(n + 1)}
    bodies = {"crank": {"points": {"O1": [0, 0], "A1": ["a", 0]},
                        "mass": {"m": "m1", "at": ["a/2", 0]},
                        "inertia": {"J": "J1O", "about": "O1"}}}
    joints = [{"name": "O1", "revolute": ["ground.O1", "crank.O1"]},
              {"name": "A1", "revolute": ["crank.A1", "coupler1.A1"]}]
    for k in range(1, n + 1):
        cpl, rck = f"coupler{k}", f"rocker{k}"
        ccom = _COUPLER_COM[k - 1] if k <= len(_COUPLER_COM) else (f"b{k}/2", 0)
        bodies[cpl] = {"points": {f"A{k}": [0, 0], f"C{k}": [f"b{k}", 0]},
                       "mass": {"m": "mb", "at": list(ccom)},
                       "inertia": {"J": "JCb", "about": "com"}}
        rpoints = {f"O{k + 1}": [0, 0], f"C{k}": [f"c{k}", 0]}
        if k < n:
            rpoints[f"E{k}"] = list(_arm(k))
        if k <= len(_ROCKER_COM):
            rcom = _ROCKER_COM[k - 1]
        elif k < n:  # the centroid of the ternary plate O, C, E
            rcom = (round((_loop(k)[1] + _arm(k)[0]) / 3, 4), round(_arm(k)[1] / 3, 4))
        else:
            rcom = (f"c{k}/2", 0)
        bodies[rck] = {"points": rpoints, "mass": {"m": "mc", "at": list(rcom)},
                       "inertia": {"J": "JCc", "about": "com"}}
        joints.append({"name": f"C{k}", "revolute": [f"{cpl}.C{k}", f"{rck}.C{k}"]})
        joints.append({"name": f"O{k + 1}", "revolute": [f"{rck}.O{k + 1}", f"ground.O{k + 1}"]})
        if k < n:
            joints.append({"name": f"A{k + 1}", "revolute": [f"{rck}.E{k}", f"coupler{k + 1}.A{k + 1}"]})
    pose = stacked_pose(n)
    guess = {b: pose[b] for b in bodies if b != "crank"}
    return {
        "name": f"stacked_fourbars_{n}",
        "description": (f"{n} four-bar loop(s) in series, {1 + 2 * n} moving bodies, 1 DOF, driver the crank; "
                        f"gravity, a moment on the crank"),
        "angle_unit": "deg",
        "parameters": params,
        "ground": {"points": ground},
        "bodies": bodies,
        "joints": joints,
        "loads": [{"moment": "M1", "on": "crank"}, {"gravity": [0, -9.81]}],
        "drivers": {"list": ["crank"]},
        "instant": {"angles": {"crank": CRANK_DEG}, "guess": guess, "rates": {"crank": CRANK_RATE}},
    }


if __name__ == "__main__":  # python -m reducedmech.bench.chains --scale 8,16,32 (reducedmech.bench.scaling)
    import sys

    from .scaling import main

    sys.exit(main())
