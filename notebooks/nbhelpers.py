"""Display helpers shared by the notebooks (formatting, typesetting, drawing).

Nothing here derives anything: every quantity comes from reducedmech. The helpers only

- format numbers for printing (``fmt``, ``table``), so that round-off zeros print as 0
  and the stored outputs do not depend on the last bits of a platform's arithmetic;
- typeset the derived straight-line program (``DerivedMechanism.program``) with
  readable LaTeX names (``names``, ``show_program``);
- evaluate that program with exact rational inputs (``exact``), to typeset its values
  at a pose whose angles are multiples of pi/2 (the paper's pose);
- draw a mechanism to scale from ``reducedmech.plots.point_positions`` and
  ``Mechanism.body_poses`` (``draw``).
"""

import math
import re

import numpy as np
import sympy as sp
from IPython.display import Math, display

from reducedmech.plots import point_positions
from reducedmech.quantities import Kind

__all__ = ["fmt", "sig", "table", "names", "show_program", "show_equations", "exact", "exact_inputs", "draw"]


def fmt(value, digits=12, zero=1e-12):
    """``value`` to ``digits`` significant digits; |value| < ``zero`` prints as 0."""
    value = float(value)
    if abs(value) < zero:
        return "0"
    return f"{value:.{digits}g}"


def sig(value, digits=15):
    """An exact (rational) SymPy value correctly rounded to ``digits`` significant digits."""
    from decimal import Decimal, localcontext

    r = sp.Rational(value)
    with localcontext() as ctx:
        ctx.prec = digits
        return str(Decimal(int(r.p)) / Decimal(int(r.q)))


def table(header, rows, digits=12, zero=1e-12):
    """Print a fixed-width table; floats are formatted with :func:`fmt`."""
    cells = [[c if isinstance(c, str) else fmt(c, digits, zero) for c in row] for row in rows]
    widths = [max(len(str(h)), *(len(r[i]) for r in cells)) for i, h in enumerate(header)]
    line = "  ".join(f"{h:>{w}}" if i else f"{h:<{w}}" for i, (h, w) in enumerate(zip(header, widths)))
    print(line)
    print("-" * len(line))
    for r in cells:
        print("  ".join(f"{c:>{w}}" if i else f"{c:<{w}}" for i, (c, w) in enumerate(zip(r, widths))))


def names(derived, bodies=None, drivers=None):
    """LaTeX names for the inputs and intermediates of a derived program.

    ``bodies`` maps a body name to its label (the paper's member numbers), ``drivers`` a
    driver name to the label of its partial reduced mechanism (I, II, ...). Every
    intermediate's LaTeX comes from its quantity record (``derived.program.record``),
    filled in with these labels; inputs are named here.
    """
    bodies = dict(bodies or {})
    drivers = dict(drivers or {})
    for b in derived.body_names:
        bodies.setdefault(b, r"\mathrm{%s}" % b.replace("_", r"\_"))
    for q in derived.driver_names:
        drivers.setdefault(q, r"\mathrm{%s}" % q.replace("_", r"\_"))
    model = derived.model
    coord_tex, rate_tex = {}, {}
    for name, c in zip(derived.chain.coord_names, derived.coords):
        if name in model.bodies:
            coord_tex[name] = r"\varphi_{%s}" % bodies[name]
            rate_tex[name] = r"\omega_{%s}" % bodies[name]
        else:
            coord_tex[name] = r"s_{\mathrm{%s}}" % name.replace("_", r"\_")
            rate_tex[name] = r"\dot s_{\mathrm{%s}}" % name.replace("_", r"\_")
    points = {}
    for b, body in model.bodies.items():
        if body.com is not None:
            points[(b, *(sp.sympify(c) for c in body.com))] = "C,%s" % bodies[b]
    out = {}
    for name, c in zip(derived.chain.coord_names, derived.coords):
        out[c] = coord_tex[name]
    for q, r in zip(derived.driver_names, derived.rates):
        out[r] = rate_tex[q]
    for q, m in zip(derived.driver_names, derived.mu):
        out[m] = r"\mu_{%s}" % drivers[q]
    for p in model.parameters:
        out[p] = _parameter_tex(p.name)
    for sym, _ in derived.program.assignments:
        rec = derived.program.record(sym)
        if rec.kind is Kind.ACC or rec.kind is Kind.COORD_ACC:
            out[sym] = {**{q: r"\varepsilon_{%s}" % bodies[q] for q in model.bodies}}.get(
                rec.coordinate, r"\ddot s_{\mathrm{%s}}" % rec.coordinate)
        elif rec.kind is Kind.OMEGA and rec.body in model.bodies:
            out[sym] = r"\omega_{%s}" % bodies[rec.body]
        else:
            out[sym] = rec.latex_with(bodies=bodies, drivers=drivers, coordinates=coord_tex, points=points)
    return out


def _parameter_tex(name):
    """A parameter's name typeset with its index: JC3 -> J_{C3}, J1A -> J_{1A}, m3 -> m_3."""
    for pattern, form in ((r"J([A-Z])(\d+)", r"J_{%s%s}"), (r"([A-Za-z])(\d+)([A-Z]?)", r"%s_{%s%s}")):
        m = re.fullmatch(pattern, name)
        if m:
            return form % m.groups()
    return r"\mathrm{%s}" % name.replace("_", r"\_")


def show_program(derived, targets, labels, skip=()):
    """Typeset the program's assignments that ``targets`` need, in order, as one aligned block."""
    lines = []
    for sym, e in derived.program.needed(targets):
        rec = derived.program.record(sym)
        if sym.name in skip or (rec.kind in (Kind.BLOCK_INDICATOR, Kind.COUPLING) and sym not in targets):
            continue
        lines.append(sp.latex(sym, symbol_names=labels) + " &= " + sp.latex(e, symbol_names=labels))
    display(Math(r"\begin{aligned}" + r"\\ ".join(lines) + r"\end{aligned}"))


def show_equations(pairs, labels=None):
    """Typeset ``[(lhs, rhs), ...]`` (SymPy objects or LaTeX strings) as one aligned block."""
    def tex(x):
        return x if isinstance(x, str) else sp.latex(x, symbol_names=labels or {})
    display(Math(r"\begin{aligned}" + r"\\ ".join(f"{tex(a)} &= {tex(b)}" for a, b in pairs) + r"\end{aligned}"))


def exact_inputs(derived, state, keep_rates=True):
    """Exact values of a state's inputs: angles as rational multiples of pi (the pose must
    be one, to 1e-12), parameters as rationals; the rates stay symbolic by default."""
    vals = {}
    for c, v in zip(derived.coords, state.coords):
        if c.name.startswith("phi_"):
            vals[c] = sp.nsimplify(v / math.pi, tolerance=1e-12, rational=True) * sp.pi
        else:
            vals[c] = sp.nsimplify(v, tolerance=1e-12, rational=True)
    for p, v in zip(derived.params, state.params):
        vals[p] = sp.nsimplify(v, rational=True)
    if not keep_rates:
        vals.update({r: sp.nsimplify(v, rational=True) for r, v in zip(derived.rates, state.rates)})
    return vals


def exact(derived, targets, values, overrides=None):
    """Walk the derived program with exact inputs ``values``: the targets' exact values.

    ``overrides`` (intermediate name -> value) forces intermediates, like the
    ``overrides`` of ``Equations.evaluate``."""
    vals = dict(values)
    overrides = {k: sp.nsimplify(v, rational=True) for k, v in (overrides or {}).items()}
    for sym, e in derived.program.needed(targets):
        vals[sym] = overrides[sym.name] if sym.name in overrides else sp.simplify(e.xreplace(vals))
    return [sp.expand(sp.sympify(t).xreplace(vals)) for t in targets]


def _com_world(mech, state):
    """World positions of the centres of mass, from the bodies' frames (body_poses)."""
    subs = dict(zip(mech.model.parameters, state.params))
    poses = mech.body_poses(state)
    out = {}
    for b, body in mech.model.bodies.items():
        if body.com is None:
            continue
        x, y, th = poses[b]
        cx, cy = (float(sp.sympify(c).subs(subs)) for c in body.com)
        out[b] = np.array([x + math.cos(th) * cx - math.sin(th) * cy, y + math.sin(th) * cx + math.cos(th) * cy])
    return out


def draw(ax, mech, state, *, members=None, com_labels=None, title=None, show_guides=True, point_labels=True,
         block=None):
    """Draw ``mech`` at ``state`` to scale: members as lines through their points, ground
    pivots as triangles, centres of mass as circles, prismatic guides as dashed lines;
    point names (and ``com_labels``, body -> label) written beside them."""
    colors = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink"]
    pts = point_positions(mech, state.coords, state.params)
    members = members or {}
    allxy = np.array([v[0] for v in pts.values()])
    span = max(np.ptp(allxy[:, 0]), np.ptp(allxy[:, 1]), 1e-9)
    block = block or 0.06 * span
    poses = mech.body_poses(state)
    subs = dict(zip(mech.model.parameters, state.params))
    if show_guides:
        for j in mech.model.joints:
            if j.kind != "prismatic":
                continue
            g = j.second.body
            q = pts[(g, j.second.point)][0] if g != "ground" else np.array(
                [float(sp.sympify(c).subs(subs)) for c in mech.model.ground[j.second.point]])
            th = poses[g][2] if g != "ground" else 0.0
            ux, uy = (float(sp.sympify(c).subs(subs)) for c in j.axis)
            u = np.array([math.cos(th) * ux - math.sin(th) * uy, math.sin(th) * ux + math.cos(th) * uy])
            u /= np.hypot(*u)
            p = pts[(j.first.body, j.first.point)][0]
            s = float(u @ (p - q))
            a, b = min(0.0, s) - 0.3 * span, max(0.0, s) + 0.3 * span
            ax.plot([q[0] + a * u[0], q[0] + b * u[0]], [q[1] + a * u[1], q[1] + b * u[1]], "k--", lw=0.8, alpha=0.6)
    for i, (b, body) in enumerate(mech.model.bodies.items()):
        xy = np.array([pts[(b, p)][0] for p in body.points])
        c = colors[i % len(colors)]
        label = members.get(b, b)
        if len(xy) == 1:  # a slider block: a square around its point, turned with its frame
            th = poses[b][2]
            R = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
            sq = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1], [-1, -1]]) * block / 2
            sq = xy[0] + sq @ R.T
            ax.fill(sq[:, 0], sq[:, 1], color=c, alpha=0.35, label=label)
            ax.plot(sq[:, 0], sq[:, 1], color=c, lw=1.5)
        elif len(xy) >= 3:  # a plate: its outline, lightly filled
            ax.fill(xy[:, 0], xy[:, 1], color=c, alpha=0.2)
            closed = np.vstack([xy, xy[:1]])
            ax.plot(closed[:, 0], closed[:, 1], "-", color=c, lw=2, label=label, solid_joinstyle="round")
        else:
            ax.plot(xy[:, 0], xy[:, 1], "-", color=c, lw=3, label=label, solid_capstyle="round")
    ground = {n: np.array([float(sp.sympify(c).subs(subs)) for c in xy]) for n, xy in mech.model.ground.items()}
    for ld in mech.model.loads:  # springs and dampers: a thin dotted line between their ends
        if hasattr(ld, "a") and hasattr(ld, "b"):
            ends = [ground[r.point] if r.body == "ground" else pts[(r.body, r.point)][0] for r in (ld.a, ld.b)]
            ax.plot([ends[0][0], ends[1][0]], [ends[0][1], ends[1][1]], ":", color="0.3", lw=1.5)
    seen = []
    for (b, p), v in pts.items():
        v = v[0]
        ax.plot(*v, "o", color="white", mec="k", ms=6, zorder=5)
        if point_labels and not any(np.hypot(*(v - w)) < 1e-9 * span for w in seen):
            seen.append(v)
            ax.annotate(p, v, textcoords="offset points", xytext=(6, 5), fontsize=11, weight="bold")
    for name, g in ground.items():
        ax.plot(*g, "k^", ms=11, zorder=4)
        if point_labels and not any(np.hypot(*(g - w)) < 1e-9 * span for w in seen):
            seen.append(g)
            ax.annotate(name, g, textcoords="offset points", xytext=(6, -14), fontsize=11, weight="bold")
    for b, c in _com_world(mech, state).items():
        ax.plot(*c, "o", color="k", ms=5, zorder=6)
        if com_labels and b in com_labels:
            ax.annotate(com_labels[b], c, textcoords="offset points", xytext=(6, -4), fontsize=10)
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    if title:
        ax.set_title(title)
    ax.legend(loc="best", fontsize=8)
    return pts
