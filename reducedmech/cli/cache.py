"""``reducedmech cache info|clear [--json]``: where the cache of derivations, generated
code and compiled libraries is, what it holds; clearing it."""

from __future__ import annotations

import json

__all__ = ["add_parser", "run"]


def add_parser(subparsers):
    p = subparsers.add_parser("cache", help="the cache of derivations, generated code and compiled libraries: "
                                            "info or clear")
    p.add_argument("action", choices=("info", "clear"), help="info: where and how much; clear: remove every entry")
    p.add_argument("--json", action="store_true", help="the report as JSON")
    p.set_defaults(run=run)
    return p


def _size(n: int) -> str:
    for unit in ("B", "KiB", "MiB"):
        if n < 1024:
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n:.1f} GiB"


def run(args) -> int:
    from .. import cache

    report = cache.info() if args.action == "info" else cache.clear()
    if args.json:
        print(json.dumps({"action": args.action, **report, "enabled": cache.enabled()}, indent=2))
        return 0
    kinds = report["kinds"]
    what = {"derive": "derivations", "code": "generated code", "lib": "compiled libraries",
            "answer": "replayed answers"}
    if args.action == "clear":
        total = sum(v["entries"] for v in kinds.values())
        parts = ", ".join(f"{v['entries']} {what[k]} ({_size(v['bytes'])})" for k, v in kinds.items())
        print(f"cleared {report['root']}: {parts}" + ("" if total else " (it was empty)"))
        return 0
    lines = [f"cache: {report['root']}" + ("" if cache.enabled() else " (derivations and code off: "
                                                                          "REDUCEDMECH_NO_CACHE is set)")]
    lines += [f"  {what[k]:<20} {v['entries']:6d} entries  {_size(v['bytes']):>10}" for k, v in kinds.items()]
    lines.append("  (set REDUCEDMECH_CACHE to move it; 'reducedmech cache clear' empties it)")
    print("\n".join(lines))
    return 0
