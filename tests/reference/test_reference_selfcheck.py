"""Self-check of the independent absolute-coordinate reference solver
(reducedmech.reference.absolute, re-exported as tests/reference/absolute.py).

* It stays independent: it imports only mpmath and the standard library.
* The paper five-bar (Voloder & Kljuno 2018, section 8) as reconstructed in
  docs/method.md section 12, table of consistent values: eps1..eps4, F_B, X_E, Y_E for
  (omega1, omega4) = (40, 60) and (40, 40), to 1e-12 relative.
* An inclined slider-crank with gravity, a spring, a damper, body- and world-frame forces
  and an internal moment, with a crank driver or a prismatic (slider) driver, massive or
  massless rod; and a quick-return (block sliding in a rotating slotted rocker):
  - energy rate: dT/dt by central finite differences along the motion through the
    instant (driver q(t) = q0 + qd t + qdd t^2 / 2, each T from a fresh solve) equals the
    power of the applied loads computed here by hand from the point velocities;
  - kinematic consistency: d/dt of every velocity coordinate (x', y', omega) by finite
    differences equals the returned acceleration (checks the gamma terms);
  - Newton-Euler of every body about its centre with the returned reactions and the loads
    computed here by hand (checks the reaction signs, the prismatic moment, the mass model).
"""

import ast
import json
import math
import sys
import tomllib
from pathlib import Path

import mpmath
import pytest
from mpmath import mp, mpf

from reducedmech.reference import absolute
from reducedmech.reference.absolute import (
    ConvergenceError,
    Evaluator,
    SingularSystemError,
    SpecFormatError,
    load_model,
    solve,
)

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "reducedmech" / "examples" / "paper_fivebar.toml"
DPS = 50


def test_reference_imports_only_mpmath_and_the_standard_library():
    """The reference is an independent route: no module of reducedmech/reference imports
    anything but mpmath, the standard library and (relative, one level) its sibling
    modules there: nothing of the derivation."""
    folder = Path(absolute.__file__).parent
    siblings = {p.stem for p in folder.glob("*.py")}
    imported, relative = set(), set()
    for path in sorted(folder.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                imported |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level:
                assert node.level == 1 and node.module in siblings, \
                    f"{path.name}: import from {'.' * node.level}{node.module or ''}"
                relative.add(node.module)
            elif isinstance(node, ast.ImportFrom):
                imported.add(node.module.split(".")[0])
    assert "mpmath" in imported and relative, "no imports found: the check would be vacuous"
    outside = sorted(m for m in imported if m != "mpmath" and m not in sys.stdlib_module_names)
    assert outside == [], f"the reference imports {outside}"


def test_tests_reference_reexports_the_package_module():
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    try:
        from reference import absolute as reexported
    finally:
        sys.path.pop(0)
    assert reexported.solve is solve and set(reexported.__all__) == set(absolute.__all__)


def rel_close(a, b, tol):
    """|a - b| <= tol * max(|b|, 1), evaluated at the solver's working precision."""
    with mp.workdps(DPS + 10):
        return abs(a - b) <= tol * max(abs(b), mpf(1))


# --------------------------------------------------------------------------------------
# paper five-bar
# --------------------------------------------------------------------------------------
def pose_from_angles(spec_path, angles):
    """Frame origins from body angles by walking the revolute joints out from the ground.

    For a joint with one side placed: X_new = W - R(theta_new) p_new, W the world position
    of the shared point. Floats, as a caller would give a guess. (The spec's point
    expressions are evaluated by the reference's parser.)
    """
    with mp.workdps(30):
        model = load_model(spec_path)
        joints = [(j.a, j.P, j.b, j.Q) for j in model.joints if j.kind == "revolute"]
        bodies = list(model.bodies)
    placed = {"ground": ((0.0, 0.0), 0.0)}

    def world(body, p):
        (x, y), th = placed[body]
        c, s = math.cos(th), math.sin(th)
        return (x + c * p[0] - s * p[1], y + s * p[0] + c * p[1])

    while len(placed) < len(bodies) + 1:
        progress = False
        for a, P, b, Q in joints:
            P, Q = tuple(map(float, P)), tuple(map(float, Q))
            for known, kp, new, np_ in ((a, P, b, Q), (b, Q, a, P)):
                if known in placed and new not in placed:
                    W = world(known, kp)
                    th = angles[new]
                    c, s = math.cos(th), math.sin(th)
                    placed[new] = ((W[0] - (c * np_[0] - s * np_[1]),
                                    W[1] - (s * np_[0] + c * np_[1])), th)
                    progress = True
        if not progress:
            raise RuntimeError(f"cannot place {set(bodies) - set(placed)}")
    return {b: (placed[b][0][0], placed[b][0][1], placed[b][1]) for b in bodies}


PAPER_ANGLES = {"crank": math.pi / 2, "rod": 0.0, "beam": -math.pi / 2, "rocker": math.pi}

# docs/method.md section 12, the consistent values of the paper's example
PAPER_TABLE = {
    60: dict(eps1="-353.312302839117", eps2="285.714285714286", eps3="6935.01577287066",
             eps4="14.2857142857143", FB="760.883280757098", XE="972.870662460568",
             YE="-742.857142857143"),
    40: dict(eps1="403.785488958991", eps2="285.714285714286", eps3="3502.83911671924",
             eps4="14.2857142857143", FB="558.990536277603", XE="316.719242902208",
             YE="-742.857142857143"),
}


def solve_paper(omega4, spec=PAPER, **kw):
    guess = pose_from_angles(spec, PAPER_ANGLES)
    return solve(spec, guess, {"crank": "pi/2", "rocker": "pi"},
                 {"crank": 40, "rocker": omega4}, dps=DPS, **kw)


@pytest.mark.parametrize("omega4", [60, 40])
def test_paper_fivebar_consistent_values(omega4):
    res = solve_paper(omega4)
    exp = PAPER_TABLE[omega4]
    got = dict(eps1=res["alpha"]["crank"], eps2=res["alpha"]["rod"],
               eps3=res["alpha"]["beam"], eps4=res["alpha"]["rocker"],
               FB=res["reactions"]["B"][0], XE=res["reactions"]["E"][0],
               YE=res["reactions"]["E"][1])
    for key, value in exp.items():
        assert rel_close(got[key], mpf(value), mpf("1e-12")), (key, got[key], value)
    # the exact pose and velocities (paper: omega3 = 3/4 omega1, omega2 = -omega4)
    with mp.workdps(DPS):
        assert abs(res["theta"]["rod"]) < mpf(10) ** -45
        assert abs(res["theta"]["beam"] + mp.pi / 2) < mpf(10) ** -45
        assert abs(res["omega"]["beam"] - 30) < mpf(10) ** -45
        assert abs(res["omega"]["rod"] + omega4) < mpf(10) ** -45
    assert res["driver_acc"]["crank"] == res["alpha"]["crank"]
    assert res["driver_acc"]["rocker"] == res["alpha"]["rocker"]
    # kinetic energy from the paper's reduced inertias: T = J*_I w1^2/2 + J*_II w4^2/2
    # (exact here because the mixed term M_14 is 0 at this pose)
    T = mpf("0.198125") * 40 ** 2 / 2 + mpf("0.84") * omega4 ** 2 / 2
    assert rel_close(res["kinetic_energy"], T, mpf("1e-40"))


def test_paper_newton_from_a_rough_guess():
    """Newton refines a perturbed guess to the same state (same branch)."""
    guess = pose_from_angles(PAPER, PAPER_ANGLES)
    rough = {b: (x + 0.02, y - 0.015, th + 0.05) for b, (x, y, th) in guess.items()}
    a = solve_paper(60)
    b = solve(PAPER, rough, {"crank": "pi/2", "rocker": "pi"}, {"crank": 40, "rocker": 60}, dps=DPS)
    for body in a["alpha"]:
        assert rel_close(a["theta"][body], b["theta"][body], mpf("1e-48"))
        assert rel_close(a["alpha"][body], b["alpha"][body], mpf("1e-45"))


def test_paper_reaction_is_second_on_first(tmp_path):
    """Swapping the joint's listed order flips the reaction; the paper values stay."""
    res = solve_paper(60)
    text = PAPER.read_text()
    assert 'revolute = ["crank.B", "rod.B"]' in text
    path = tmp_path / "swapped.toml"
    path.write_text(text.replace('revolute = ["crank.B", "rod.B"]', 'revolute = ["rod.B", "crank.B"]'))
    res2 = solve_paper(60, spec=path)
    with mp.workdps(DPS + 10):  # (unary minus rounds to the current precision)
        for k in (0, 1):
            assert rel_close(res2["reactions"]["B"][k], -res["reactions"]["B"][k], mpf("1e-45"))
    for body in res["alpha"]:
        assert rel_close(res2["alpha"][body], res["alpha"][body], mpf("1e-45"))


def test_paper_json_and_overrides(tmp_path):
    raw = tomllib.loads(PAPER.read_text())  # JSON numbers (floats) and expression strings
    path = tmp_path / "paper.json"
    path.write_text(json.dumps(raw))
    a = solve_paper(60)
    b = solve_paper(60, spec=path)
    for body in a["alpha"]:
        assert rel_close(a["alpha"][body], b["alpha"][body], mpf("1e-45"))
    # linear in the loads: zero moments leave only the velocity terms
    c = solve_paper(60, params={"M1": 0, "M4": "0*M1"})
    d = solve_paper(60, params={"M1": "2*200", "M4": 600})
    with mp.workdps(DPS + 10):
        for body in a["alpha"]:
            assert rel_close(2 * a["alpha"][body] - c["alpha"][body], d["alpha"][body], mpf("1e-40"))


def test_evaluator():
    with mp.workdps(30):
        ev = Evaluator({"L": "0.1", "H": "8*L", "a": "atan2(1, 1)*4 - pi"}, {"L": "0.2"})
        assert ev.param("H") == mpf("1.6")
        assert abs(ev.param("a")) < mpf(10) ** -28
        assert ev.value("-L**2 + sqrt(4)") == mpf("1.96")
        for bad in ("__import__('os')", "L.real", "[1]", "x", "abs(L)", "1 if L else 2"):
            with pytest.raises(SpecFormatError):
                ev.value(bad)
        with pytest.raises(SpecFormatError):
            Evaluator({"a": "b", "b": "a"}).param("a")


# --------------------------------------------------------------------------------------
# generic mechanisms for the dynamic checks: a Python description, written to TOML for the
# solver and used directly (plain decimal numbers) by the hand-written checks below
# --------------------------------------------------------------------------------------
def slider_crank_mech(rod_mass=True):
    """Inclined slider-crank; the slider slides on a ground guide (fixed axis)."""
    return {
        "ground": {"O": ("0", "0"), "G": ("0.1", "-0.05"), "S": ("0.05", "0.3"), "D": ("0.6", "0.1")},
        "bodies": {
            # the crank's frame origin is off its pivot O
            "crank": {"points": {"O": ("0.01", "-0.02"), "A": ("0.09", "-0.02")},
                      "mass": ("1.2", ("0.05", "-0.01")), "inertia": ("0.006", "O")},
            "rod": {"points": {"A": ("0", "0"), "B": ("0.3", "0"), "M": ("0.12", "0.02")},
                    "mass": ("0.8", ("0.15", "0.005")) if rod_mass else None,
                    "inertia": ("0.03", "A") if rod_mass else None},
            "slider": {"points": {"P": ("0", "0")},
                       "mass": ("2.0", ("0.01", "0.02")), "inertia": ("0.001", "com")},
        },
        "joints": [
            ("j1", "revolute", "ground.O", "crank.O"),
            ("j2", "revolute", "crank.A", "rod.A"),
            ("pinB", "revolute", "rod.B", "slider.P"),
            ("pj", "prismatic", "slider.P", "ground.G", ("2", "0.7"), "20"),
        ],
        "loads": [
            ("moment", "5", "crank", "ground"),
            ("moment", "0.7", "rod", "crank"),
            ("gravity", ("0", "-9.81")),
            ("spring", "rod.M", "ground.S", "200", "0.05"),
            ("damper", "slider.P", "ground.D", "3"),
            ("force", ("2", "-1"), "rod.M", "body"),
            ("force", ("1", "0.5"), "slider.P", "world"),
        ],
    }


def quick_return_mech():
    """Crank-driven slotted rocker: a block pinned to the crank slides in the ROTATING
    rocker (guide), with offsets of every point from the frame origins and a slanted axis."""
    return {
        "ground": {"O": ("0", "0"), "H": ("0", "-0.25"), "S": ("0.2", "0.2"), "D": ("-0.3", "0.4")},
        "bodies": {
            "crank": {"points": {"O": ("0", "0"), "A": ("0.1", "0")},
                      "mass": ("0.5", ("0.04", "0.01")), "inertia": ("0.002", "O")},
            "block": {"points": {"K": ("0.02", "-0.01"), "P": ("0.015", "0")},
                      "mass": ("0.3", ("0.01", "0.004")), "inertia": ("0.0004", "com")},
            "rocker": {"points": {"H": ("0", "0"), "Q": ("0.05", "0.01"), "T": ("0.5", "0")},
                       "mass": ("1.5", ("0.2", "0.01")), "inertia": ("0.08", "H")},
        },
        "joints": [
            ("jO", "revolute", "crank.O", "ground.O"),
            ("jA", "revolute", "crank.A", "block.K"),
            ("jH", "revolute", "ground.H", "rocker.H"),
            ("ps", "prismatic", "block.P", "rocker.Q", ("1", "0.1"), "10"),
        ],
        "loads": [
            ("moment", "3", "crank", "ground"),
            ("moment", "-1", "rocker", "ground"),
            ("gravity", ("0.5", "-9.81")),
            ("spring", "block.K", "ground.S", "150", "0"),
            ("damper", "rocker.T", "ground.D", "2"),
            ("force", ("0", "-2"), "rocker.T", "body"),
        ],
    }


def write_toml(mech, driver, path):
    """Write the description as a spec (degrees; some fields through parameters)."""
    def vec(v):
        return f'["{v[0]}", "{v[1]}"]'

    out = ['name = "selfcheck"', 'angle_unit = "deg"', "", "[parameters]", "two = 2", ""]
    out += ["[ground]", "points = { " + ", ".join(f"{k} = {vec(v)}" for k, v in mech["ground"].items()) + " }", ""]
    for b, d in mech["bodies"].items():
        out += [f"[bodies.{b}]", "points = { " + ", ".join(f"{k} = {vec(v)}" for k, v in d["points"].items()) + " }"]
        if d.get("mass"):
            m, c = d["mass"]
            out.append(f'mass = {{ m = "two*{m}/2", at = {vec(c)} }}')
        if d.get("inertia"):
            J, about = d["inertia"]
            out.append(f'inertia = {{ J = {J}, about = "{about}" }}')
        out.append("")
    for j in mech["joints"]:
        out += ["[[joints]]", f'name = "{j[0]}"', f'{j[1]} = ["{j[2]}", "{j[3]}"]']
        if j[1] == "prismatic":
            out += [f"axis = {vec(j[4])}", f'angle = "{j[5]}"']
        out.append("")
    for ld in mech["loads"]:
        out.append("[[loads]]")
        kind = ld[0]
        if kind == "moment":
            out += [f'moment = "{ld[1]}"', f'on = "{ld[2]}"', f'reacts = "{ld[3]}"']
        elif kind == "gravity":
            out += [f"gravity = {vec(ld[1])}"]
        elif kind == "spring":
            out += [f'spring = ["{ld[1]}", "{ld[2]}"]', f'k = "{ld[3]}"', f'length = "{ld[4]}"']
        elif kind == "damper":
            out += [f'damper = ["{ld[1]}", "{ld[2]}"]', f'c = "{ld[3]}"']
        elif kind == "force":
            out += [f"force = {vec(ld[1])}", f'at = "{ld[2]}"', f'frame = "{ld[3]}"']
        out.append("")
    out += ["[drivers]", f'list = ["{driver}"]', ""]
    path.write_text("\n".join(out))
    return path


# ---- hand kinematics, mass model and loads (independent of the solver's internals) -----
def _R(th, p):
    c, s = mpmath.cos(th), mpmath.sin(th)
    return (c * p[0] - s * p[1], s * p[0] + c * p[1])


def _v(x):
    return tuple(mpf(t) for t in x)


def local_point(mech, ref):
    body, pt = ref.split(".")
    pts = mech["ground"] if body == "ground" else mech["bodies"][body]["points"]
    return body, _v(pts[pt])


def point_state(res, body, p):
    """World position, velocity, acceleration of the local point p of body."""
    if body == "ground":
        z = (mpf(0), mpf(0))
        return _v(p), z, z
    x, y, th = res["pose"][body]
    xd, yd, w = res["velocity"][body]
    xdd, ydd, al = res["acceleration"][body]
    r = _R(th, _v(p))
    pos = (x + r[0], y + r[1])
    vel = (xd - w * r[1], yd + w * r[0])
    acc = (xdd - al * r[1] - w * w * r[0], ydd + al * r[0] - w * w * r[1])
    return pos, vel, acc


def mass_props(mech):
    """body -> (m, centre local, J about the centre), the spec.md mass model by hand."""
    out = {}
    for b, d in mech["bodies"].items():
        m, c, JC = mpf(0), (mpf(0), mpf(0)), mpf(0)
        if d.get("mass"):
            m, c = mpf(d["mass"][0]), _v(d["mass"][1])
        if d.get("inertia"):
            J, about = mpf(d["inertia"][0]), d["inertia"][1]
            if about == "com" or m == 0:
                JC = J
            else:
                P = _v(d["points"][about])
                JC = J - m * ((P[0] - c[0]) ** 2 + (P[1] - c[1]) ** 2)
        out[b] = (m, c, JC)
    return out


def applied_loads(mech, res):
    """Every applied load as (body, world application point or None, force, couple)."""
    zero2 = (mpf(0), mpf(0))
    loads = []
    for ld in mech["loads"]:
        kind = ld[0]
        if kind == "moment":
            loads += [(ld[2], None, zero2, mpf(ld[1])), (ld[3], None, zero2, -mpf(ld[1]))]
        elif kind == "gravity":
            g = _v(ld[1])
            for b, (m, c, _J) in mass_props(mech).items():
                if m != 0:
                    loads.append((b, point_state(res, b, c)[0], (m * g[0], m * g[1]), mpf(0)))
        elif kind in ("spring", "damper"):
            a, P = local_point(mech, ld[1])
            b, Q = local_point(mech, ld[2])
            Pw, vP, _ = point_state(res, a, P)
            Qw, vQ, _ = point_state(res, b, Q)
            d = (Pw[0] - Qw[0], Pw[1] - Qw[1])
            l = mpmath.sqrt(d[0] ** 2 + d[1] ** 2)
            if kind == "spring":
                T = mpf(ld[3]) * (l - mpf(ld[4]))
            else:
                T = mpf(ld[3]) * (d[0] * (vP[0] - vQ[0]) + d[1] * (vP[1] - vQ[1])) / l
            loads += [(a, Pw, (-T * d[0] / l, -T * d[1] / l), mpf(0)),
                      (b, Qw, (T * d[0] / l, T * d[1] / l), mpf(0))]
        elif kind == "force":
            b, P = local_point(mech, ld[2])
            f = _v(ld[1])
            if ld[3] == "body" and b != "ground":
                f = _R(res["theta"][b], f)
            loads.append((b, point_state(res, b, P)[0], f, mpf(0)))
    return [ld for ld in loads if ld[0] != "ground"]


def load_power(mech, res):
    P = mpf(0)
    for body, at, f, M in applied_loads(mech, res):
        w = res["omega"][body]
        P += M * w
        if at is not None:
            x, y, _ = res["pose"][body]
            xd, yd, _ = res["velocity"][body]
            r = (at[0] - x, at[1] - y)
            P += f[0] * (xd - w * r[1]) + f[1] * (yd + w * r[0])
    return P


# ---- assembly guesses (floats, as a caller would give) ----------------------------------
def _fR(th, p):
    c, s = math.cos(th), math.sin(th)
    return (c * p[0] - s * p[1], s * p[0] + c * p[1])


def _fp(mech, body, pt):
    return tuple(float(x) for x in mech["bodies"][body]["points"][pt])


def slider_crank_guess(mech, theta1):
    """Slider on the right of the crank; returns (pose, s)."""
    ax = [float(x) for x in mech["joints"][3][4]]
    n = math.hypot(*ax)
    u = (ax[0] / n, ax[1] / n)
    beta = math.radians(float(mech["joints"][3][5]))
    rO = _fR(theta1, _fp(mech, "crank", "O"))
    Xc = (-rO[0], -rO[1])
    rA = _fR(theta1, _fp(mech, "crank", "A"))
    A = (Xc[0] + rA[0], Xc[1] + rA[1])
    Gp = tuple(float(x) for x in mech["ground"]["G"])
    L = _fp(mech, "rod", "B")[0]
    gA = (Gp[0] - A[0], Gp[1] - A[1])
    b = u[0] * gA[0] + u[1] * gA[1]
    s = -b + math.sqrt(b * b - (gA[0] ** 2 + gA[1] ** 2 - L * L))
    P = (Gp[0] + s * u[0], Gp[1] + s * u[1])
    th2 = math.atan2(P[1] - A[1], P[0] - A[0])
    return {"crank": (Xc[0], Xc[1], theta1), "rod": (A[0], A[1], th2),
            "slider": (P[0], P[1], beta)}, s


def quick_return_guess(mech, theta1):
    """Solve the rocker angle by a float 1-D Newton (the slot must pass through P)."""
    ax = [float(x) for x in mech["joints"][3][4]]
    n = math.hypot(*ax)
    u = (ax[0] / n, ax[1] / n)
    nl = (-u[1], u[0])
    off = math.radians(float(mech["joints"][3][5]))
    A = _fR(theta1, _fp(mech, "crank", "A"))
    K, P, Q = _fp(mech, "block", "K"), _fp(mech, "block", "P"), _fp(mech, "rocker", "Q")
    H = tuple(float(x) for x in mech["ground"]["H"])

    def parts(th3):
        thb = th3 + off
        rK = _fR(thb, K)
        Xb = (A[0] - rK[0], A[1] - rK[1])
        rP = _fR(thb, P)
        Pw = (Xb[0] + rP[0], Xb[1] + rP[1])
        rQ = _fR(th3, Q)
        Qw = (H[0] + rQ[0], H[1] + rQ[1])
        nw = _fR(th3, nl)
        d = (Pw[0] - Qw[0], Pw[1] - Qw[1])
        return Xb, thb, d, nw

    th3 = math.atan2(A[1] - H[1], A[0] - H[0])
    for _ in range(50):
        f = (lambda p: p[3][0] * p[2][0] + p[3][1] * p[2][1])(parts(th3))
        h = 1e-7
        fp = ((lambda p: p[3][0] * p[2][0] + p[3][1] * p[2][1])(parts(th3 + h)) - f) / h
        th3 -= f / fp
    Xb, thb, d, nw = parts(th3)
    uw = _fR(th3, u)
    s = uw[0] * d[0] + uw[1] * d[1]
    return {"crank": (0.0, 0.0, theta1), "block": (Xb[0], Xb[1], thb),
            "rocker": (H[0], H[1], th3)}, s


CASES = [
    ("slider_crank", "crank", True), ("slider_crank", "pj", True),
    ("slider_crank", "crank", False), ("slider_crank", "pj", False),
    ("quick_return", "crank", True), ("quick_return", "ps", True),
]


@pytest.fixture(params=CASES, ids=[f"{m}-{d}-{'mass' if r else 'massless_rod'}" for m, d, r in CASES])
def dyn_case(request, tmp_path):
    which, driver, rod_mass = request.param
    if which == "slider_crank":
        mech = slider_crank_mech(rod_mass)
        guess, s0 = slider_crank_guess(mech, math.radians(50))
        qd_s = "-0.4"
    else:
        mech = quick_return_mech()
        guess, s0 = quick_return_guess(mech, math.radians(35))
        qd_s = "0.9"
    path = write_toml(mech, driver, tmp_path / f"{which}.toml")
    with mp.workdps(DPS + 10):
        if driver == "crank":
            q0, qd0 = "50*pi/180" if which == "slider_crank" else "35*pi/180", mpf(7)
        else:
            q0, qd0 = mpf(s0), mpf(qd_s)
    res = solve(path, guess, {driver: q0}, {driver: qd0}, dps=DPS)
    return dict(mech=mech, path=path, driver=driver, q0=res["driver_pos"][driver], qd0=qd0, res=res)


def test_energy_rate_and_kinematics(dyn_case):
    """dT/dt along the motion (finite differences of fresh solves) = power of the loads."""
    dc = dyn_case
    res, driver, mech = dc["res"], dc["driver"], dc["mech"]
    with mp.workdps(DPS + 10):
        qdd = res["driver_acc"][driver]
        h = mpf("1e-15")
        T, W = {}, {}
        for sgn in (1, -1):
            t = sgn * h
            q = dc["q0"] + dc["qd0"] * t + qdd * t * t / 2
            qd = dc["qd0"] + qdd * t
            r = solve(dc["path"], res["pose"], {driver: q}, {driver: qd}, dps=DPS)
            T[sgn], W[sgn] = r["kinetic_energy"], r["velocity"]
        dTdt = (T[1] - T[-1]) / (2 * h)
        P = load_power(mech, res)
        # the check must be able to fail: the loads do real, non-trivial work
        assert abs(P) > mpf("0.1") and abs(qdd) > mpf("0.1")
        assert abs(dTdt - P) <= mpf("1e-20") * (abs(P) + 1), (dTdt, P)
        # kinematic consistency of the accelerations (the gamma terms): d/dt of every
        # velocity coordinate equals the returned acceleration
        for body in res["alpha"]:
            for k in range(3):
                fd = (W[1][body][k] - W[-1][body][k]) / (2 * h)
                acc = res["acceleration"][body][k]
                assert abs(fd - acc) <= mpf("1e-20") * (abs(fd) + 1), (body, k, fd, acc)
        assert res["alpha"][body] == res["acceleration"][body][2]
        # the kinetic energy by hand
        Th = mpf(0)
        for b, (m, c, J) in mass_props(mech).items():
            _, v, _ = point_state(res, b, c)
            Th += (m * (v[0] ** 2 + v[1] ** 2) + J * res["omega"][b] ** 2) / 2
        assert abs(Th - res["kinetic_energy"]) <= mpf("1e-45") * Th


def test_newton_euler(dyn_case):
    """Every body: sum F = m a_C and sum M_C = J_C alpha with the returned reactions."""
    dc = dyn_case
    res, mech = dc["res"], dc["mech"]
    with mp.workdps(DPS + 10):
        props = mass_props(mech)
        Fsum = {b: [mpf(0), mpf(0)] for b in props}
        Msum = {b: mpf(0) for b in props}
        centre = {b: point_state(res, b, props[b][1])[0] for b in props}

        def apply(body, at, f, M):
            if body == "ground":
                return
            Fsum[body][0] += f[0]
            Fsum[body][1] += f[1]
            Msum[body] += M
            if at is not None:
                C = centre[body]
                Msum[body] += (at[0] - C[0]) * f[1] - (at[1] - C[1]) * f[0]

        for load in applied_loads(mech, res):
            apply(*load)
        for j in mech["joints"]:
            name, kind = j[0], j[1]
            a, P = local_point(mech, j[2])
            b, _ = local_point(mech, j[3])
            at = point_state(res, a, P)[0]
            rx = res["reactions"][name]
            assert len(rx) == (3 if kind == "prismatic" else 2)
            F = (rx[0], rx[1])
            Mz = rx[2] if kind == "prismatic" else mpf(0)
            apply(a, at, F, Mz)                     # second on first, at the first's point P
            apply(b, at, (-F[0], -F[1]), -Mz)       # its opposite on the second
            if kind == "prismatic":
                # the force is normal to the axis; the couple is not trivially zero
                ax = _v(j[4])
                uw = _R(res["theta"][b] if b != "ground" else mpf(0), ax)
                assert abs(F[0] * uw[0] + F[1] * uw[1]) < mpf("1e-45") * (abs(F[0]) + abs(F[1]))
                assert abs(Mz) > mpf("1e-4")
        for b, (m, c, J) in props.items():
            _, _, aC = point_state(res, b, c)
            scale = sum(abs(x) for x in Fsum[b]) + abs(Msum[b]) + 1
            assert abs(Fsum[b][0] - m * aC[0]) <= mpf("1e-45") * scale, b
            assert abs(Fsum[b][1] - m * aC[1]) <= mpf("1e-45") * scale, b
            assert abs(Msum[b] - J * res["alpha"][b]) <= mpf("1e-45") * scale, b


@pytest.mark.parametrize("which", ["slider_crank", "quick_return"])
def test_driver_choice_consistency(tmp_path, which):
    """The crank-driven and the slider-driven solves of the same state agree."""
    if which == "slider_crank":
        mech, jname, deg = slider_crank_mech(), "pj", 50
        guess, _ = slider_crank_guess(mech, math.radians(deg))
    else:
        mech, jname, deg = quick_return_mech(), "ps", 35
        guess, _ = quick_return_guess(mech, math.radians(deg))
    p1 = write_toml(mech, "crank", tmp_path / "a.toml")
    p2 = write_toml(mech, jname, tmp_path / "b.toml")
    with mp.workdps(DPS + 10):
        r1 = solve(p1, guess, {"crank": f"{deg}*pi/180"}, {"crank": 7}, dps=DPS)
        # s = u . (P - Q), its rate and acceleration by hand from the crank-driven solution
        j = next(j for j in mech["joints"] if j[0] == jname)
        a, P = local_point(mech, j[2])
        g, Q = local_point(mech, j[3])
        ax = _v(j[4])
        nrm = mpmath.sqrt(ax[0] ** 2 + ax[1] ** 2)
        ul = (ax[0] / nrm, ax[1] / nrm)
        thg = r1["theta"][g] if g != "ground" else mpf(0)
        wg = r1["omega"][g] if g != "ground" else mpf(0)
        ag = r1["alpha"][g] if g != "ground" else mpf(0)
        u = _R(thg, ul)
        Ju = (-u[1], u[0])
        Pw, vP, aP = point_state(r1, a, P)
        Qw, vQ, aQ = point_state(r1, g, Q)
        d = [Pw[k] - Qw[k] for k in (0, 1)]
        dd = [vP[k] - vQ[k] for k in (0, 1)]
        ddd = [aP[k] - aQ[k] for k in (0, 1)]
        s = u[0] * d[0] + u[1] * d[1]
        sd = wg * (Ju[0] * d[0] + Ju[1] * d[1]) + u[0] * dd[0] + u[1] * dd[1]
        # u'' = ag J u - wg^2 u
        sdd = ((ag * Ju[0] - wg ** 2 * u[0]) * d[0] + (ag * Ju[1] - wg ** 2 * u[1]) * d[1]
               + 2 * wg * (Ju[0] * dd[0] + Ju[1] * dd[1]) + u[0] * ddd[0] + u[1] * ddd[1])
        r2 = solve(p2, guess, {jname: s}, {jname: sd}, dps=DPS)
        assert abs(r2["driver_acc"][jname] - sdd) < mpf("1e-40") * (abs(sdd) + 1)
        assert abs(r2["driver_pos"][jname] - s) < mpf("1e-45")
        for key in ("theta", "omega", "alpha"):
            for b in r1[key]:
                assert abs(r1[key][b] - r2[key][b]) <= mpf("1e-40") * (abs(r1[key][b]) + 1)
        for jn in r1["reactions"]:
            for x, y in zip(r1["reactions"][jn], r2["reactions"][jn]):
                assert abs(x - y) <= mpf("1e-40") * (abs(x) + 1)


def test_newton_fails_loudly(tmp_path):
    """A crank angle the rod cannot reach raises instead of returning garbage."""
    mech = slider_crank_mech()
    guess, _ = slider_crank_guess(mech, math.radians(50))
    mech["bodies"]["rod"]["points"]["B"] = ("0.01", "0")
    path = write_toml(mech, "crank", tmp_path / "sc.toml")
    with pytest.raises((ConvergenceError, SingularSystemError)):
        solve(path, guess, {"crank": "50*pi/180"}, {"crank": 7}, dps=DPS, max_iter=40)


def test_singular_kkt_raises(tmp_path):
    """A massless crank-rod-slider chain with no inertia at all: the KKT matrix is singular."""
    mech = slider_crank_mech(rod_mass=False)
    for b in ("crank", "slider"):
        mech["bodies"][b]["mass"] = None
        mech["bodies"][b]["inertia"] = None
    mech["loads"] = [ld for ld in mech["loads"] if ld[0] != "gravity"]
    guess, _ = slider_crank_guess(mech, math.radians(50))
    path = write_toml(mech, "crank", tmp_path / "sc.toml")
    with pytest.raises(SingularSystemError):
        solve(path, guess, {"crank": "50*pi/180"}, {"crank": 7}, dps=DPS)


def test_speed():
    """A 4-moving-body mechanism at dps=50: well under 0.5 s per state."""
    import time
    guess = pose_from_angles(PAPER, PAPER_ANGLES)
    t0 = time.perf_counter()
    for w4 in (60, 40, 20):
        solve(PAPER, guess, {"crank": "pi/2", "rocker": "pi"}, {"crank": 40, "rocker": w4}, dps=50)
    assert (time.perf_counter() - t0) / 3 < 0.25
