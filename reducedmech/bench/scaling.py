"""How the derivation, the code generation and the C build scale with the chain length.

``python -m reducedmech.bench.chains --scale 8,16,32,64,128 [--no-build]`` (or
``python -m reducedmech.bench.scaling 8,16,32,64,128``) builds the chain of
``N`` four-bar loops (:func:`~reducedmech.bench.chains.stacked_fourbars`) for each ``N``
and reports, per ``N``: the derivation's CPU seconds (``Mechanism.derive``), the C
generation's CPU seconds (the tree's derivation for the augmented kernels included), the
operations per loop of the generated ``accelerations_driver_chart``, the size of the
generated C and the wall and CPU seconds of ``cc -O2`` building it as a shared library
(the flags of :mod:`reducedmech.codegen.cload`). A measurement, not a test.
"""

import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

__all__ = ["measure", "main"]


def _children_cpu():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def measure(n, build=True, cc=None):
    """One chain length: a dict of the figures (see the module's docstring)."""
    from ..codegen.cload import CFLAGS
    from ..codegen.generate import generate_files
    from ..io import write_atomic
    from ..mechanism import Mechanism
    from ..spec import parse_spec
    from .chains import stacked_fourbars

    c0 = time.process_time()
    mech = Mechanism(parse_spec(stacked_fourbars(n), source=f"stacked_fourbars({n})"))
    mech.derive()
    c1 = time.process_time()
    files = generate_files(mech, "c")
    c2 = time.process_time()
    name = mech.model.name
    ops = json.loads(files[f"{name}.json"])["functions"]["accelerations_driver_chart"]["ops"]
    row = {"n": n, "derive_cpu_s": round(c1 - c0, 2), "generate_cpu_s": round(c2 - c1, 2),
           "ops_per_loop": round(ops / n, 1), "c_bytes": len(files[f"{name}.c"])}
    if build:
        with tempfile.TemporaryDirectory() as tmp:
            for fname, text in files.items():
                write_atomic(Path(tmp) / fname, text)
            cmd = [cc or os.environ.get("CC", "cc"), *CFLAGS, "-shared", "-I", tmp, str(Path(tmp) / f"{name}.c"),
                   "-o", str(Path(tmp) / f"{name}.so"), "-lm"]
            u0, w0 = _children_cpu(), time.perf_counter()
            subprocess.run(cmd, check=True, capture_output=True, text=True)
            row["c_build_wall_s"] = round(time.perf_counter() - w0, 2)
            row["c_build_cpu_s"] = round(_children_cpu() - u0, 2)
    return row


def main(argv=None):
    """``[--scale] N,N,... [--no-build]``: one JSON line of figures per ``N``."""
    argv = list(sys.argv[1:] if argv is None else argv)
    build = "--no-build" not in argv
    rest = [a for a in argv if not a.startswith("--")]
    sizes = [int(v) for v in (rest[0] if rest else "8,16,32").split(",")]
    for n in sizes:
        print(json.dumps(measure(n, build=build)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
