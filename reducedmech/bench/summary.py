"""The benchmark's summary: the figures of one run set against the project's targets,
as text for the terminal and the README.

Every ratio is anchored on one figure: the generated C called from C, one state per call
(:func:`reducedmech.bench.charness.time_c`), the steadiest of the run. Routes called from
Python (cffi, the CPython extension, the NumPy module) are compared with the peers'
Python bindings in a table of their own.
"""

__all__ = ["targets", "summary", "ANCHOR", "COMMANDS"]

ANCHOR = "C, called from C, one state"
EXT_TUPLES = "C via the CPython extension, one state per call (tuples in and out)"
EXT_ARRAYS = "C via the CPython extension, one state per call (arrays in, into arrays)"
NUMPY_ONE = "NumPy module, one state per call"

#: How to reproduce each figure (run from any folder, in an environment with the bench extra).
COMMANDS = {
    "all": "python -m reducedmech.bench --out DIR",
    "quick": "python -m reducedmech.bench --quick --out DIR",
    "c": "python -c \"from reducedmech.bench.charness import time_c; help(time_c)\"  (called by the run on the "
         "generated C of each mechanism)",
    "native": "python -c \"from reducedmech.bench.peers import native, _common; s = _common.random_states(2000); "
              "print(native.time_pinocchio_cpp(s)['time'], native.time_mujoco_c(s)['time'])\"",
    "derivation": "python -m reducedmech.bench.derivation ROUTE SPEC  (ROUTE reducedmech, reducedmech-numpy or "
                  "kane; SPEC e.g. paper_fivebar, watt_sixbar, stacked:6)",
}


def _ev(results, mech, label):
    return results["mechanisms"].get(mech, {}).get("evaluators", {}).get(label, {})


def _t(results, mech, label):
    return _ev(results, mech, label).get("time", {}).get("median")


def _peer_rows(evs, prefix, binding):
    return [(v["time"]["median"], k) for k, v in evs.items() if v.get("peer") and k.startswith(prefix)
            and "time" in v and v.get("binding") == binding and "(lu" not in k and "single" not in k]


def targets(results):
    """Every target of the benchmark against this run's figures (same-run ratios, all
    anchored on the C called from C, one state)."""
    r = results
    fb = "paper_fivebar"
    evs = r["mechanisms"][fb]["evaluators"]
    floor = _t(r, fb, "trig floor (sin, cos of every coordinate), C")
    anchor = _t(r, fb, ANCHOR)
    rows = []

    def add(what, value, target, ok, unit="", note=""):
        rows.append({"target": what, "value": value, "goal": target, "met": bool(ok) if value is not None else None,
                     "unit": unit, "note": note})

    batch = _t(r, fb, "C, called from C, batch")
    fwd = _t(r, fb, "C from the drivers (position analysis + accelerations), from C")
    cold = _t(r, fb, "C from the drivers, cold guess (position analysis + accelerations), from C")
    if floor and anchor:
        add("C, paper five-bar, one state / trig floor", anchor / floor, "<= 2", anchor / floor <= 2, "x")
        add("C, paper five-bar, batched / trig floor", batch / floor, "<= 1.5", batch / floor <= 1.5, "x")
        add("C from the drivers, warm guess / trig floor", fwd / floor, "<= 4", fwd / floor <= 4, "x")
        if cold:
            add("C from the drivers, cold guess / trig floor, paper five-bar", cold / floor, "<= 3", cold / floor <= 3,
                "x")
    fb_floor = _t(r, "fourbar", "trig floor (sin, cos of every coordinate), C")
    fb_cold = _t(r, "fourbar", "C from the drivers, cold guess (position analysis + accelerations), from C")
    if fb_floor and fb_cold:
        add("C from the drivers, cold guess / trig floor, four-bar", fb_cold / fb_floor, "<= 3",
            fb_cold / fb_floor <= 3, "x")
    for label, goal in ((EXT_TUPLES, 0.5), (EXT_ARRAYS, 1.0), (NUMPY_ONE, 4.0)):
        t = _t(r, fb, label)
        if t is not None:
            add(f"{label}, paper five-bar", t * 1e6, f"<= {goal:g} us", t * 1e6 <= goal, "us")
    ext = _t(r, fb, EXT_TUPLES)
    pin = [t for t, _ in _peer_rows(evs, "pinocchio", "python")]
    if ext and pin:
        add("Pinocchio's Python binding / C via the CPython extension (one state per call)", min(pin) / ext, ">= 5",
            min(pin) / ext >= 5, "x", "both called from a Python loop")
    cli = r.get("cli") or {}
    if "solve" in cli:
        add("reducedmech solve paper_fivebar, warm cache (wall, fresh process)", cli["solve"]["warm_replayed_s"],
            "< 0.5 s", cli["solve"]["warm_replayed_s"] < 0.5, "s", "the same command line: its answer replayed")
    sims = [d for d in cli.get("simulate", []) if "warm_beyond_integration_s" in d]
    if sims:
        worst = max(sims, key=lambda d: d["warm_beyond_integration_s"])
        add("reducedmech simulate --no-plots --no-gif, warm, beyond the integration (wall, worst bundled example)",
            worst["warm_beyond_integration_s"], "< 1 s", worst["warm_beyond_integration_s"] < 1, "s",
            worst["example"])
    for label, prefix, goal in (("sympy.physics.mechanics", "sympy_mechanics", 100), ("Pinocchio", "pinocchio", 20),
                                ("MuJoCo", "mujoco", 10)):
        cands = _peer_rows(evs, prefix, "native")
        note = "from C/C++, like the anchor"
        if not cands:
            cands = _peer_rows(evs, prefix, "python")
            note = "its fastest route is from Python (no native route): the gap includes the binding"
        skipped = [v["skipped"] for k, v in evs.items() if k.startswith(prefix) and "skipped" in v]
        if skipped and not _peer_rows(evs, prefix, "native"):
            note += f"; native route skipped: {skipped[0]}"
        if cands and anchor:
            t, k = min(cands)
            add(f"{k} / C called from C (one state)", t / anchor, f">= {goal}", t / anchor >= goal, "x", note)
        else:
            add(f"{label} / C called from C (one state)", None, f">= {goal}", None, "x",
                skipped[0] if skipped else "not installed")
    cerr = evs.get(ANCHOR, {}).get("error", {}).get("max")
    add("C exact (max relative error vs 50 digits), paper five-bar", cerr, "<= 1e-13",
        cerr is not None and cerr <= 1e-13)
    big = [k for k in evs if k.startswith(("NumPy module, batch of 1e+05", "NumPy module, batch of 1e+04"))]
    if big:
        t = evs[big[0]]["time"]["median"]
        add(f"{big[0]} per state", t * 1e6, "<= 1 us", t <= 1e-6, "us")
    errs = [v["error"]["max"] for m in r["mechanisms"].values() for k, v in m["evaluators"].items()
            if not v.get("peer") and k.startswith(("C", "NumPy")) and "cold" not in k
            and (v.get("error") or {}).get("max") is not None]
    worst = max(errs, default=None)
    add("generated code, max relative error away from singular poses (cond < 1e4; cold-guess forward apart)",
        worst, "<= 1e-13", worst is not None and worst <= 1e-13)
    der = [d for d in r.get("derivation", []) if "derive_numpy_s" in d and ("kane_s" in d or "kane_error" in d)]
    if der:
        fin = [d for d in der if "kane_s" in d]
        ratio = min((d["kane_s"] / d["derive_numpy_s"] for d in fin), default=None)
        add("derivation + NumPy code faster than KanesMethod + count_ops + lambdify (CPU, fresh processes), "
            "every mechanism", ratio, "> 1", all("kane_error" in d or d["derive_numpy_s"] < d["kane_s"]
                                                   for d in der), "x",
            "like with like (NumPy functions from both); smallest KanesMethod / reducedmech ratio")
    der = [d for d in r.get("derivation", []) if "derive_and_codegen_s" in d and ("kane_s" in d or "kane_error" in d)]
    if der:
        fin = [d for d in der if "kane_s" in d]
        ratio = min((d["kane_s"] / d["derive_and_codegen_s"] for d in fin), default=None)
        add("derivation + all code (NumPy, C, extension) faster than KanesMethod + count_ops + lambdify "
            "(CPU, fresh processes), every mechanism", ratio, "> 1",
            all("kane_error" in d or d["derive_and_codegen_s"] < d["kane_s"] for d in der), "x",
            "smallest KanesMethod / reducedmech ratio over the mechanisms where Kane finished")
    pf = next((d for d in r.get("derivation", []) if d["mechanism"] == "paper_fivebar"), None)
    if pf and "derive_and_codegen_s" in pf:
        add("paper five-bar derivation + codegen (CPU, fresh process)", pf["derive_and_codegen_s"], "< 1 s",
            pf["derive_and_codegen_s"] < 1, "s")
    return rows


def _fmt(v, unit=""):
    if v is None:
        return "-"
    if unit == "us":
        return f"{v:.3g} us"
    if unit == "x":
        return f"{v:.3f}x" if v < 10 else f"{v:.3g}x"
    return f"{v:.3g}{(' ' + unit) if unit else ''}"


def _err_cells(v):
    e = v.get("error")
    if not e:
        return "-", "-"
    extra = f"; {e['nonfinite']} non-finite" if e.get("nonfinite") else ""
    if v.get("failed"):
        extra += f"; {v['failed']} failed (status)"
    return f"{_fmt(e.get('max'))} ({e['states']}{extra})", _fmt(e.get("median"))


def _mib(b):
    return "-" if b is None else f"{b / 2**20:.0f} MiB"


def _evaluator_table(m, anchor):
    lines = ["| evaluator | called from | time per state | / anchor | max error (states) | median error |"
             " what it includes |", "|---|---|---|---|---|---|---|"]
    timed = sorted(((k, v) for k, v in m["evaluators"].items() if "time" in v), key=lambda kv: kv[1]["time"]["median"])
    for label, v in timed:
        t = v["time"]
        mx, med = _err_cells(v)
        ratio = f"{t['median'] / anchor:.3g}" if anchor else "-"
        name = f"**{label}**" if v.get("anchor") else label
        lines.append(f"| {name} | {'C/C++' if v.get('binding') == 'native' else 'Python'} | "
                     f"{t['median'] * 1e6:.3g} us ({t['min'] * 1e6:.3g}) | {ratio} | {mx} | {med} | "
                     f"{v.get('includes', '')} |")
    for label, v in m["evaluators"].items():
        if "skipped" in v:
            lines.append(f"| {label} | - | skipped | - | - | - | {v['skipped']} |")
    return lines


def _python_table(m, anchor):
    """Our routes called from Python against the peers' Python bindings, by mode."""
    evs = {k: v for k, v in m["evaluators"].items() if "time" in v and v.get("binding") == "python"}
    one = [k for k in evs if "one state" in k or "single" in k or "loop" in k]
    many = [k for k in evs if k not in one]
    lines = ["| mode | route | time per state | / anchor | / our fastest in this mode |", "|---|---|---|---|---|"]
    for mode, keys in (("one state per call", one), ("all states in one call", many)):
        ours = [evs[k]["time"]["median"] for k in keys if not evs[k].get("peer") and k.startswith(("C via", "NumPy"))]
        best = min(ours, default=None)
        for k in sorted(keys, key=lambda k: evs[k]["time"]["median"]):
            t = evs[k]["time"]["median"]
            who = "peer: " if evs[k].get("peer") else ""
            lines.append(f"| {mode} | {who}{k} | {t * 1e6:.3g} us | {t / anchor:.3g} | "
                         f"{(t / best) if best else float('nan'):.3g} |" if anchor else f"| {mode} | {k} | - | - | - |")
    return lines


def _fixed(r):
    fb = r["mechanisms"].get("paper_fivebar", {}).get("evaluators", {})
    sm = fb.get("sympy_mechanics (adjugate, single)", {}).get("error", {})
    pin = [k for k, v in fb.items() if "C++" in k]
    pin_state = ("timed" if pin and "time" in fb[pin[0]] else f"skipped: {fb[pin[0]]['skipped']}") if pin else "-"
    mj = [k for k, v in fb.items() if k.startswith("mujoco") and "from C" in k]
    mj_state = ("timed" if mj and "time" in fb[mj[0]] else f"skipped: {fb[mj[0]]['skipped']}") if mj else "-"
    return ["## What this benchmark fixes", "",
            f"1. **Ratios anchored on the C called from C** (`{ANCHOR}`, timed by a C harness: "
            f"`reducedmech.bench.charness.time_c`), not on the cffi batch call, which swung between runs. The "
            f"routes called from Python (cffi, the CPython extension, the NumPy module one state) are their own "
            f"rows, compared with the peers' Python bindings (the tables \"called from Python\"). Command: "
            f"`{COMMANDS['all']}`.",
            f"2. **Errors over the states actually evaluated**: every error says over how many states it is taken "
            f"(no NaN padding); `sympy_mechanics (adjugate, single)`: max "
            f"{_fmt(sm.get('max'))} over {sm.get('states', '-')} states. Command: `{COMMANDS['all']}`.",
            f"3. **Pinocchio from C++** (`constraintDynamics` per state, compiled with g++ against the headers and "
            f"library of the `pin` wheel, Eigen from `cmeel-eigen`, the same cut_E model and states as the Python "
            f"route): {pin_state}; **MuJoCo from C** (`mj_forward` per state, the wheel's `mujoco/include` and "
            f"`libmujoco.so`): {mj_state}. Every row says what it includes. Command: `{COMMANDS['native']}`.",
            f"4. **`forward` from a cold guess** (the spec's pose for every state) beside the warm one (1e-3 rad "
            f"off), both in the C harness and both in the tables, with their failures counted. Command: "
            f"`{COMMANDS['all']}`.",
            f"5. **Derivation timed alike**: every route in a fresh subprocess (empty SymPy caches for all), CPU time "
            f"inside the child; KanesMethod includes `count_ops` and `lambdify`, and is set beside our derivation "
            f"with the NumPy code alone (like with like) and with all three targets; a timeout of "
            f"{r.get('derivation_method', {}).get('timeout_s', '-')} s reports \"did not finish\". Command: "
            f"`{COMMANDS['derivation']}`.",
            "6. **Memory**: peak RSS of each fresh derivation process (its own `VmHWM`: on Linux the `ru_maxrss` "
            "that `wait4` reports for a child carries the benchmark process's own peak over fork + exec), imports "
            "included "
            f"(the imports alone: {_mib(r.get('derivation_method', {}).get('baseline_rss_bytes'))}), instead of "
            f"tracemalloc on a warm second run. Command: `{COMMANDS['derivation']}`.",
            "7. This list, the commands, and the headline chart `speed_accuracy.png` redrawn from this run (one "
            "colour per route across panels, units on the axes, the legend outside the data). Command: "
            f"`{COMMANDS['all']}`.", ""]


def _load_text(machine):
    before, after = machine.get("load_before"), machine.get("load_after")
    if before is None or after is None:
        return ""
    return (f", load average {before:.1f} before and {after:.1f} after (a shared machine: where the minimum in "
            f"brackets is well below the median, other work was running)")


def summary(results):
    r = results
    lines = ["# Benchmark: speed against accuracy", "",
             f"Run {r['date']} on {r['machine'].get('cpu', r['machine']['processor'])} "
             f"({r['machine']['cores']} cores), "
             f"{'quick smoke run' if r['quick'] else 'full run'}, {r['seconds']:.0f} s"
             + _load_text(r["machine"]) + ". "
             "Versions: " + ", ".join(f"{k} {v}" for k, v in r["versions"].items() if v) + ".",
             "", "Times are per state: the median of repeated timings after a warm-up (min in brackets). Every "
             f"ratio is to the anchor, **{ANCHOR}** (the generated C timed from C). Errors are the normwise "
             "relative error of the driver accelerations against a 50-digit absolute-coordinate solve "
             "(reducedmech.reference.absolute), max and median over the states compared (their count in "
             "brackets: only states actually evaluated; non-finite results are counted apart).", "",
             f"Reproduce everything: `{COMMANDS['all']}` (about 5 minutes on two cores; `--quick` "
             "for a smoke run).", ""]
    lines += _fixed(r)
    for name, m in r["mechanisms"].items():
        anchor = m["evaluators"].get(ANCHOR, {}).get("time", {}).get("median")
        lines += [f"## {name} ({m['states']} states, {m['reference_states']} against the reference)", ""]
        lines += _evaluator_table(m, anchor)
        lines += ["", f"### {name}: called from Python (ours and the peers' bindings)", ""]
        lines += _python_table(m, anchor)
        if m.get("peer_notes"):
            lines += ["", "What the peers needed:"]
            lines += [f"- {k}: {v}" for k, v in m["peer_notes"].items()]
        lines.append("")
    lines += ["## Targets", "", "| target | this run | goal | met | note |", "|---|---|---|---|---|"]
    for t in r["targets"]:
        met = {True: "yes", False: "**no**", None: "n/a"}[t["met"]]
        lines.append(f"| {t['target']} | {_fmt(t['value'], t['unit'])} | {t['goal']} | {met} | {t.get('note', '')} |")
    meth = r.get("derivation_method", {})
    lines += ["", "## Derivation cost", "", f"Method: {meth.get('method', '-')} "
              f"({_mib(meth.get('baseline_rss_bytes'))}). Command: `{COMMANDS['derivation']}`.",
              "", "| mechanism | bodies | loops | DOF | reducedmech derive + all code (CPU: derive + codegen) "
              "| reducedmech derive + NumPy code (CPU) | ops (accelerations) | peak RSS "
              "| KanesMethod + count_ops + lambdify (CPU: each) | Kane ops (M + forcing) | Kane peak RSS |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
    for d in r["derivation"]:
        if "kane_s" in d:
            ph = d.get("kane_phases", {})
            kane = f"{d['kane_s']:.2f} s ({' + '.join(f'{v:.2f}' for v in ph.values())})"
        else:
            kane = d.get("kane_error", "- (prismatic pairs: not translated)")
        ours = (f"{d['derive_and_codegen_s']:.2f} s ({d['derive_s']:.2f} + {d['codegen_s']:.2f})"
                if "derive_and_codegen_s" in d else d.get("error", "-"))
        npy = f"{d['derive_numpy_s']:.2f} s" if "derive_numpy_s" in d else "-"
        lines.append(f"| {d['mechanism']} | {d['bodies']} | {d['loops']} | {d['dof']} | {ours} | {npy} | "
                     f"{d.get('ops_accelerations') or '-'} | {_mib(d.get('peak_rss_bytes'))} | {kane} | "
                     f"{d.get('kane_ops', '-')} | {_mib(d.get('kane_peak_rss_bytes'))} |")
    wp = r["work_precision"]
    lines += _cli_section(r.get("cli") or {})
    lines += ["", "## Law of motion (work-precision, paper five-bar with springs, 1 s)", "",
              f"Reference: {wp['reference']} (its right-hand side within {wp['reference_rhs_error']:.1e} of the "
              "50-digit solve).", "", "| route | CPU time | final-state error |", "|---|---|---|"]
    for label, pts in wp["routes"].items():
        for p in pts:
            lines.append(f"| {label} ({', '.join(f'{k}={v:g}' for k, v in p.items() if k in ('dt', 'rtol'))}) | "
                         f"{p['cpu']:.3g} s | {p['error']:.2e} |")
    lines.append("")
    return "\n".join(lines)


def _cli_section(cli):
    """The table of :mod:`reducedmech.bench.cli_timing`."""
    if not cli:
        return []
    lines = ["", "## Commands from the shell (fresh processes, wall seconds)", "",
             "Each command line once cold (an empty cache of the run's own), then warm; medians of the warm calls. "
             "Command: `python -m reducedmech.bench.cli_timing`.", ""]
    if "skipped" in cli:
        return lines + [f"skipped: {cli['skipped']}"]
    sv = cli["solve"]
    lines += ["| command | cold | warm | warm, beyond the integration | note |", "|---|---|---|---|---|",
              f"| `{sv['command']}` | {sv['cold_s']:.2f} s | {sv['warm_replayed_s']:.2f} s | - | the same command "
              f"line: the stored answer replayed, no SymPy |",
              f"| `{sv['command']} --set M1=...` (a new value each call) | - | {sv['warm_new_set_s']:.2f} s | - | "
              f"derivation and code from the cache, the instant solved |"]
    for d in cli.get("simulate", []):
        if "skipped" in d:
            lines.append(f"| simulate {d['example']} | - | - | - | skipped: {d['skipped']} |")
            continue
        note = f"integration {d['integration_cpu_s']:.3g} s CPU"
        if d["exit_code"] != 0:
            note += f"; exit code {d['exit_code']}"
        lines.append(f"| `{d['command']}` | {d['cold_s']:.2f} s | {d['warm_s']:.2f} s | "
                     f"{d['warm_beyond_integration_s']:.2f} s | {note} |")
    return lines
