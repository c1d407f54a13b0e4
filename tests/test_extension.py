"""The generated CPython extension (NAME_ext.c, stable ABI): it builds warning-free, it
calls the same C functions as the cffi route (so the numbers are the same bits), its
batches equal its one-state calls, it reads tuples, lists and buffers and refuses
anything else with one clear error, and a nonzero status raises its exceptions."""

import array
import shutil
import subprocess
import sysconfig
import threading
from pathlib import Path

import numpy as np
import pytest

from reducedmech.codegen.cload import load_c
from reducedmech.codegen.extension import EXT_CFLAGS, load_extension
from reducedmech.codegen.inmemory import generate_files

from conftest import mechanism, spec_path

GEN = Path(__file__).resolve().parents[1] / "generated"
MODULES = sorted(p.name for p in GEN.iterdir() if (p / f"{p.name}_ext.c").is_file())


@pytest.fixture(scope="module")
def pairs():
    cache = {}

    def get(name):
        if name not in cache:
            c = GEN / name / f"{name}.c"
            cache[name] = (load_extension(c), load_c(c))
        return cache[name]

    return get


def test_every_bundled_module_has_its_extension():
    assert {"paper_fivebar", "paper_fivebar_folded", "slider_2dof", "fourbar", "slider_crank",
            "geared_fivebar"} <= set(MODULES)


@pytest.mark.parametrize("name", MODULES)
def test_extension_compiles_warning_free_as_c99_on_the_stable_abi(name, tmp_path):
    cc = shutil.which("cc") or shutil.which("gcc")
    ext = GEN / name / f"{name}_ext.c"
    res = subprocess.run([cc, *EXT_CFLAGS, "-I", sysconfig.get_paths()["include"], "-I", str(ext.parent), "-c",
                          str(ext), "-o", str(tmp_path / "ext.o")], capture_output=True, text=True)
    assert res.returncode == 0 and res.stderr == "", res.stderr
    assert "#define Py_LIMITED_API 0x030B0000" in ext.read_text(encoding="utf-8")


def _states(name, rng, n=25):
    """Assembled states from the reference solver's pose at the spec's instant, with the
    drivers moved a little and random rates: (x, qd, p) rows."""
    base = name.replace("_folded", "")
    mech = mechanism(base)
    st = mech.assemble()
    s = len(mech.model.drivers)
    out = []
    for _ in range(n):
        drv = np.array(st.coords[:s]) + rng.uniform(-0.05, 0.05, s)
        try:
            pose = mech.assemble(instant=mech.instant(drivers={d.name: float(v) for d, v in
                                                              zip(mech.model.drivers, drv)}))
        except Exception:  # noqa: BLE001 - a drawn pose that does not assemble is skipped
            continue
        out.append((np.array(pose.coords), rng.uniform(-10, 10, s), np.array(pose.params)))
    assert len(out) > n // 2
    return out


@pytest.mark.parametrize("name", MODULES)
def test_extension_equals_the_cffi_route_bit_for_bit(name, pairs, rng):
    ext, cmod = pairs(name)
    folded = name.endswith("_folded")
    for x, qd, p in _states(name, rng):
        args = () if folded else (tuple(p),)
        acc, eps = ext.accelerations(tuple(x), tuple(qd), *args)
        acc_c, eps_c, status = cmod.accelerations(x, qd, None if folded else p)
        assert status == 0
        assert acc == tuple(acc_c) and eps == tuple(eps_c)
        s = len(qd)
        xs, acc2, eps2 = ext.forward(tuple(x[:s]), tuple(qd), tuple(x[s:] + 0.01), *args)
        assert np.allclose(xs, x, atol=1e-12) and np.allclose(acc2, acc, rtol=1e-9, atol=1e-9)
        assert np.allclose(ext.solve_position(x[:s], x[s:] + 0.01, *args), x, atol=1e-12)


@pytest.mark.parametrize("name", ["paper_fivebar", "slider_2dof", "paper_fivebar_folded"])
def test_batches_equal_the_one_state_calls(name, pairs, rng):
    ext, _ = pairs(name)
    folded = name.endswith("_folded")
    rows = _states(name, rng)
    X = np.array([r[0] for r in rows])
    QD = np.array([r[1] for r in rows])
    p = () if folded else (rows[0][2],)
    n, s = X.shape[0], QD.shape[1]
    X[3, 0] = np.nan  # one bad state: a nonzero status, NaN outputs, no exception
    acc = np.empty((n, s))
    eps = np.empty((n, len(ext.BODIES)))
    status = np.empty(n, dtype=np.intc)
    bad = ext.accelerations_batch(X, QD, *p, acc, eps, status)
    assert bad == 1 and status[3] != 0 and np.all(np.isnan(acc[3]))
    for k in range(n):
        if k != 3:
            a, e = ext.accelerations(X[k], QD[k], *p)
            assert status[k] == 0 and tuple(acc[k]) == a and tuple(eps[k]) == e
    xs = np.empty_like(X)
    bad = ext.forward_batch(np.ascontiguousarray(X[:, :s]), QD, np.ascontiguousarray(X[:, s:] + 0.01), *p, xs, acc,
                            eps, status)
    assert bad == 1 and np.allclose(np.delete(xs, 3, 0), np.delete(X, 3, 0), atol=1e-12)


def test_inputs_as_tuples_lists_buffers_and_sequences(pairs):
    ext, _ = pairs("paper_fivebar")
    mech = mechanism("paper_fivebar")
    st = mech.assemble()
    want = ext.accelerations(tuple(st.coords), tuple(st.rates))
    for conv in (list, np.array, lambda v: array.array("d", v), lambda v: memoryview(array.array("d", v)),
                 lambda v: np.array(v)[::-1][::-1].copy(), tuple):
        assert ext.accelerations(conv(st.coords), conv(st.rates)) == want
    assert ext.accelerations(st.coords, st.rates, None) == want  # p None: the spec's defaults
    assert ext.accelerations(st.coords, st.rates, ext.DEFAULTS) == want
    acc, eps = np.empty(2), np.empty(4)
    assert ext.accelerations_into(st.coords, st.rates, None, acc, eps) is None
    assert (tuple(acc), tuple(eps)) == want


@pytest.mark.parametrize("bad,error,needle", [
    (((0.1, 0.2, 0.3), None), ValueError, "x: 3 values, expected 4"),
    ((np.zeros(4, dtype=np.float32), None), TypeError, "x: a buffer of doubles"),
    (("abcd", None), TypeError, ""),
    ((np.zeros((4, 2))[:, 0], None), (TypeError, ValueError, BufferError), ""),
    ((None, None), TypeError, ""),
])
def test_bad_inputs_raise_one_clear_error(bad, error, needle, pairs):
    ext, _ = pairs("paper_fivebar")
    x, _ = bad
    with pytest.raises(error) as info:
        ext.accelerations(x, (1.0, 2.0))
    assert needle in str(info.value)
    with pytest.raises(TypeError, match="takes 2 to 3 arguments"):
        ext.accelerations((0.0,) * 4)
    with pytest.raises(TypeError, match="C ints"):
        ext.accelerations_batch(np.zeros((2, 4)), np.zeros(2), None, np.zeros((2, 2)), np.zeros((2, 4)),
                                np.zeros(2))
    with pytest.raises(ValueError, match="different numbers of rows"):
        ext.accelerations_batch(np.zeros((2, 4)), np.zeros(2), None, np.zeros((3, 2)), np.zeros((2, 4)),
                                np.zeros(2, dtype=np.intc))
    with pytest.raises((BufferError, TypeError)):
        ext.accelerations_into((0.0,) * 4, (0.0, 0.0), None, np.zeros(2).tobytes(), np.zeros(4))


def test_statuses_raise_the_extensions_exceptions(pairs):
    ext, _ = pairs("paper_fivebar")
    assert issubclass(ext.SingularPoseError, ArithmeticError) and issubclass(ext.AssemblyError, ArithmeticError)
    guess = mechanism("paper_fivebar").assemble().coords[2:]
    with pytest.raises(ext.AssemblyError, match="cannot close"):
        ext.forward((0.0, 0.0), (0.0, 0.0), guess)  # drivers the loops cannot reach
    with pytest.raises(ext.SingularPoseError):
        ext.accelerations((float("nan"),) * 4, (1.0, 1.0))
    assert (ext.STATUS_OK, ext.STATUS_SINGULAR, ext.STATUS_ASSEMBLY_FAILED) == (0, 1, 3)


def test_time_dependent_module_takes_t(tmp_path):
    """A spec with loads in time: its extension takes t after p, and it matters."""
    from reducedmech import load

    mech = load(spec_path("fourbar_motor"))
    files = generate_files(mech, "c")
    for fname, text in files.items():
        (tmp_path / fname).write_text(text, encoding="utf-8")
    ext = load_extension(tmp_path / f"{mech.model.name}.c")
    cmod = load_c(tmp_path / f"{mech.model.name}.c")
    assert cmod.time_dependent
    st = mech.assemble()
    a0 = ext.accelerations(st.coords, st.rates, st.params, 0.0)
    a1 = ext.accelerations(st.coords, st.rates, st.params, 0.37)
    assert a0 != a1
    acc_c, _, status = cmod.accelerations(np.array(st.coords), np.array(st.rates), np.array(st.params), 0.37)
    assert status == 0 and a1[0] == tuple(acc_c)


def test_batches_release_the_gil(pairs):
    """Two threads run batches at once and both get the right answers."""
    ext, _ = pairs("paper_fivebar")
    st = mechanism("paper_fivebar").assemble()
    X = np.tile(np.array(st.coords), (20000, 1))
    want = ext.accelerations(st.coords, st.rates)
    out = []

    def work():
        acc, eps, status = np.empty((len(X), 2)), np.empty((len(X), 4)), np.empty(len(X), dtype=np.intc)
        out.append((ext.accelerations_batch(X, np.array(st.rates), None, acc, eps, status), acc))

    threads = [threading.Thread(target=work) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert all(bad == 0 and tuple(acc[-1]) == want[0] for bad, acc in out)
