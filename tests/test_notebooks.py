"""The notebooks in notebooks/: each runs top to bottom from a clean kernel without an
error, its stored outputs are not stale, and 01_paper_example prints the values of the
table of consistent values in docs/method.md section 12.

Stale outputs: for every code cell (except those with the metadata ``skip_compare``), the
stored text outputs (stdout and ``text/plain``) must match a fresh run's: the same text
once every number is masked, and every number equal to the fresh one within one unit in
the last digit printed in the stored output; no output kind (text, image, LaTeX) may be
missing. Refresh them with ``python notebooks/refresh.py``.

Needs ``nbclient`` (with ``nbformat``) and ``ipykernel``; skipped only without nbclient.
"""

import re
import shutil
import time
from decimal import Decimal
from pathlib import Path

import pytest

nbclient = pytest.importorskip("nbclient")
import nbformat  # noqa: E402  (installed with nbclient)

NB_DIR = Path(__file__).resolve().parent.parent / "notebooks"
NOTEBOOKS = sorted(p.name for p in NB_DIR.glob("[0-9][0-9]_*.ipynb"))
TIMEOUT = 300  # s per cell, as notebooks/refresh.py
KERNEL = "python3"

# A number as printed: not glued to a name (eps1, J1A, x[0] gives 0) nor to a version (1.14.0).
NUMBER = re.compile(r"(?<![\w.])[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?(?!\w)(?!\.\d)")

# docs/method.md section 12, the table of consistent values:
# eps1..eps4 [rad/s^2], F_B, X_E, Y_E [N], to the table's 15 significant digits.
PAPER_EXAMPLE = {
    "consistent: omega1 = 40, omega4 = 60": {
        "eps1": "-353.312302839117", "eps2": "285.714285714286", "eps3": "6935.01577287066",
        "eps4": "14.2857142857143", "F_B": "760.883280757098", "X_E": "972.870662460568",
        "Y_E": "-742.857142857143"},
    "consistent: omega1 = 40, omega4 = 40": {
        "eps1": "403.785488958991", "eps2": "285.714285714286", "eps3": "3502.83911671924",
        "eps4": "14.2857142857143", "F_B": "558.990536277603", "X_E": "316.719242902208",
        "Y_E": "-742.857142857143"},
    "paper's mix": {  # eq. (58) with omega4 = 40, the rest with omega4 = 60
        "eps1": "1236.59305993691", "eps2": "285.714285714286", "eps3": "6127.44479495268",
        "eps4": "14.2857142857143", "F_B": "336.908517350158", "X_E": "1194.95268138801",
        "Y_E": "-742.857142857143"},
}

_RUNS = {}


def executed(name, tmp_path_factory):
    """The notebook executed from a clean kernel, on a copy (cached for the session);
    its working directory is the notebooks folder, as for the stored run."""
    if name not in _RUNS:
        work = tmp_path_factory.mktemp(name.removesuffix(".ipynb"))
        copy = work / name
        shutil.copy(NB_DIR / name, copy)
        nb = nbformat.read(copy, as_version=4)
        client = nbclient.NotebookClient(nb, timeout=TIMEOUT, kernel_name=KERNEL, record_timing=False,
                                         coalesce_streams=True, resources={"metadata": {"path": str(NB_DIR)}})
        t0 = time.perf_counter()
        try:
            client.execute()
        except nbclient.exceptions.CellExecutionError as exc:
            _RUNS[name] = exc
        else:
            _RUNS[name] = nb
        nbformat.write(nb, copy)
        print(f"{name}: executed in {time.perf_counter() - t0:.1f} s")
    run = _RUNS[name]
    if isinstance(run, Exception):
        pytest.fail(f"{name} does not run from a clean kernel:\n{run}", pytrace=False)
    return run


def _skip(cell):
    return bool(cell.metadata.get("skip_compare")) or "skip_compare" in cell.metadata.get("tags", [])


def _text(cell):
    """The cell's compared text: stdout and text/plain, in order."""
    parts = []
    for out in cell.get("outputs", []):
        if out.output_type == "stream" and out.name == "stdout":
            parts.append(out.text)
        elif out.output_type in ("execute_result", "display_data") and "text/plain" in out.data:
            parts.append(out.data["text/plain"] + "\n")
    return "".join(parts)


def _kinds(cell):
    """What the cell shows besides its text: the mime types of its rich outputs."""
    kinds = []
    for out in cell.get("outputs", []):
        if out.output_type in ("execute_result", "display_data"):
            kinds.append(tuple(sorted(out.data)))
        elif out.output_type == "error":
            kinds.append(("error", out.ename))
        elif out.output_type == "stream" and out.name == "stdout":
            kinds.append(("stdout",))
    return sorted(set(kinds))


def _ulp(token):
    """One unit in the last printed digit of a number token, as a Decimal."""
    mant, _, exp = token.lower().partition("e")
    decimals = len(mant.split(".", 1)[1]) if "." in mant else 0
    return Decimal(1).scaleb(int(exp or 0) - decimals)


def _masked(text):
    return " ".join(NUMBER.sub("#", text).split())


def _sig_digits(token):
    mant = token.lower().partition("e")[0].lstrip("+-").replace(".", "")
    return len(mant.lstrip("0"))


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_runs_from_a_clean_kernel(name, tmp_path_factory):
    nb = executed(name, tmp_path_factory)
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]
    assert not errors, f"{name}: {errors[0].ename}: {errors[0].evalue}"


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_stored_outputs_are_not_stale(name, tmp_path_factory):
    stored = nbformat.read(NB_DIR / name, as_version=4)
    fresh = executed(name, tmp_path_factory)
    hint = "stale outputs: refresh them with `python notebooks/refresh.py " + name.removesuffix(".ipynb") + "`"
    s_cells = [c for c in stored.cells if c.cell_type == "code"]
    f_cells = [c for c in fresh.cells if c.cell_type == "code"]
    assert len(s_cells) == len(f_cells)
    for k, (s, f) in enumerate(zip(s_cells, f_cells)):
        where = f"{name}, code cell {k + 1} ({s.source.splitlines()[0] if s.source else ''!r})"
        assert s.source == f.source
        assert not any(o.output_type == "error" for o in s.get("outputs", [])), f"{where}: stored error; {hint}"
        assert s.get("execution_count") is not None or not f.get("outputs"), f"{where}: never executed; {hint}"
        if _skip(s):
            continue
        assert _kinds(s) == _kinds(f), f"{where}: outputs differ in kind {_kinds(s)} vs {_kinds(f)}; {hint}"
        s_text, f_text = _text(s), _text(f)
        assert _masked(s_text) == _masked(f_text), f"{where}: text differs:\n{s_text}\n--- fresh ---\n{f_text}\n{hint}"
        s_num, f_num = NUMBER.findall(s_text), NUMBER.findall(f_text)
        assert len(s_num) == len(f_num), f"{where}: {len(s_num)} numbers stored, {len(f_num)} printed; {hint}"
        for a, b in zip(s_num, f_num):
            assert abs(Decimal(a) - Decimal(b)) <= _ulp(a), f"{where}: stored {a}, fresh {b}; {hint}"


def _paper_values(nb):
    cells = [c for c in nb.cells if c.cell_type == "code" and "paper-values" in c.metadata.get("tags", [])]
    assert len(cells) == 1, "01_paper_example needs exactly one cell tagged paper-values"
    sections, current = {}, None
    for line in _text(cells[0]).splitlines():
        m = re.fullmatch(r"== (.*) ==", line.strip())
        if m:
            current = sections.setdefault(m.group(1), {})
            continue
        m = re.fullmatch(r"(\w+) = (\S+)", line.strip())
        if m and current is not None:
            current[m.group(1)] = m.group(2)
    return sections


@pytest.mark.parametrize("which", ["stored", "fresh"])
def test_paper_example_prints_the_values_of_paper_example_md(which, tmp_path_factory):
    name = "01_paper_example.ipynb"
    nb = nbformat.read(NB_DIR / name, as_version=4) if which == "stored" else executed(name, tmp_path_factory)
    sections = _paper_values(nb)
    for title, expected in PAPER_EXAMPLE.items():
        found = [v for t, v in sections.items() if t.startswith(title)]
        assert len(found) == 1, f"no section '== {title} ... ==' in the paper-values output ({list(sections)})"
        printed = found[0]
        for key, value in expected.items():
            assert key in printed, f"{title}: {key} not printed"
            token = printed[key]
            assert _sig_digits(token) >= 15, f"{title}: {key} = {token} has fewer than 15 significant digits"
            assert abs(Decimal(token) - Decimal(value)) <= _ulp(value), \
                f"{title}: {key} = {token}, docs/method.md: {value}"
