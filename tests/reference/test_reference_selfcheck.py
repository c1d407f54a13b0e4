"""Self-check of the independent absolute-coordinate reference solver (tests/reference).

* The paper five-bar (Voloder & Kljuno 2018, section 8) as reconstructed in
  shared/design/paper-example.md, "Consistent values" table: eps1..eps4, F_B, X_E, Y_E for
  (omega1, omega4) = (40, 60) and (40, 40), to 1e-12 relative.
* An inclined slider-crank with gravity, a spring, a damper, body- and world-frame forces
  and an internal moment, with a crank driver or a prismatic (slider) driver, massive or
  massless rod:
  - energy rate: dT/dt by central finite differences along the motion through the
    instant (driver q(t) = q0 + qd t + qdd t^2 / 2, each T from a fresh solve) equals the
    power of the applied loads computed here by hand from the point velocities;
  - kinematic consistency: d(omega)/dt by finite differences equals alpha (checks gamma);
  - Newton-Euler of every body about its centre with the returned reactions and the loads
    computed here by hand (checks the reaction signs, the prismatic moment, the mass model).
"""

import json
import math
import sys
import tomllib
from pathlib import Path

import mpmath
import pytest
from mpmath import mp, mpf

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from reference.absolute import (  # noqa: E402
    ConvergenceError,
    SingularSystemError,
    Evaluator,
    SpecFormatError,
    load_model,
    solve,
)

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "reducedmech" / "examples" / "paper_fivebar.toml"
DPS = 50


def rel_close(a, b, tol):
    """|a - b| <= tol * max(|b|, 1), evaluated at the solver's working precision."""
    with mp.workdps(DPS + 10):
        return abs(a - b) <= tol * max(abs(b), mpf(1))


# --------------------------------------------------------------------------------------
# paper five-bar
# --------------------------------------------------------------------------------------
def pose_from_angles(spec_path, angles):
    """Frame origins from body angles by walking the revolute joints out from the ground.

    For a joint whose one side is placed: X_new = W - R(theta_new) p_new with W the world
    position of the shared point. Floats, as a caller would give a guess.
    """
    with mp.workdps(30):
        model = load_model(spec_path)
        placed = {"ground": ((0.0, 0.0), 0.0)}
        pts = {"ground": {k: (float(v[0]), float(v[1])) for k, v in model.ground.items()}}
        for b, body in model.bodies.items():
            pts[b] = {k: (float(v[0]), float(v[1])) for k, v in body.points.items()}
        joints = [j for j in model.joints if j.kind == "revolute"]
        names = {j.a for j in joints} | {j.b for j in joints}

        def world(body, p):
            (x, y), th = placed[body]
            c, s = math.cos(th), math.sin(th)
            return (x + c * p[0] - s * p[1], y + s * p[0] + c * p[1])

        def point_local(body, loc):
            return tuple(float(v) for v in loc)

        while len(placed) < len(model.bodies) + 1:
            progress = False
            for j in joints:
                for known, kp, new, np_ in ((j.a, j.P, j.b, j.Q), (j.b, j.Q, j.a, j.P)):
                    if known in placed and new not in placed:
                        W = world(known, point_local(known, kp))
                        th = angles[new]
                        p = point_local(new, np_)
                        c, s = math.cos(th), math.sin(th)
                        placed[new] = ((W[0] - (c * p[0] - s * p[1]), W[1] - (s * p[0] + c * p[1])), th)
                        progress = True
            if not progress:
                raise RuntimeError(f"cannot place {set(model.bodies) - set(placed)} ({names})")
    return {b: (placed[b][0][0], placed[b][0][1], placed[b][1]) for b in model.bodies}


PAPER_ANGLES = {"crank": math.pi / 2, "rod": 0.0, "beam": -math.pi / 2, "rocker": math.pi}

# shared/design/paper-example.md, "Consistent values"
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
    raw = tomllib.loads(PAPER.read_text(), parse_float=str)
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
# slider-crank
# --------------------------------------------------------------------------------------
R_CRANK, L_ROD, BETA_DEG = "0.08", "0.3", "20"
CR = dict(m="1.2", c=("0.05", "-0.01"), J="0.006")          # crank, J about its pivot O
RD = dict(m="0.8", c=("0.15", "0.005"), J="0.03")           # rod, J about A
SL = dict(m="2.0", c=("0.01", "0.02"), J="0.001")           # slider, J about its centre
G = ("0", "-9.81")
K_SPRING, L0_SPRING, C_DAMP = "200", "0.05", "3"
M_CRANK, M_ROD = "5", "0.7"
F_BODY, F_WORLD = ("2", "-1"), ("1", "0.5")
GROUND = dict(O=("0", "0"), G=("0.1", "-0.05"), S=("0.05", "0.3"), D=("0.6", "0.1"))
CRANK_PTS = dict(O=("0.01", "-0.02"), A=("0.09", "-0.02"))  # frame origin off the pivot
ROD_PTS = dict(A=("0", "0"), B=("L", "0"), M=("0.12", "0.02"))
SLIDER_PTS = dict(P=("0", "0"))
ROD_PTS_NUM = {**ROD_PTS, "B": (L_ROD, "0")}  # the rod's points as numbers, for the checks


def _pts(d):
    return "{ " + ", ".join(f'{k} = ["{v[0]}", "{v[1]}"]' for k, v in d.items()) + " }"


def slider_crank_toml(driver, rod_mass=True):
    rod_mass_lines = (
        f'mass = {{ m = "{RD["m"]}", at = ["{RD["c"][0]}", "{RD["c"][1]}"] }}\n'
        f'inertia = {{ J = "{RD["J"]}", about = "A" }}\n' if rod_mass else "")
    return f"""
name = "slider_crank"
angle_unit = "deg"

[parameters]
r = {R_CRANK}
L = "{L_ROD}"
beta = {BETA_DEG}

[ground]
points = {_pts(GROUND)}

[bodies.crank]
points = {_pts(CRANK_PTS)}
mass = {{ m = "{CR["m"]}", at = ["{CR["c"][0]}", "{CR["c"][1]}"] }}
inertia = {{ J = "{CR["J"]}", about = "O" }}

[bodies.rod]
points = {_pts(ROD_PTS)}
{rod_mass_lines}
[bodies.slider]
points = {_pts(SLIDER_PTS)}
mass = {{ m = "{SL["m"]}", at = ["{SL["c"][0]}", "{SL["c"][1]}"] }}
inertia = {{ J = "{SL["J"]}" }}

[[joints]]
revolute = ["ground.O", "crank.O"]

[[joints]]
revolute = ["crank.A", "rod.A"]

[[joints]]
name = "pinB"
revolute = ["rod.B", "slider.P"]

[[joints]]
name = "pj"
prismatic = ["slider.P", "ground.G"]
axis = ["2*cos(beta*pi/180)", "2*sin(beta*pi/180)"]
angle = "beta"

[[loads]]
moment = "{M_CRANK}"
on = "crank"

[[loads]]
moment = "{M_ROD}"
on = "rod"
reacts = "crank"

[[loads]]
gravity = ["{G[0]}", "{G[1]}"]

[[loads]]
spring = ["rod.M", "ground.S"]
k = "{K_SPRING}"
length = "{L0_SPRING}"

[[loads]]
damper = ["slider.P", "ground.D"]
c = "{C_DAMP}"

[[loads]]
force = ["{F_BODY[0]}", "{F_BODY[1]}"]
at = "rod.M"
frame = "body"

[[loads]]
force = ["{F_WORLD[0]}", "{F_WORLD[1]}"]
at = "slider.P"

[drivers]
list = ["{driver}"]
"""


def slider_crank_guess(theta1):
    """Float pose of the slider-crank for the crank angle theta1 (slider on the right)."""
    beta = math.radians(float(BETA_DEG))
    u = (math.cos(beta), math.sin(beta))
    c, s = math.cos(theta1), math.sin(theta1)
    Ol, Al = [tuple(map(float, CRANK_PTS[k])) for k in ("O", "A")]
    Xc = (-(c * Ol[0] - s * Ol[1]), -(s * Ol[0] + c * Ol[1]))
    A = (Xc[0] + c * Al[0] - s * Al[1], Xc[1] + s * Al[0] + c * Al[1])
    Gp = tuple(map(float, GROUND["G"]))
    gA = (Gp[0] - A[0], Gp[1] - A[1])
    b = u[0] * gA[0] + u[1] * gA[1]
    cc = gA[0] ** 2 + gA[1] ** 2 - float(L_ROD) ** 2
    sd = -b + math.sqrt(b * b - cc)
    P = (Gp[0] + sd * u[0], Gp[1] + sd * u[1])
    th2 = math.atan2(P[1] - A[1], P[0] - A[0])
    pose = {"crank": (Xc[0], Xc[1], theta1), "rod": (A[0], A[1], th2), "slider": (P[0], P[1], beta)}
    return pose, sd


# hand-written kinematics / loads for the checks (independent of the solver internals)
def _R(th, p):
    c, s = mpmath.cos(th), mpmath.sin(th)
    return (c * p[0] - s * p[1], s * p[0] + c * p[1])


def _v(x):
    return tuple(mpf(t) for t in x)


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


def body_mass(rod_mass):
    """name -> (m, centre local, J about the centre)."""
    def about_point(d, P):
        m, c = mpf(d["m"]), _v(d["c"])
        P = _v(P)
        return m, c, mpf(d["J"]) - m * ((P[0] - c[0]) ** 2 + (P[1] - c[1]) ** 2)
    out = {"crank": about_point(CR, CRANK_PTS["O"]),
           "slider": (mpf(SL["m"]), _v(SL["c"]), mpf(SL["J"]))}
    out["rod"] = about_point(RD, ROD_PTS["A"]) if rod_mass else (mpf(0), (mpf(0), mpf(0)), mpf(0))
    return out


def applied_loads(res, rod_mass):
    """List of (body, world application point, force, couple) of every applied load."""
    loads = [("crank", None, (mpf(0), mpf(0)), mpf(M_CRANK)),
             ("rod", None, (mpf(0), mpf(0)), mpf(M_ROD)),
             ("crank", None, (mpf(0), mpf(0)), -mpf(M_ROD))]
    g = _v(G)
    for b, (m, c, _J) in body_mass(rod_mass).items():
        if m != 0:
            loads.append((b, point_state(res, b, c)[0], (m * g[0], m * g[1]), mpf(0)))
    # spring rod.M - ground.S
    PM, vM, _ = point_state(res, "rod", ROD_PTS["M"])
    S = _v(GROUND["S"])
    d = (PM[0] - S[0], PM[1] - S[1])
    l = mpmath.sqrt(d[0] ** 2 + d[1] ** 2)
    T = mpf(K_SPRING) * (l - mpf(L0_SPRING))
    loads.append(("rod", PM, (-T * d[0] / l, -T * d[1] / l), mpf(0)))
    # damper slider.P - ground.D
    PP, vP, _ = point_state(res, "slider", SLIDER_PTS["P"])
    D = _v(GROUND["D"])
    d = (PP[0] - D[0], PP[1] - D[1])
    l = mpmath.sqrt(d[0] ** 2 + d[1] ** 2)
    ldot = (d[0] * vP[0] + d[1] * vP[1]) / l
    T = mpf(C_DAMP) * ldot
    loads.append(("slider", PP, (-T * d[0] / l, -T * d[1] / l), mpf(0)))
    # forces
    loads.append(("rod", PM, _R(res["theta"]["rod"], _v(F_BODY)), mpf(0)))
    loads.append(("slider", PP, _v(F_WORLD), mpf(0)))
    return loads


def load_power(res, rod_mass):
    P = mpf(0)
    for body, at, f, M in applied_loads(res, rod_mass):
        w = res["omega"][body]
        P += M * w
        if at is not None:
            x, y, _ = res["pose"][body]
            xd, yd, _ = res["velocity"][body]
            r = (at[0] - x, at[1] - y)
            v = (xd - w * r[1], yd + w * r[0])
            P += f[0] * v[0] + f[1] * v[1]
    return P


CASES = [("crank", True), ("pj", True), ("crank", False), ("pj", False)]


def _solve_sc(path, driver, q, qd, guess):
    return solve(path, guess, {driver: q}, {driver: qd}, dps=DPS)


@pytest.fixture(params=CASES, ids=[f"{d}-{'rodmass' if m else 'massless'}" for d, m in CASES])
def slider_crank(request, tmp_path):
    driver, rod_mass = request.param
    path = tmp_path / "slider_crank.toml"
    path.write_text(slider_crank_toml(driver, rod_mass))
    theta1 = math.radians(50)
    guess, s0 = slider_crank_guess(theta1)
    with mp.workdps(DPS + 10):
        if driver == "crank":
            q0, qd0 = mpf(50) * mp.pi / 180, mpf(7)
        else:
            q0, qd0 = mpf(s0), mpf("-0.4")
    res = _solve_sc(path, driver, q0, qd0, guess)
    return dict(path=path, driver=driver, rod_mass=rod_mass, q0=q0, qd0=qd0, res=res)


def test_slider_crank_energy_rate(slider_crank):
    sc = slider_crank
    res, driver = sc["res"], sc["driver"]
    with mp.workdps(DPS + 10):
        qdd = res["driver_acc"][driver]
        h = mpf("1e-15")
        T = {}
        W = {}
        for sgn in (1, -1):
            t = sgn * h
            q = sc["q0"] + sc["qd0"] * t + qdd * t * t / 2
            qd = sc["qd0"] + qdd * t
            r = _solve_sc(sc["path"], driver, q, qd, res["pose"])
            T[sgn] = r["kinetic_energy"]
            W[sgn] = r["omega"]
        dTdt = (T[1] - T[-1]) / (2 * h)
        P = load_power(res, sc["rod_mass"])
        # the check must be able to fail: the loads do real, non-trivial work
        assert abs(P) > 1 and abs(dTdt) > 1
        assert abs(dTdt - P) <= mpf("1e-20") * (abs(P) + 1), (dTdt, P)
        # kinematic consistency of the accelerations (the gamma terms)
        for body in res["alpha"]:
            fd = (W[1][body] - W[-1][body]) / (2 * h)
            assert abs(fd - res["alpha"][body]) <= mpf("1e-20") * (abs(fd) + 1), body
        # the prismatic driver's s and the kinetic energy by hand
        bm = body_mass(sc["rod_mass"])
        Th = mpf(0)
        for b, (m, c, J) in bm.items():
            _, v, _ = point_state(res, b, c)
            Th += (m * (v[0] ** 2 + v[1] ** 2) + J * res["omega"][b] ** 2) / 2
        assert abs(Th - res["kinetic_energy"]) <= mpf("1e-45") * Th


def test_slider_crank_newton_euler(slider_crank):
    """Every body: sum F = m a_C and sum M_C = J_C alpha with the returned reactions."""
    sc = slider_crank
    res, rod_mass = sc["res"], sc["rod_mass"]
    with mp.workdps(DPS + 10):
        bm = body_mass(rod_mass)
        Fsum = {b: [mpf(0), mpf(0)] for b in bm}
        Msum = {b: mpf(0) for b in bm}
        centre = {b: point_state(res, b, bm[b][1])[0] for b in bm}

        def apply(body, at, f, M):
            if body == "ground":
                return
            Fsum[body][0] += f[0]
            Fsum[body][1] += f[1]
            Msum[body] += M
            if at is not None:
                C = centre[body]
                Msum[body] += (at[0] - C[0]) * f[1] - (at[1] - C[1]) * f[0]

        for load in applied_loads(res, rod_mass):
            apply(*load)
        joints = [("j1", "ground", "O", "crank", "O"), ("j2", "crank", "A", "rod", "A"),
                  ("pinB", "rod", "B", "slider", "P"), ("pj", "slider", "P", "ground", "G")]
        for name, a, P, b, _Q in joints:
            pts = {"ground": GROUND, "crank": CRANK_PTS, "rod": ROD_PTS_NUM, "slider": SLIDER_PTS}
            at = point_state(res, a, pts[a][P])[0]
            rx = res["reactions"][name]
            F = (rx[0], rx[1])
            Mz = rx[2] if len(rx) == 3 else mpf(0)
            assert len(rx) == (3 if name == "pj" else 2)
            apply(a, at, F, Mz)                     # second on first, at the first's point
            apply(b, at, (-F[0], -F[1]), -Mz)       # and its opposite on the second
        for b, (m, c, J) in bm.items():
            _, _, aC = point_state(res, b, c)
            scale = sum(abs(x) for x in Fsum[b]) + abs(Msum[b]) + 1
            assert abs(Fsum[b][0] - m * aC[0]) <= mpf("1e-45") * scale, b
            assert abs(Fsum[b][1] - m * aC[1]) <= mpf("1e-45") * scale, b
            assert abs(Msum[b] - J * res["alpha"][b]) <= mpf("1e-45") * scale, b
        # the prismatic reaction is normal to the axis and its moment is not trivially zero
        beta = mpf(BETA_DEG) * mp.pi / 180
        Fp = res["reactions"]["pj"]
        assert abs(Fp[0] * mpmath.cos(beta) + Fp[1] * mpmath.sin(beta)) < mpf("1e-45") * (abs(Fp[0]) + 1)
        assert abs(Fp[2]) > mpf("1e-3")


def test_slider_crank_driver_consistency(tmp_path):
    """The crank-driven and the slider-driven solves of the same state agree."""
    guess, _ = slider_crank_guess(math.radians(50))
    p1, p2 = tmp_path / "a.toml", tmp_path / "b.toml"
    p1.write_text(slider_crank_toml("crank"))
    p2.write_text(slider_crank_toml("pj"))
    with mp.workdps(DPS + 10):
        r1 = solve(p1, guess, {"crank": "50*pi/180"}, {"crank": 7}, dps=DPS)
        # s = u . (P - G) and sdot = u . v_P by hand (slider point P is the slider's origin)
        beta = mpf(BETA_DEG) * mp.pi / 180
        u = (mpmath.cos(beta), mpmath.sin(beta))
        x, y, _ = r1["pose"]["slider"]
        xd, yd, _ = r1["velocity"]["slider"]
        Gp = _v(GROUND["G"])
        s = (x - Gp[0]) * u[0] + (y - Gp[1]) * u[1]
        sd = xd * u[0] + yd * u[1]
        r2 = solve(p2, guess, {"pj": s}, {"pj": sd}, dps=DPS)
        assert abs(r2["driver_acc"]["pj"] - (r1["acceleration"]["slider"][0] * u[0]
                                             + r1["acceleration"]["slider"][1] * u[1])) < mpf("1e-40")
        for key in ("theta", "omega", "alpha"):
            for b in r1[key]:
                assert abs(r1[key][b] - r2[key][b]) <= mpf("1e-40") * (abs(r1[key][b]) + 1)
        for j in r1["reactions"]:
            for p, q in zip(r1["reactions"][j], r2["reactions"][j]):
                assert abs(p - q) <= mpf("1e-40") * (abs(p) + 1)


def test_newton_fails_loudly(tmp_path):
    """A crank angle the rod cannot reach raises instead of returning garbage."""
    path = tmp_path / "sc.toml"
    text = slider_crank_toml("crank").replace('L = "0.3"', 'L = "0.01"')
    path.write_text(text)
    guess, _ = slider_crank_guess(math.radians(50))
    with pytest.raises((ConvergenceError, SingularSystemError)):
        solve(path, guess, {"crank": "50*pi/180"}, {"crank": 7}, dps=DPS, max_iter=40)
