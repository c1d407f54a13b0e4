"""The benchmark's four charts, from the results dict alone."""

import numpy as np

from ..io import save_figure
from ..plots import _plt

__all__ = ["speed_accuracy", "stability", "work_precision", "derivation"]


#: The headline chart's routes (the full list is in summary.md), in legend order:
#: (label in the results, legend text). Ours filled, peers hollow; circles from C/C++,
#: squares from Python; one colour per route in every panel.
HEADLINE = (
    ("C, called from C, one state", "ours: C from C, one state (anchor)"),
    ("C, called from C, batch", "ours: C from C, batch"),
    ("C from the drivers (position analysis + accelerations), from C", "ours: C from C, drivers only, warm guess"),
    ("C from the drivers, cold guess (position analysis + accelerations), from C",
     "ours: C from C, drivers only, cold guess"),
    ("C via cffi, batch call", "ours: C via cffi, batch"),
    ("C via the CPython extension, one state per call (tuples in and out)", "ours: C via the extension, one state"),
    ("NumPy module, batch of 1e3", "ours: NumPy, batch of 1000"),
    ("NumPy module, one state per call", "ours: NumPy, one state"),
    ("reducedmech Equations.evaluate, one state", "ours: Equations.evaluate, one state"),
    ("classical Newton-Euler, one state (assembly + solve)", "ours: classical Newton-Euler, one state"),
    ("pinocchio (cut_E), constraintDynamics from C++", "Pinocchio from C++, one state"),
    ("pinocchio (cut_E, loop)", "Pinocchio from Python, one state"),
    ("mujoco (E-stiff), mj_forward from C", "MuJoCo (stiff) from C, one state"),
    ("mujoco (E-stiff, batch)", "MuJoCo (stiff) from Python, batch"),
    ("mujoco (E-default, batch)", "MuJoCo (default) from Python, batch"),
    ("sympy_mechanics (adjugate, vectorised)", "SymPy KanesMethod, lambdified NumPy batch"),
)
_ERR_DRAW_FLOOR = 1e-17  # exact zeros are drawn here
_COLOURS = ("#1f77b4", "#17becf", "#2ca02c", "#98df8a", "#ff7f0e", "#bcbd22", "#9467bd", "#c5b0d5", "#8c564b",
            "#7f7f7f", "#d62728", "#ff9896", "#e377c2", "#f7b6d2", "#000000", "#aec7e8")


def speed_accuracy(results, path):
    """Chart 1: max relative error (log) against time per state (log), one panel per
    mechanism, the headline routes only, one legend under the panels."""
    from matplotlib.lines import Line2D

    plt = _plt()
    mechs = results["mechanisms"]
    style = {}
    for i, (label, text) in enumerate(HEADLINE):
        peer = label.startswith(("pinocchio", "mujoco", "sympy_mechanics"))
        native = "from C" in label or label.startswith("C, called") or "C++" in label
        style[label] = (text, _COLOURS[i % len(_COLOURS)], "o" if native else "s", not peer)
    fig, axes = plt.subplots(1, len(mechs), figsize=(6.4 * len(mechs), 6.6), squeeze=False, sharey=True)
    used = []
    for ax, (name, m) in zip(axes[0], mechs.items()):
        xs, ys = [], []
        for label, (_text, colour, marker, filled) in style.items():
            v = m["evaluators"].get(label)
            if not v or "time" not in v or (v.get("error") or {}).get("max") is None:
                continue
            x, y = v["time"]["median"] * 1e6, max(v["error"]["max"], _ERR_DRAW_FLOOR)
            anchor = label == HEADLINE[0][0]  # drawn larger, under the others
            ax.scatter(x, y, marker=marker, s=190 if anchor else 70, facecolors=colour if filled else "none",
                       edgecolors="k" if anchor else colour, linewidths=1.8, zorder=2 if anchor else 3)
            xs.append(x)
            ys.append(y)
            if label not in used:
                used.append(label)
        fl = m["evaluators"].get("trig floor (sin, cos of every coordinate), C", {}).get("time")
        if fl:
            ax.axvline(fl["median"] * 1e6, color="0.5", ls=":", lw=1.2, zorder=1)
            ax.text(fl["median"] * 1e6 * 1.08, 0.5, "sin/cos floor", rotation=90, fontsize=8, color="0.35",
                    transform=ax.get_xaxis_transform(), va="center")
            xs.append(fl["median"] * 1e6)
        ax.set_xscale("log")
        ax.set_yscale("log")
        if xs:
            ax.set_xlim(min(xs) / 2.5, max(xs) * 2.5)
        ax.set_ylim(_ERR_DRAW_FLOOR / 3, 3.0)
        ax.set_xlabel("time per state [us] (median; log scale)")
        if ax is axes[0][0]:
            ax.set_ylabel("max relative error of the driver accelerations\n(against a 50-digit reference)")
        ax.set_title(f"{name.replace('_', ' ')}: {m['states']} states", fontsize=11)
        ax.grid(alpha=0.3, which="major")
    handles = [Line2D([], [], ls="none", marker=style[k][2], ms=11 if k == HEADLINE[0][0] else 8,
                      mfc=style[k][1] if style[k][3] else "none", mec="k" if k == HEADLINE[0][0] else style[k][1],
                      mew=1.8, label=style[k][0]) for k in used]
    fig.legend(handles=handles, loc="lower center", ncol=3, fontsize=8.5, frameon=False,
               title="filled: ours, hollow: peers; circle: called from C/C++, square: from Python; lower left is "
                     "better", title_fontsize=9)
    rows = -(-len(handles) // 3)
    fig.tight_layout(rect=(0, 0.036 * rows + 0.05, 1, 1))
    save_figure(fig, path, dpi=110)
    plt.close(fig)


#: How chart 2 draws each route: (legend text, colour, marker, line style, filled), the
#: same in every panel. A route not listed gets the next free colour and marker.
_STABILITY_STYLE = {
    "reducedmech evaluate (switched)": ("reducedmech evaluate (switched)", "C0", "o", "-", True),
    "reducedmech evaluate": ("reducedmech evaluate", "C0", "o", "-", True),  # results of older runs
    "generated C": ("generated C", "C1", "s", "-", False),
    "generated NumPy": ("generated NumPy", "C2", "x", "-", True),
    "classical (numpy.linalg.solve)": ("classical (numpy.linalg.solve)", "C3", "^", "-", True),
    "driver chart alone": ("driver chart alone (no guard)", "0.45", "v", ":", True),
    "sympy_mechanics (adjugate)": ("peer: SymPy KanesMethod (adjugate)", "C4", "P", "--", False),
    "pinocchio (cut_E)": ("peer: Pinocchio (cut_E)", "C5", "D", "--", False),
    "mujoco (E-stiff)": ("peer: MuJoCo (E-stiff)", "C6", "h", "--", False),
}
_CASE_TITLES = {"paper_fivebar": "paper five-bar", "fourbar_rocker_driven": "rocker-driven four-bar"}
_ERR_FLOOR = 1e-17  # exact zeros are drawn here
_MAIN_ROUTES = ("reducedmech evaluate (switched)", "reducedmech evaluate")  # drawn larger, under the others


def _stability_styles(labels):
    extra_colours = iter(["C8", "C9", "k", "olive", "teal", "navy", "C7"])
    extra_markers = iter("<>p*d1234")
    out = {}
    for label in labels:
        if label in _STABILITY_STYLE:
            out[label] = _STABILITY_STYLE[label]
        else:
            out[label] = (label, next(extra_colours, "k"), next(extra_markers, "."), "-.", True)
    return out


def _interp_log(x, xp, fp):
    """``fp`` against ``xp`` (both log10, ``xp`` increasing or decreasing) at ``x``,
    linear in log10 and extrapolated from the end segments."""
    if xp[0] > xp[-1]:
        xp, fp = xp[::-1], fp[::-1]
    lx = np.log10(np.maximum(np.asarray(x, float), 1e-300))
    y = np.interp(lx, xp, fp)
    lo, hi = lx < xp[0], lx > xp[-1]
    y = np.where(lo, fp[0] + (lx - xp[0]) * (fp[1] - fp[0]) / (xp[1] - xp[0]), y)
    return np.where(hi, fp[-1] + (lx - xp[-1]) * (fp[-1] - fp[-2]) / (xp[-1] - xp[-2]), y)


def _case_grid(cases):
    """Rows (mechanisms) and columns (states such as at rest / moving) of the case keys
    ``"mechanism, state"``, in order of appearance."""
    mechs, states = [], []
    for case in cases:
        mech, _, state = case.partition(", ")
        if mech not in mechs:
            mechs.append(mech)
        if state not in states:
            states.append(state)
    return mechs, states


def stability(results, path):
    """Chart 2: error against the distance from a singular pose (a 2 x 2 grid, mechanism x
    at rest / moving), the bound behind status OK, the distances where a route reports
    (status, exception or NaN) as open triangles in a strip at the top, the condition
    number of the loop-closure Jacobian on the top axis; and eq. (53)'s error against the
    coupling ratio in its own panel beside the legend."""
    from matplotlib.lines import Line2D
    from matplotlib.ticker import NullLocator

    from ..tolerances import ACCURACY_BOUND

    plt = _plt()
    st = results["stability"]
    cases = [k for k in st if k != "eq53"]
    mechs, states = _case_grid(cases)
    nrow, ncol = max(len(mechs), 2), max(len(states), 1)
    labels = []
    for case in cases:
        for r in st[case]:
            for k in r["errors"]:
                if k not in labels:
                    labels.append(k)
    order = [k for k in _STABILITY_STYLE if k in labels] + [k for k in labels if k not in _STABILITY_STYLE]
    styles = _stability_styles(order)
    # the "reported" strip: one row per route that reports somewhere, at the same height in every panel
    reporting = [k for k in order if any(r["errors"].get(k) is None for c in cases for r in st[c])]
    strip_lo, strip_step = 1e1, 10 ** 0.75
    strip_y = {k: strip_lo * strip_step ** (i + 0.5) for i, k in enumerate(reporting)}
    y_top = strip_lo * strip_step ** max(len(reporting), 1)

    fig, axes = plt.subplots(nrow, ncol + 1, figsize=(5.2 * ncol + 5.4, 4.9 * nrow), squeeze=False,
                             gridspec_kw={"width_ratios": [1] * ncol + [1.05]})
    fontsize = 11
    for ax in axes[:, :ncol].flat:
        ax.set_visible(False)
    for case in cases:
        mech, _, state = case.partition(", ")
        i, j = mechs.index(mech), states.index(state)
        ax = axes[i, j]
        ax.set_visible(True)
        rows = st[case]
        d = np.array([r["delta"] for r in rows], float)
        for label in order:
            if not any(label in r["errors"] for r in rows):
                continue
            text, colour, marker, ls, filled = styles[label]
            e = np.array([np.nan if r["errors"].get(label) is None else r["errors"][label] for r in rows], float)
            y = np.where(np.isnan(e), np.nan, np.maximum(e, _ERR_FLOOR))
            big = label in _MAIN_ROUTES
            ax.plot(d, y, ls=ls, color=colour, lw=2.2 if big else 1.4, marker=marker, ms=8.5 if big else 6.5,
                    mfc=colour if filled else "none", mec=colour, mew=1.5, zorder=3 if big else 4)
            rep = np.isnan(e)
            if rep.any():
                ax.plot(d[rep], np.full(rep.sum(), strip_y[label]), ls="none", marker="^", ms=7.5, mfc="none",
                        mec=colour, mew=1.5, zorder=5)
        ax.axhspan(strip_lo, y_top, color="0.93", zorder=0)
        ax.axhline(strip_lo, color="0.6", lw=0.8, zorder=1)
        ax.axhline(ACCURACY_BOUND, color="k", lw=1.3, ls=(0, (6, 3)), zorder=2)
        ax.text(0.015, ACCURACY_BOUND * 2.2, f"bound behind status OK ({ACCURACY_BOUND:.0e})",
                transform=ax.get_yaxis_transform(), ha="left", va="bottom", fontsize=fontsize - 1, zorder=6,
                bbox={"boxstyle": "square,pad=0.1", "fc": "white", "ec": "none", "alpha": 0.8})
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlim(d.max() * 3, d.min() / 3)  # inverted: closer to the dead centre to the right
        ax.set_ylim(_ERR_FLOOR / 3, y_top)
        ticks = [1e-16, 1e-13, 1e-10, 1e-7, 1e-4, 1e-1]
        ax.set_yticks(ticks + [np.sqrt(strip_lo * y_top)],
                      [f"$10^{{{round(np.log10(t))}}}$" for t in ticks] + ["reported"])
        ax.yaxis.set_minor_locator(NullLocator())
        ax.set_xticks([10.0 ** k for k in range(-20, 3, 2) if d.min() / 3 <= 10.0 ** k <= d.max() * 3])
        ax.tick_params(labelsize=fontsize - 1)
        ax.grid(alpha=0.3, which="major")
        ax.set_xlabel("distance to the dead centre [rad]", fontsize=fontsize)
        if j == 0:
            ax.set_ylabel("relative error of the driver accelerations", fontsize=fontsize)
        title = _CASE_TITLES.get(mech, mech.replace("_", " "))
        rates = "" if state != "moving" else ", drivers at 7 rad/s"
        ax.set_title(f"{title}, {state}{rates}", fontsize=fontsize + 1, pad=8)
        cd = np.array([r["cond"] for r in rows], float)
        ok = np.isfinite(cd) & (cd > 0)
        if ok.sum() >= 2 and np.all(np.diff(np.log(cd[ok])[np.argsort(d[ok])]) < 0):
            ld, lc = np.log10(d[ok])[np.argsort(d[ok])], np.log10(cd[ok])[np.argsort(d[ok])]
            sec = ax.secondary_xaxis("top", functions=(lambda x, ld=ld, lc=lc: 10 ** _interp_log(x, ld, lc),
                                                       lambda c, ld=ld, lc=lc: 10 ** _interp_log(c, lc, ld)))
            sec.tick_params(labelsize=fontsize - 1, colors="0.35")
            sec.set_xticks([1e2, 1e5, 1e8, 1e11, 1e14])
            sec.set_xlabel("condition number of the loop-closure Jacobian", fontsize=fontsize - 1, color="0.35",
                           labelpad=3)

    # the legend, in its own axes (outside the data)
    lax = axes[0, ncol]
    lax.axis("off")
    handles = []
    for label in order:
        text, colour, marker, ls, filled = styles[label]
        big = label in _MAIN_ROUTES
        handles.append(Line2D([], [], ls=ls, color=colour, lw=2.2 if big else 1.4, marker=marker,
                              ms=8.5 if big else 6.5, mfc=colour if filled else "none", mec=colour, mew=1.5,
                              label=text))
    handles.append(Line2D([], [], ls="none", marker="^", ms=7.5, mfc="none", mec="k", mew=1.5,
                          label="reported (status, exception or NaN), in the route's colour"))
    handles.append(Line2D([], [], color="k", lw=1.3, ls=(0, (6, 3)),
                          label=f"bound behind status OK ({ACCURACY_BOUND:.0e})"))
    leg = lax.legend(handles=handles, loc="upper left", fontsize=fontsize - 0.5, frameon=True, borderaxespad=0,
                     title="route", title_fontsize=fontsize + 0.5, alignment="left", handlelength=2.6)
    leg.get_frame().set_edgecolor("0.7")
    fig.canvas.draw()
    box = leg.get_window_extent().transformed(lax.transAxes.inverted())
    lax.text(0.0, box.y0 - 0.06, f"Errors are normwise, against a 50-digit reference;\n"
                       f"exact zeros are drawn at {_ERR_FLOOR:.0e}. Top strip: the distances\n"
                       "where a route reports instead of answering.\n"
                       "The peers have no status: they always answer.",
             transform=lax.transAxes, ha="left", va="top", fontsize=fontsize - 0.5, color="0.25")
    for i in range(1, nrow - 1):
        axes[i, ncol].axis("off")

    # eq. (53) alone against the coupling ratio
    ax = axes[nrow - 1, ncol]
    pts = np.array(st.get("eq53") or [[np.nan, np.nan]], float).reshape(-1, 2)
    ax.loglog(np.maximum(pts[:, 0], _ERR_FLOOR), np.maximum(pts[:, 1], _ERR_FLOOR), "o", ms=3.5, color="C0",
              alpha=0.6, mec="none")
    ax.set_xlabel("coupling ratio |M_qr| / sqrt(M_qq M_rr)", fontsize=fontsize)
    ax.set_ylabel("relative error of eq. (53) alone", fontsize=fontsize)
    ax.set_title(f"eq. (53) against exact: five-bar with\nmassive members, {len(pts)} random poses",
                 fontsize=fontsize + 1, pad=8)
    ax.tick_params(labelsize=fontsize - 1)
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout(h_pad=2.0, w_pad=1.5)
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def work_precision(results, path):
    """Chart 3: final-state error after 1 s against CPU time, per integration route."""
    plt = _plt()
    wp = results["work_precision"]
    fig, ax = plt.subplots(figsize=(7.5, 5.5))
    for label, pts in wp["routes"].items():
        pts = sorted(pts, key=lambda p: p["cpu"])
        ax.loglog([p["cpu"] for p in pts], [max(p["error"], 1e-17) for p in pts], "o-", ms=4, label=label)
    ax.set_xlabel("CPU time [s]")
    ax.set_ylabel("relative error of the final state (t = 1 s)")
    ax.set_title("law of motion: work-precision (paper five-bar with springs)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def derivation(results, path):
    """Chart 4: derivation CPU time (fresh processes) and peak RSS against mechanism size,
    reducedmech against KanesMethod (+ count_ops + lambdify); a Kane run that did not
    finish is drawn at the timeout with an upward arrow."""
    plt = _plt()
    rows = results["derivation"]
    timeout = results.get("derivation_method", {}).get("timeout_s")
    fig, axes = plt.subplots(1, 3, figsize=(16, 5))
    x = np.arange(len(rows))
    names = [r["mechanism"] for r in rows]
    ours = [r.get("derive_and_codegen_s", np.nan) for r in rows]
    axes[0].semilogy(x, ours, "o-", color="C0", label="reducedmech: derive + all code (NumPy, C, extension)")
    axes[0].semilogy(x, [r.get("derive_numpy_s", np.nan) for r in rows], "s-", color="C2",
                     label="reducedmech: derive + NumPy code")
    axes[0].semilogy(x, [r.get("derive_s", np.nan) for r in rows], "o--", color="C0", mfc="none",
                     label="reducedmech: derive alone")
    kx = [i for i, r in enumerate(rows) if "kane_s" in r]
    axes[0].semilogy(kx, [rows[i]["kane_s"] for i in kx], "^-", color="C3",
                     label="KanesMethod + count_ops + lambdify")
    dnf = [i for i, r in enumerate(rows) if "kane_error" in r and timeout]
    if dnf:
        axes[0].plot(dnf, [timeout] * len(dnf), "^", color="C3", mfc="none", ms=10,
                     label=f"KanesMethod: did not finish in {timeout:g} s")
    axes[0].set_ylabel("CPU time in a fresh process [s]")
    axes[0].set_title("derivation cost (CPU, fresh process each)")
    axes[1].plot(x, [r.get("peak_rss_bytes", np.nan) / 2**20 for r in rows], "o-", color="C0", label="reducedmech")
    axes[1].plot(x, [r.get("kane_peak_rss_bytes", np.nan) / 2**20 for r in rows], "^-", color="C3",
                 label="KanesMethod")
    base = results.get("derivation_method", {}).get("baseline_rss_bytes")
    if base:
        axes[1].axhline(base / 2**20, color="0.5", ls=":", label="the imports alone")
    axes[1].set_ylabel("peak RSS of the process [MiB]")
    axes[1].set_title("peak resident memory of the process (VmHWM, imports included)")
    axes[2].semilogy(x, [r.get("ops_accelerations") or np.nan for r in rows], "o-", color="C0",
                     label="generated accelerations (after CSE)")
    axes[2].semilogy(x, [r.get("kane_ops", np.nan) for r in rows], "^-", color="C3",
                     label="KanesMethod M + forcing (count_ops)")
    axes[2].set_ylabel("operation count")
    axes[2].set_title("size of the equations")
    for ax in axes:
        ax.set_xticks(x)
        ax.set_xticklabels(names, rotation=40, ha="right", fontsize=8)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
