"""Valid specs that once broke: each builds through the command line, its C compiles
under the strict flags, and the reduced route agrees with the classical one."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import reducedmech

VALID = Path(__file__).parent / "data" / "valid"
STRICT = ["-Wall", "-Wextra", "-Werror", "-pedantic", "-c"]


@pytest.mark.parametrize("spec", sorted(VALID.glob("*.toml")), ids=lambda p: p.stem)
def test_valid_spec_builds_and_agrees(spec, tmp_path):
    out = tmp_path / "gen"
    res = subprocess.run([sys.executable, "-m", "reducedmech.cli", "generate", str(spec), "--target", "all",
                          "--out", str(out)], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    c = next(p for p in out.glob("*.c") if not p.name.endswith("_ext.c"))
    for cmd in (["gcc", "-std=c99", *STRICT], ["g++", "-x", "c++", "-std=c++17", *STRICT]):
        comp = subprocess.run([*cmd, str(c), "-o", str(tmp_path / "m.o")], capture_output=True, text=True)
        assert comp.returncode == 0, comp.stderr
    mech = reducedmech.load(spec)
    st = mech.assemble()
    red = mech.derive().evaluate(st).accelerations
    cla = mech.classical(st).accelerations
    for q in red:
        assert abs(red[q] - float(cla[q])) <= 1e-9 * max(1.0, abs(float(cla[q]))), (q, red[q], cla[q])
    assert np.all(np.isfinite(list(red.values())))
    # the CPython extension builds warning-free and gives the same numbers
    from reducedmech.codegen.extension import load_extension

    ext = load_extension(c)
    acc, _ = ext.accelerations(st.coords, st.rates, st.params, *([0.0] if _takes_t(c) else []))
    assert acc == pytest.approx([red[q] for q in red], rel=1e-9)
    assert ext.DRIVERS == tuple(d.name for d in mech.model.drivers)


def _takes_t(c_path):
    import json

    return json.loads(c_path.with_suffix(".json").read_text(encoding="utf-8"))["time_dependent"]
