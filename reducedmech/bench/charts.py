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


def stability(results, path):
    """Chart 2: error against the distance from a singular pose, cond on a second axis;
    and eq. (53)'s error against the coupling ratio."""
    plt = _plt()
    st = results["stability"]
    cases = [k for k in st if k != "eq53"]
    fig, axes = plt.subplots(1, len(cases) + 1, figsize=(4.6 * (len(cases) + 1), 4.8))
    for ax, case in zip(axes, cases):
        rows = st[case]
        d = np.array([r["delta"] for r in rows])
        labels = sorted({k for r in rows for k in r["errors"]})
        for label in labels:
            e = np.array([np.nan if r["errors"].get(label) is None else r["errors"][label] for r in rows], float)
            line, = ax.loglog(d, np.maximum(e, 1e-17), "o-", ms=3.5, lw=1, label=label)
            rep = np.isnan(e)
            if rep.any():
                ax.scatter(d[rep], np.full(rep.sum(), 3.0), marker="x", color=line.get_color())
        ax.axhline(3.0, color="0.7", lw=0.5)
        ax.invert_xaxis()
        ax.set_xlabel("distance from the dead centre [rad]")
        ax.set_ylabel("relative error (x at top: reported)")
        ax.set_title(case, fontsize=9)
        ax.grid(alpha=0.3, which="both")
        ax2 = ax.twinx()
        ax2.loglog(d, [r["cond"] for r in rows], "k--", lw=0.8, label="cond(Phi_d)")
        ax2.set_ylabel("condition number (dashed)")
        if case == cases[0]:
            ax.legend(fontsize=6, loc="lower left")
    ax = axes[-1]
    pts = np.array(st["eq53"])
    ax.loglog(np.maximum(pts[:, 0], 1e-17), np.maximum(pts[:, 1], 1e-17), ".", ms=4)
    ax.set_xlabel("coupling ratio |M_qr| / sqrt(M_qq M_rr)")
    ax.set_ylabel("relative error of eq. (53) alone")
    ax.set_title("five-bar, massive members: eq. (53) vs exact", fontsize=9)
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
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
