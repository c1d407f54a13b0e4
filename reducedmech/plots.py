"""Every plot reducedmech draws (matplotlib, Agg canvases, no pyplot): the law of motion
and its energy balance, drawings and an animation of the mechanism, and the design
analyses' charts (inverse dynamics, cycle, member contributions). The analyses compute,
this module draws; every file goes through :mod:`reducedmech.io` (atomic writes)."""

import math
from io import BytesIO
from pathlib import Path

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
    from .drawing import Scene

    plt = _plt()
    X = res.sweep.coords
    scene = Scene(mech, res.sweep.params)
    size = scene.size([X[0]])
    fig, ax = plt.subplots(figsize=(7, 6))
    curves = traced(mech, X, res.sweep.params, trace)
    _trace(ax, curves)
    scene.draw(ax, X[0], size)
    _frame(ax, scene, [X[0]], size, extra=curves.values())
    ax.set_title(f"{res.name}: path of {', '.join(trace)} over the cycle of {res.driver}")
    ax.legend(loc="best", fontsize=8)
    _save(fig, path)
    return fig


def draw_instant(mech, state):
    """The mechanism at an assembled state, to scale, everything labelled (``reducedmech
    draw``); returns the figure."""
    from .drawing import Scene

    plt = _plt()
    scene = Scene(mech, state.params)
    size = scene.size([state.coords])
    fig, ax = plt.subplots(figsize=(7, 6))
    scene.draw(ax, state.coords, size)
    _frame(ax, scene, [state.coords], size)
    model = mech.model
    drivers = ", ".join(f"{d.name} = {math.degrees(state.coords[i]):.4g} deg" if d.kind == "angle" else
                        f"{d.name} = {state.coords[i]:.4g} m" for i, d in enumerate(model.drivers))
    ax.set_title(f"{model.name} at its instant ({drivers})", fontsize=10)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    return fig


def _frame(ax, scene, coords_list, size, extra=()):
    """Equal axes around every pose (and the ``extra`` point arrays), with units."""
    xy = np.array([scene.world(scene.poses(c), b, p) for c in coords_list for b in scene.local
                   for p in scene.local[b].values()] + list(scene.ground.values()) or [[0.0, 0.0]])
    xy = np.concatenate([xy, *[np.asarray(e).reshape(-1, 2) for e in extra]])
    pad = 0.12 * size
    ax.set_xlim(xy[:, 0].min() - pad, xy[:, 0].max() + pad)
    ax.set_ylim(xy[:, 1].min() - pad, xy[:, 1].max() + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def draw_poses(mech, traj, path, instants=None, trace=()):
    """The mechanism drawn to scale at chosen instants (default: 5 across the run), with
    the paths of the points named in ``trace`` over the whole run."""
    plt = _plt()
    n = len(traj.t)
    late = [ti for ti in instants or () if ti > traj.t[-1] + 1e-12]
    idx = sorted(set(np.linspace(0, n - 1, 5).astype(int))) if instants is None else \
        sorted({int(np.argmin(np.abs(traj.t - ti))) for ti in instants if ti <= traj.t[-1] + 1e-12} or {n - 1})
    from .drawing import Scene

    scene = Scene(mech, traj.params)
    size = scene.size([traj.coords[k] for k in idx])
    fig, ax = plt.subplots(figsize=(7, 6))
    if trace:
        _trace(ax, traced(mech, traj.coords, traj.params, trace))
    for j, k in enumerate(idx):
        last = j == len(idx) - 1
        alpha = 1.0 if last else 0.25 + 0.5 * j / max(len(idx) - 1, 1)
        scene.draw(ax, traj.coords[k], size, alpha=alpha, labels=last, static=j == 0)
    _frame(ax, scene, [traj.coords[k] for k in idx], size, extra=traced(mech, traj.coords, traj.params, trace).values())
    ax.set_title(f"{traj.name}: poses at t = " + ", ".join(f"{traj.t[k]:.3g}" for k in idx) + " s"
                 + (f"\n(the run ended at t = {traj.t[-1]:.6g} s, before {', '.join(f'{t:g}' for t in late)} s)"
                    if late else ""), fontsize=10)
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
    angles = [str(c).startswith("phi_") for c in traj.coord_names[:s]]
    unit = "rad" if all(angles) else "m" if not any(angles) else "rad | m"
    axes[0].set_ylabel(f"driver position [{unit}]")
    axes[1].set_ylabel(f"driver rate [{unit}/s]")
    axes[2].set_ylabel(f"driver acceleration [{unit}/s^2]")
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


#: The automatic frame count of the GIF: about this turn of the fastest body per frame
#: [rad], between the two bounds.
FRAME_TURN, MIN_FRAMES, MAX_AUTO_FRAMES = math.radians(15.0), 24, 120


def auto_frames(traj):
    """Frames for about :data:`FRAME_TURN` of the fastest body between frames, between
    :data:`MIN_FRAMES` and :data:`MAX_AUTO_FRAMES` (a slow motion needs few, a fast crank
    looks stroboscopic with too few)."""
    if traj.omega.size == 0 or len(traj.t) < 2:
        return MIN_FRAMES
    omega = np.nan_to_num(np.abs(np.asarray(traj.omega, dtype=float)))
    dt = np.diff(np.asarray(traj.t, dtype=float))[:, None]
    turn = float(np.max(np.sum(0.5 * (omega[1:] + omega[:-1]) * dt, axis=0)))  # the fastest body's total turn
    return int(min(MAX_AUTO_FRAMES, max(MIN_FRAMES, math.ceil(turn / FRAME_TURN))))


def animate(mech, traj, path, frames=None, fps=20, trace=(), progress=True):
    """An animated GIF of the motion; returns the number of frames written (``frames``
    None: :func:`auto_frames`; ``progress``: a bar on a terminal when it takes long).

    The axes, the ground and the ground's guides are rendered once; each frame restores
    them and draws the moving parts (:class:`reducedmech.drawing.Scene`) and the title
    over them (blitting, in memory: no figure is laid out or saved per frame); the frames
    share the first frame's palette."""
    from PIL import Image

    from .drawing import Scene
    from .progress import Progress

    plt = _plt()

    n = len(traj.t)
    frames = auto_frames(traj) if frames is None else frames
    idx = np.unique(np.linspace(0, n - 1, min(frames, n)).astype(int))
    scene = Scene(mech, traj.params)
    poses = [traj.coords[k] for k in idx]
    size = scene.size(poses)
    fig, ax = plt.subplots(figsize=(5, 4.5))
    _frame(ax, scene, poses, size, extra=traced(mech, traj.coords, traj.params, trace).values())
    if trace:
        _trace(ax, traced(mech, traj.coords, traj.params, trace))
    moving = scene.draw(ax, poses[0], size, labels=False, animated=True)
    title = ax.set_title(f"{traj.name}  t = {traj.t[idx[0]]:.4f} s", fontsize=9)
    title.set_animated(True)
    fig.tight_layout()
    canvas = fig.canvas
    canvas.draw()  # everything that does not move, once
    background = canvas.copy_from_bbox(fig.bbox)
    images = []
    bar = Progress(0, len(idx), progress, label=f"writing {Path(path).name}")
    for j, k in enumerate(idx):
        bar.update(j)
        canvas.restore_region(background)
        if j:
            for art in moving:
                art.remove()
            moving = scene.draw(ax, poses[j], size, labels=False, static=False, animated=True)
        for art in moving:
            ax.draw_artist(art)
        title.set_text(f"{traj.name}  t = {traj.t[k]:.4f} s")
        fig.draw_artist(title)
        im = Image.frombuffer("RGBA", canvas.get_width_height(), bytes(canvas.buffer_rgba()), "raw", "RGBA",
                              0, 1).convert("RGB")
        images.append(im.quantize(palette=images[0]) if images else im.quantize(colors=255))
    out = BytesIO()
    images[0].save(out, format="GIF", save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
    io.write_atomic(path, out.getvalue())
    bar.close()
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
