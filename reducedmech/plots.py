"""Every plot reducedmech draws (matplotlib, Agg canvases, no pyplot): the law of motion
and its energy balance, drawings and an animation of the mechanism, and the design
analyses' charts (inverse dynamics, cycle, member contributions). The analyses compute,
this module draws; every file goes through :mod:`reducedmech.io` (atomic writes)."""

import math
from io import BytesIO

import numpy as np

from . import io

__all__ = ["plot_motion", "plot_energy", "draw_poses", "animate", "point_positions", "plot_torque", "plot_cycle",
           "plot_members"]


class _Figures:
    """Figures without pyplot: no global backend switch (notebooks keep theirs), no
    figure registry to leak; each figure draws on its own Agg canvas."""

    @staticmethod
    def subplots(*args, figsize=None, squeeze=True, **kw):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        fig = Figure(figsize=figsize)
        FigureCanvasAgg(fig)
        return fig, fig.subplots(*args, squeeze=squeeze, **kw)

    @staticmethod
    def close(fig):
        pass


def _plt():
    return _Figures


def _save(fig, path):
    """Lay the figure out and write it as a PNG (110 dpi), atomically."""
    fig.tight_layout()
    io.save_figure(fig, path, dpi=110)


def point_positions(mech, coords, params):
    """World positions of every body point: ``{(body, point): array (N, 2)}``."""
    import sympy as sp

    chain = mech.chain
    key = "_point_fn"
    if not hasattr(mech, key):
        refs = [(b, p) for b, body in mech.model.bodies.items() for p in body.points]
        exprs = []
        for b, p in refs:
            w = chain.world_local(b, mech.model.bodies[b].points[p])
            exprs += [w[0], w[1]]
        fn = sp.lambdify((chain.coords, mech.model.parameters), exprs, dummify=True, modules="numpy")
        setattr(mech, key, (refs, fn))
    refs, fn = getattr(mech, key)
    coords = np.atleast_2d(coords)
    npar = len(mech.model.parameters)
    vals = fn(coords.T, list(params[:npar]))
    n = coords.shape[:1]
    return {ref: np.stack([np.broadcast_to(vals[2 * i], n), np.broadcast_to(vals[2 * i + 1], n)], axis=-1)
            for i, ref in enumerate(refs)}


def _ground_points(mech, params):
    import sympy as sp

    subs = dict(zip(mech.model.parameters, params))
    return {n: np.array([float(sp.sympify(c).subs(subs)) for c in xy]) for n, xy in mech.model.ground.items()}


def _draw(ax, mech, pts, k, ground, color=None, alpha=1.0):
    colors = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:olive"]
    artists = []
    for i, (b, body) in enumerate(mech.model.bodies.items()):
        xy = np.array([pts[(b, p)][k] for p in body.points])
        if len(xy) >= 3:
            xy = np.vstack([xy, xy[:1]])
        (line,) = ax.plot(xy[:, 0], xy[:, 1], "-o", color=color or colors[i % len(colors)], lw=2.5, ms=4,
                          alpha=alpha, label=b if alpha == 1.0 else None)
        artists.append(line)
    for name, g in ground.items():
        ax.plot([g[0]], [g[1]], "k^", ms=8)
        ax.annotate(name, g, textcoords="offset points", xytext=(4, -12), fontsize=8)
    return artists


def _trace(ax, curves):
    """The paths of traced points (``{name: (N, 2)}``), thin, each labelled."""
    for name, xy in curves.items():
        ax.plot(xy[:, 0], xy[:, 1], "-", color="0.25", lw=1.0, alpha=0.8, label=f"path of {name}")


def traced(mech, coords, params, names):
    """``{name: positions (N, 2)}`` of the named points (``"body.point"``)."""
    pts = point_positions(mech, coords, params)
    return {n: pts[tuple(n.split(".", 1))] for n in names}


def draw_coupler_curves(mech, res, path, trace=()):
    """The mechanism at the first pose of a cycle with the traced points' curves over it
    (``cycle --trace``)."""
    plt = _plt()
    X = res.sweep.coords
    pts = point_positions(mech, X, res.sweep.params)
    ground = _ground_points(mech, res.sweep.params)
    fig, ax = plt.subplots(figsize=(7, 6))
    _trace(ax, {n: pts[tuple(n.split(".", 1))] for n in trace})
    _draw(ax, mech, pts, 0, ground)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{res.name}: path of {', '.join(trace)} over the cycle of {res.driver}")
    ax.legend(loc="best", fontsize=8)
    _save(fig, path)
    return fig


def draw_poses(mech, traj, path, instants=None, trace=()):
    """The mechanism drawn to scale at chosen instants (default: 5 across the run), with
    the paths of the points named in ``trace`` over the whole run."""
    plt = _plt()
    n = len(traj.t)
    idx = sorted(set(np.linspace(0, n - 1, 5).astype(int))) if instants is None else \
        sorted({int(np.argmin(np.abs(traj.t - ti))) for ti in instants})
    pts = point_positions(mech, traj.coords, traj.params)
    ground = _ground_points(mech, traj.params)
    fig, ax = plt.subplots(figsize=(7, 6))
    _trace(ax, {n: pts[tuple(n.split(".", 1))] for n in trace})
    for j, k in enumerate(idx):
        alpha = 1.0 if j == len(idx) - 1 else 0.25 + 0.5 * j / max(len(idx) - 1, 1)
        _draw(ax, mech, pts, k, ground, alpha=alpha)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{traj.name}: poses at t = " + ", ".join(f"{traj.t[k]:.3g}" for k in idx) + " s")
    ax.legend(loc="best", fontsize=8)
    _save(fig, path)
    return fig


def plot_motion(traj, path):
    """phi_q, omega_q and eps_q of the driving members against time."""
    plt = _plt()
    s = len(traj.driver_names)
    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    for i, q in enumerate(traj.driver_names):
        axes[0].plot(traj.t, traj.coords[:, i], label=q)
        axes[1].plot(traj.t, traj.rates[:, i], label=q)
        axes[2].plot(traj.t, traj.accs[:, i], label=q)
    axes[0].set_ylabel("phi_q [rad or m]")
    axes[1].set_ylabel("omega_q [1/s]")
    axes[2].set_ylabel("eps_q [1/s^2]")
    axes[2].set_xlabel("t [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes[0].set_title(f"{traj.name}: law of motion ({traj.method}, {traj.backend})" if s else traj.name)
    _save(fig, path)
    return fig


def plot_reactions(traj, path):
    """Bearing loads along a run: every joint's force magnitude, and the shaking force
    and moment on the frame (``simulate --reactions``)."""
    plt = _plt()
    rr = traj.reactions
    fig, axes = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    for j, r in rr.values.items():
        axes[0].plot(traj.t, np.hypot(r[:, 0], r[:, 1]), label=f"joint {j}")
    axes[0].set_ylabel("|joint force| [N]")
    axes[0].set_title(f"{traj.name}: joint reactions and the shaking force and moment on the frame")
    axes[0].legend(fontsize=8, ncol=min(4, len(rr.values)) or 1)
    force = np.hypot(rr.shaking_force[:, 0], rr.shaking_force[:, 1])
    axes[1].plot(traj.t, force, color="C0", label="|shaking force| [N]")
    axes[1].set_ylabel("|shaking force| [N]", color="C0")
    twin = axes[1].twinx()
    twin.plot(traj.t, rr.shaking_moment, color="C3", label="shaking moment about the origin [N m]")
    twin.set_ylabel("shaking moment [N m]", color="C3")
    axes[1].set_xlabel("t [s]")
    lines = axes[1].get_lines() + twin.get_lines()
    axes[1].legend(lines, [ln.get_label() for ln in lines], fontsize=8)
    for ax in axes:
        ax.grid(alpha=0.3)
    _save(fig, path)
    return fig


def plot_energy(traj, path):
    """Energy balance error E(t) - E(0) - W_nc(t), relative, against time."""
    plt = _plt()
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    axes[0].plot(traj.t, traj.T, label="T")
    axes[0].plot(traj.t, traj.V, label="V")
    axes[0].plot(traj.t, traj.T + traj.V - traj.work, label="T + V - W_nc")
    axes[0].set_ylabel("energy [J]")
    axes[0].legend(fontsize=8)
    err = np.abs(traj.energy_error)
    axes[1].semilogy(traj.t, np.maximum(err, 1e-17))
    axes[1].set_ylabel("|energy balance error| (relative)")
    axes[1].set_xlabel("t [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
    _save(fig, path)
    return fig


def animate(mech, traj, path, frames=60, fps=20, trace=()):
    """An animated GIF of the motion; returns the number of frames written.

    The axes and the ground are rendered once; each frame restores them and draws only
    the bodies' lines and the title over them (blitting, in memory: no figure is laid out
    or saved per frame); the frames share the first frame's palette."""
    from PIL import Image

    plt = _plt()

    n = len(traj.t)
    idx = np.unique(np.linspace(0, n - 1, min(frames, n)).astype(int))
    pts = point_positions(mech, traj.coords, traj.params)
    ground = _ground_points(mech, traj.params)
    allxy = np.concatenate([v for v in pts.values()] + [np.array(list(ground.values()))])
    pad = 0.1 * max(np.ptp(allxy[:, 0]), np.ptp(allxy[:, 1]), 1e-9)
    fig, ax = plt.subplots(figsize=(5, 4.5))
    ax.set_xlim(allxy[:, 0].min() - pad, allxy[:, 0].max() + pad)
    ax.set_ylim(allxy[:, 1].min() - pad, allxy[:, 1].max() + pad)
    ax.set_aspect("equal")
    _trace(ax, {n: pts[tuple(n.split(".", 1))] for n in trace})
    lines = _draw(ax, mech, pts, idx[0], ground)
    title = ax.set_title(f"{traj.name}  t = {traj.t[idx[0]]:.4f} s", fontsize=9)
    fig.tight_layout()
    for art in (*lines, title):
        art.set_animated(True)
    canvas = fig.canvas
    canvas.draw()  # everything that does not move, once
    background = canvas.copy_from_bbox(fig.bbox)
    bodies = list(mech.model.bodies.items())
    images = []
    for k in idx:
        canvas.restore_region(background)
        for line, (b, body) in zip(lines, bodies):
            xy = np.array([pts[(b, p)][k] for p in body.points])
            if len(xy) >= 3:
                xy = np.vstack([xy, xy[:1]])
            line.set_data(xy[:, 0], xy[:, 1])
            ax.draw_artist(line)
        title.set_text(f"{traj.name}  t = {traj.t[k]:.4f} s")
        fig.draw_artist(title)
        im = Image.frombuffer("RGBA", canvas.get_width_height(), bytes(canvas.buffer_rgba()), "raw", "RGBA",
                              0, 1).convert("RGB")
        images.append(im.quantize(palette=images[0]) if images else im.quantize(colors=255))
    out = BytesIO()
    images[0].save(out, format="GIF", save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
    io.write_atomic(path, out.getvalue())
    plt.close(fig)
    return len(idx)


# -- design analyses (reducedmech.design) ---------------------------------------------------

def plot_torque(res, path):
    """phi, omega, eps, tau of every driver and the reactions' magnitudes against time
    (a :class:`~reducedmech.design.torque.TorqueResult`)."""
    plt = _plt()
    fig, axes = plt.subplots(5, 1, figsize=(8, 11), sharex=True)
    for i, q in enumerate(res.driver_names):
        axes[0].plot(res.t, res.phi[:, i], label=q)
        axes[1].plot(res.t, res.omega[:, i], label=q)
        axes[2].plot(res.t, res.eps[:, i], label=q)
        axes[3].plot(res.t, res.tau[:, i], label=q)
    for j, r in res.reactions.items():
        if np.any(np.isfinite(r)):
            axes[4].plot(res.t, np.hypot(r[:, 0], r[:, 1]), label=j)
    for ax, lab in zip(axes, ("phi_q [rad, m]", "omega_q [1/s]", "eps_q [1/s^2]", "tau_q [N m, N]", "|R_j| [N]")):
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes[-1].set_xlabel("t [s]")
    axes[0].set_title(f"{res.name}: driving moments for the prescribed motion")
    _save(fig, path)
    plt.close(fig)


def plot_cycle(res, path):
    """J*_q and the mixed inertias, the coupling ratios, the singularity indicators and
    cond(Phi_d), and the torque for constant speed, against the swept driver (a
    :class:`~reducedmech.design.cycle.CycleResult`)."""
    plt = _plt()
    sw = res.sweep
    x = np.degrees(sw.values) if res.unit == "rad" else sw.values
    xl = f"{res.driver} [{'deg' if res.unit == 'rad' else 'm'}]"
    s = len(res.driver_names)
    fig, axes = plt.subplots(4, 1, figsize=(8, 11), sharex=True)
    for q, n in enumerate(res.driver_names):
        axes[0].plot(x, res.Jstar[:, q], label=f"J*_{n}")
    for q in range(s):
        for r in range(q + 1, s):
            axes[0].plot(x, res.Jmix[:, q, r], "--", label=f"J*_{res.driver_names[q]},{res.driver_names[r]}")
            axes[1].plot(x, res.coupling[:, q, r], label=f"{res.driver_names[q]}-{res.driver_names[r]}")
    rot = res.unit == "rad"
    axes[0].set_ylabel(f"reduced inertia [{'kg m^2' if rot else 'kg'}]")
    axes[1].set_ylabel("coupling ratio")
    mu_ax = axes[1] if s == 1 else axes[1].twinx()
    for j, mu in res.transmission.items():
        mu_ax.plot(x, np.degrees(mu), "-." if s > 1 else "-", label=f"transmission angle at {j}")
    if res.transmission:
        mu_ax.axhspan(0, 40, color="r", alpha=0.06)
        mu_ax.axhspan(140, 180, color="r", alpha=0.06)
        mu_ax.set_ylabel("transmission angle [deg]" if s == 1 else "transmission angle [deg] (dash-dot)")
        if s > 1:
            mu_ax.legend(fontsize=8, loc="lower right")
    elif s == 1:
        axes[1].text(0.5, 0.5, "one driver, no joint between two driven binary links: nothing to show here",
                     ha="center", va="center", transform=axes[1].transAxes)
    for k in range(res.indicator.shape[1]):
        axes[2].semilogy(x, np.maximum(res.indicator[:, k], 1e-17), label=f"loop block {k}: |det| / prod |col|")
    axes[2].semilogy(x, 1.0 / res.cond, "k:", label="1 / cond(Phi_d)")
    for d in sw.dead_centres:
        xv = math.degrees(d.value) if res.unit == "rad" else d.value
        for ax in axes:
            ax.axvline(xv, color="r", lw=0.8, alpha=0.6)
    axes[2].set_ylabel("distance from a dead centre")
    for q, n in enumerate(res.driver_names):
        axes[3].plot(x, res.tau[:, q], label=f"tau_{n}")
    axes[3].set_ylabel(f"driving {'moment [N m]' if rot else 'force [N]'} at constant speed\n(beyond the spec's loads)")
    axes[3].set_xlabel(xl)
    for ax in axes:
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    axes[0].set_title(f"{res.name}: cycle of {res.driver} at {res.omega:g} {'rad/s' if res.unit == 'rad' else 'm/s'}")
    _save(fig, path)
    plt.close(fig)


def plot_members(res, path, q=None):
    """Stacked member shares of J*_q, and each member's M*_ext,q and M*_in,omega,q (a
    :class:`~reducedmech.design.members.MembersResult`; ``q`` the partial mechanism,
    default the swept driver)."""
    plt = _plt()
    q = q or res.driver
    qi = res.driver_names.index(q)
    x = np.degrees(res.values) if res.unit == "rad" else res.values
    fig, axes = plt.subplots(3, 1, figsize=(8, 10), sharex=True)
    axes[0].stackplot(x, *[res.Jstar[b][:, qi] for b in res.bodies], labels=list(res.bodies), alpha=0.85)
    axes[0].plot(x, res.total["Jstar"][:, qi], "k", lw=1, label="J* (total)")
    axes[0].set_ylabel(f"J*_{q} by member")
    for k, ax, lab in (("Mext", axes[1], "M*_ext"), ("Min", axes[2], "M*_in,omega")):
        for b in res.bodies:
            ax.plot(x, getattr(res, k)[b][:, qi], label=b)
        ax.plot(x, res.total[k][:, qi], "k", lw=1, label="total")
        ax.set_ylabel(f"{lab},{q} by member")
    axes[-1].set_xlabel(f"{res.driver} [{'deg' if res.unit == 'rad' else 'm'}]")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes[0].set_title(f"{res.name}: member contributions, partial mechanism {q}")
    _save(fig, path)
    plt.close(fig)
