"""The benchmark's four charts, from the results dict alone."""

import numpy as np

from ..io import save_figure
from ..plots import _plt

__all__ = ["speed_accuracy", "stability", "work_precision", "derivation"]


def _floor_err(e):
    return max(e, 1e-17)


def speed_accuracy(results, path):
    """Chart 1: relative error (log) against time per state (log), one marker per evaluator."""
    plt = _plt()
    mechs = results["mechanisms"]
    fig, axes = plt.subplots(1, len(mechs), figsize=(7 * len(mechs), 6), squeeze=False)
    markers = "osD^v<>ph*XP"
    for ax, (name, m) in zip(axes[0], mechs.items()):
        k = 0
        for label, v in sorted(m["evaluators"].items(), key=lambda kv: kv[1]["time"]["median"]):
            if "error" not in v:
                ax.axvline(v["time"]["median"] * 1e6, color="0.6", ls=":", lw=1)
                ax.annotate("trig floor", (v["time"]["median"] * 1e6, 1e-16), rotation=90, fontsize=7, color="0.4")
                continue
            err = v["error"]["max"]
            y = 1.0 if not np.isfinite(err) else _floor_err(err)
            ax.scatter(v["time"]["median"] * 1e6, y, marker=markers[k % len(markers)], s=55,
                       facecolors="none" if v.get("peer") else f"C{k % 10}", edgecolors=f"C{k % 10}",
                       label=f"{label}" + (" [NaN/inf]" if not np.isfinite(err) else ""))
            k += 1
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("time per state [us] (median)")
        ax.set_ylabel("max relative error vs 50-digit reference")
        ax.set_title(f"{name}: speed against accuracy")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=6.5, loc="upper left", bbox_to_anchor=(0, -0.12), ncol=2)
    fig.tight_layout()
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
    """Chart 4: derivation (+ code generation) time and operation count against size."""
    plt = _plt()
    rows = results["derivation"]
    fig, axes = plt.subplots(1, 2, figsize=(12, 5))
    x = np.arange(len(rows))
    names = [r["mechanism"] for r in rows]
    axes[0].semilogy(x, [r["derive_and_codegen_s"] for r in rows], "o-", label="reducedmech: derive + codegen")
    axes[0].semilogy(x, [r["derive_s"] for r in rows], "s--", label="reducedmech: derive")
    kx = [i for i, r in enumerate(rows) if "kane_s" in r]
    axes[0].semilogy(kx, [rows[i]["kane_s"] for i in kx], "^-", label="sympy.physics.mechanics KanesMethod")
    axes[0].set_ylabel("seconds")
    ax1 = axes[0].twinx()
    ax1.plot(x, [r["peak_bytes"] / 2**20 for r in rows], "k:", lw=1)
    ax1.set_ylabel("peak memory of derive + codegen [MiB] (dotted)")
    axes[1].semilogy(x, [r["ops_accelerations"] for r in rows], "o-", label="generated accelerations (after CSE)")
    if kx:
        axes[1].semilogy(kx, [rows[i].get("kane_ops", np.nan) for i in kx], "^-",
                         label="KanesMethod M + forcing (count_ops)")
    axes[1].set_ylabel("operation count")
    for ax in axes:
        ax.set_xticks(x)
        ax.set_xticklabels(names, rotation=40, ha="right", fontsize=8)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
    axes[0].set_title("derivation cost against mechanism size")
    axes[1].set_title("size of the generated code")
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
