"""Plots of a simulation and drawings of the mechanism (matplotlib, Agg backend)."""

import numpy as np

__all__ = ["plot_motion", "plot_energy", "draw_poses", "animate", "point_positions"]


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
        fn = sp.lambdify((chain.coords, mech.model.parameters), exprs, modules="numpy")
        setattr(mech, key, (refs, fn))
    refs, fn = getattr(mech, key)
    coords = np.atleast_2d(coords)
    npar = len(mech.model.parameters)
    vals = fn(coords.T, list(params[:npar]))
    return {ref: np.stack([np.broadcast_to(vals[2 * i], coords.shape[:1]), np.broadcast_to(vals[2 * i + 1], coords.shape[:1])], axis=-1)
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


def draw_poses(mech, traj, path, instants=None):
    """The mechanism drawn to scale at chosen instants (default: 5 across the run)."""
    plt = _plt()
    n = len(traj.t)
    idx = sorted(set(np.linspace(0, n - 1, 5).astype(int))) if instants is None else \
        sorted({int(np.argmin(np.abs(traj.t - ti))) for ti in instants})
    pts = point_positions(mech, traj.coords, traj.params)
    ground = _ground_points(mech, traj.params)
    fig, ax = plt.subplots(figsize=(7, 6))
    for j, k in enumerate(idx):
        alpha = 1.0 if j == len(idx) - 1 else 0.25 + 0.5 * j / max(len(idx) - 1, 1)
        _draw(ax, mech, pts, k, ground, alpha=alpha)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{traj.name}: poses at t = " + ", ".join(f"{traj.t[k]:.3g}" for k in idx) + " s")
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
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
    fig.tight_layout()
    fig.savefig(path, dpi=110)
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
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return fig


def animate(mech, traj, path, frames=60, fps=20):
    """An animated GIF of the motion; returns the number of frames written."""
    plt = _plt()
    from matplotlib.animation import FuncAnimation, PillowWriter

    n = len(traj.t)
    idx = np.unique(np.linspace(0, n - 1, min(frames, n)).astype(int))
    pts = point_positions(mech, traj.coords, traj.params)
    ground = _ground_points(mech, traj.params)
    allxy = np.concatenate([v for v in pts.values()] + [np.array(list(ground.values()))])
    pad = 0.1 * max(np.ptp(allxy[:, 0]), np.ptp(allxy[:, 1]), 1e-9)
    fig, ax = plt.subplots(figsize=(5, 4.5))

    def frame(j):
        ax.clear()
        ax.set_xlim(allxy[:, 0].min() - pad, allxy[:, 0].max() + pad)
        ax.set_ylim(allxy[:, 1].min() - pad, allxy[:, 1].max() + pad)
        ax.set_aspect("equal")
        k = idx[j]
        arts = _draw(ax, mech, pts, k, ground)
        ax.set_title(f"{traj.name}  t = {traj.t[k]:.4f} s", fontsize=9)
        return arts

    anim = FuncAnimation(fig, frame, frames=len(idx), blit=False)
    import os
    import tempfile

    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(os.path.abspath(path)), suffix=".gif")
    os.close(fd)
    try:
        anim.save(tmp, writer=PillowWriter(fps=fps))
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o666 & ~mask)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
        plt.close(fig)
    return len(idx)
