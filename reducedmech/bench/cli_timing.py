"""What a command costs from the shell, cold and warm: ``reducedmech solve`` and
``reducedmech simulate --no-plots --no-gif`` of the bundled examples, each a fresh
process (interpreter start and imports included), in a cache folder of the run's own.

The first call of each command line fills the cache (the derivation, the generated code,
the compiled library, a solve's answer); the calls after it are warm. ``simulate``'s
warm cost beyond the integration is its wall time less the integration's CPU seconds that
it prints. ``solve`` is timed twice warm: the same command line (its stored answer is
replayed, :mod:`reducedmech.cli.replay`) and a new ``--set`` value each call (the
derivation and code come from the cache, the instant is solved).

``python -m reducedmech.bench.cli_timing [--quick]`` prints the figures as JSON.
"""

from __future__ import annotations

import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time

__all__ = ["measure", "main"]

_INTEGRATION = re.compile(r"in ([0-9.eE+-]+) s CPU")


def _wall(cmd: list[str], env: dict[str, str]) -> tuple[float, subprocess.CompletedProcess]:
    t0 = time.perf_counter()
    res = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=900)
    return time.perf_counter() - t0, res


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "reducedmech.cli", *args]


def measure(quick: bool = False, log=print) -> dict:
    """``{"solve": {...}, "simulate": [{...} per example]}`` (seconds)."""
    repeats = 3 if quick else 5
    examples = ("paper_fivebar",) if quick else ("paper_fivebar", "fourbar", "slider_crank", "slider_2dof",
                                                   "geared_fivebar")
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "REDUCEDMECH_CACHE": os.path.join(tmp, "cache")}
        env.pop("REDUCEDMECH_NO_CACHE", None)
        solve = _cli("solve", "paper_fivebar")
        cold, res = _wall(solve, env)
        if res.returncode != 0:
            return {"skipped": res.stderr.strip()[-300:]}
        same = [_wall(solve, env)[0] for _ in range(repeats)]
        fresh = [_wall(_cli("solve", "paper_fivebar", "--set", f"M1={200 + k + 0.5}"), env)[0]
                 for k in range(repeats)]
        log(f"  solve paper_fivebar: cold {cold:.2f} s, warm {statistics.median(same):.2f} s (replayed), "
            f"{statistics.median(fresh):.2f} s (new --set value)")
        out = {"solve": {"command": "reducedmech solve paper_fivebar", "cold_s": cold,
                         "warm_replayed_s": statistics.median(same), "warm_new_set_s": statistics.median(fresh),
                         "repeats": repeats}, "simulate": []}
        for name in examples:
            folder = os.path.join(tmp, f"sim-{name}")
            cmd = _cli("simulate", name, "--t-end", "0.4", "--no-plots", "--no-gif", "--out", folder)
            cold, res = _wall(cmd, env)
            runs = []
            for _ in range(repeats):
                wall, res = _wall(cmd, env)
                found = _INTEGRATION.search(res.stdout)
                if found is None:
                    break
                runs.append((wall, float(found.group(1))))
            if not runs:
                out["simulate"].append({"example": name, "skipped": (res.stderr or res.stdout).strip()[-300:]})
                continue
            wall = statistics.median(w for w, _ in runs)
            integration = statistics.median(i for _, i in runs)
            beyond = statistics.median(w - i for w, i in runs)
            log(f"  simulate {name}: cold {cold:.2f} s, warm {wall:.2f} s, of which integration {integration:.3g} s")
            out["simulate"].append({"example": name, "command": " ".join(["reducedmech", *cmd[3:-2]]),
                                    "cold_s": cold, "warm_s": wall, "integration_cpu_s": integration,
                                    "warm_beyond_integration_s": beyond, "exit_code": res.returncode,
                                    "repeats": len(runs)})
    return out


def main(argv=None) -> int:
    quick = "--quick" in (argv if argv is not None else sys.argv[1:])
    print(json.dumps(measure(quick, log=lambda m: print(m, file=sys.stderr)), indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
