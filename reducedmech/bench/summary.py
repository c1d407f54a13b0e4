"""The benchmark's summary: the figures of one run set against the project's targets,
as text for the terminal and the README."""

__all__ = ["targets", "summary"]


def _t(results, mech, label):
    return results["mechanisms"][mech]["evaluators"].get(label, {}).get("time", {}).get("median")


def targets(results):
    """Every target of the benchmark against this run's figures (same-run ratios)."""
    r = results
    fb = "paper_fivebar"
    floor = _t(r, fb, "trig floor (sin, cos of every coordinate), C")
    rows = []

    def add(what, value, target, ok, unit=""):
        rows.append({"target": what, "value": value, "goal": target, "met": bool(ok) if value is not None else None,
                     "unit": unit})

    single = _t(r, fb, "C, called from C, one state")
    batch = _t(r, fb, "C, called from C, batch")
    fwd = _t(r, fb, "C from the drivers (position analysis + accelerations), from C")
    if floor:
        add("C, paper five-bar, one state / trig floor", single / floor, "<= 2", single / floor <= 2, "x")
        add("C, paper five-bar, batched / trig floor", batch / floor, "<= 1.5", batch / floor <= 1.5, "x")
        add("C from the drivers alone / trig floor", fwd / floor, "<= 4", fwd / floor <= 4, "x")
    cbatch = _t(r, fb, "C via cffi, batch call")
    evs = r["mechanisms"][fb]["evaluators"]
    for label, prefix, goal in (("sympy.physics.mechanics", "sympy_mechanics", 100), ("Pinocchio", "pinocchio", 20),
                                ("MuJoCo", "mujoco", 10)):
        cands = [(v["time"]["median"], k) for k, v in evs.items() if v.get("peer") and k.startswith(prefix)
                 and "single" not in k and "(lu" not in k]
        if cands and cbatch:
            t, k = min(cands)
            add(f"C (cffi batch) faster than {k}", t / cbatch, f">= {goal}", t / cbatch >= goal, "x")
        else:
            add(f"C faster than {label}", None, f">= {goal}", None, "x")
    cerr = evs.get("C via cffi, batch call", {}).get("error", {}).get("max")
    add("C exact (max relative error vs 50 digits), paper five-bar", cerr, "<= 1e-13",
        cerr is not None and cerr <= 1e-13)
    big = [k for k in evs if k.startswith(("NumPy module, batch of 1e+05", "NumPy module, batch of 1e+04"))]
    if big:
        t = evs[big[0]]["time"]["median"]
        add(f"{big[0]} per state", t * 1e6, "<= 1 us", t <= 1e-6, "us")
    worst = max((v.get("error", {}).get("max", 0) for m in r["mechanisms"].values() for k, v in m["evaluators"].items()
                 if not v.get("peer") and k.startswith(("C", "NumPy"))), default=None)
    add("generated code, max relative error away from singular poses (cond < 1e4)", worst, "<= 1e-13",
        worst is not None and worst <= 1e-13)
    der = r.get("derivation", [])
    ok_all = [d for d in der if "kane_s" in d]
    if ok_all:
        add("derivation + codegen faster than KanesMethod on every mechanism",
            min(d["kane_s"] / d["derive_and_codegen_s"] for d in ok_all), "> 1 (a gap growing with size)",
            all(d["derive_and_codegen_s"] < d["kane_s"] for d in ok_all), "x")
    pf = next((d for d in der if d["mechanism"] == "paper_fivebar"), None)
    if pf:
        add("paper five-bar derivation + codegen", pf["derive_and_codegen_s"], "< 1 s", pf["derive_and_codegen_s"] < 1,
            "s")
    return rows


def _fmt(v, unit=""):
    if v is None:
        return "-"
    if unit == "us":
        return f"{v:.3g} us"
    if unit == "x":
        return f"{v:.3f}x" if v < 10 else f"{v:.3g}x"
    return f"{v:.3g}{(' ' + unit) if unit else ''}"


def summary(results):
    r = results
    lines = ["# Benchmark: speed against accuracy", "",
             f"Run {r['date']} on {r['machine'].get('cpu', r['machine']['processor'])} "
             f"({r['machine']['cores']} cores), "
             f"{'quick smoke run' if r['quick'] else 'full run'}, {r['seconds']:.0f} s. "
             f"Versions: " + ", ".join(f"{k} {v}" for k, v in r["versions"].items() if v) + ".",
             "", "Times are per state: the median of repeated timings after a warm-up (min in brackets). Errors are "
             "the normwise relative error of the driver accelerations against a 50-digit absolute-coordinate "
             "solve (reducedmech.reference.absolute), max and median over the states.", ""]
    for name, m in r["mechanisms"].items():
        lines += [f"## {name} ({m['states']} states, {m['reference_states']} against the reference)", "",
                  "| evaluator | time per state | max error | median error |", "|---|---|---|---|"]
        for label, v in sorted(m["evaluators"].items(), key=lambda kv: kv[1]["time"]["median"]):
            t = v["time"]
            e = v.get("error", {})
            lines.append(f"| {label} | {t['median'] * 1e6:.3g} us ({t['min'] * 1e6:.3g}) | "
                         f"{_fmt(e.get('max'))} | {_fmt(e.get('median'))} |")
        if m.get("peer_notes"):
            lines += ["", "What the peers needed:"]
            lines += [f"- {k}: {v}" for k, v in m["peer_notes"].items()]
        lines.append("")
    lines += ["## Targets", "", "| target | this run | goal | met |", "|---|---|---|---|"]
    for t in r["targets"]:
        met = {True: "yes", False: "**no**", None: "n/a"}[t["met"]]
        lines.append(f"| {t['target']} | {_fmt(t['value'], t['unit'])} | {t['goal']} | {met} |")
    lines += ["", "## Derivation cost", "",
              "| mechanism | bodies | loops | DOF | derive + codegen | ops (accelerations) | peak memory "
              "| KanesMethod |", "|---|---|---|---|---|---|---|---|"]
    for d in r["derivation"]:
        kane = f"{d['kane_s']:.2f} s" if "kane_s" in d else ("failed" if "kane_error" in d else "-")
        lines.append(f"| {d['mechanism']} | {d['bodies']} | {d['loops']} | {d['dof']} | "
                     f"{d['derive_and_codegen_s']:.2f} s | "
                     f"{d['ops_accelerations']} | {d['peak_bytes'] / 2**20:.1f} MiB | {kane} |")
    wp = r["work_precision"]
    lines += ["", "## Law of motion (work-precision, paper five-bar with springs, 1 s)", "",
              f"Reference: {wp['reference']} (its right-hand side within {wp['reference_rhs_error']:.1e} of the "
              "50-digit solve).", "", "| route | CPU time | final-state error |", "|---|---|---|"]
    for label, pts in wp["routes"].items():
        for p in pts:
            lines.append(f"| {label} ({', '.join(f'{k}={v:g}' for k, v in p.items() if k in ('dt', 'rtol'))}) | "
                         f"{p['cpu']:.3g} s | {p['error']:.2e} |")
    lines.append("")
    return "\n".join(lines)
