"""Packaging: the tests run against the installed package (in CI, REDUCEDMECH_REQUIRE_INSTALLED=1,
a non-editable wheel install, which must still find its templates and data); the version
is written once; the main job needs only the runtime dependencies; the package stands on
its own (nothing in it reaches into tests/ or a source checkout)."""

import ast
import os
import re
import subprocess
import sys
import tomllib
from importlib import metadata, resources
from pathlib import Path

import pytest

import reducedmech

ROOT = Path(__file__).resolve().parent.parent
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
PACKAGE = Path(reducedmech.__file__).resolve().parent
#: The runtime dependencies of the main job; everything else is an extra.
RUNTIME = {"sympy", "numpy", "jinja2", "tomli-w"}
#: Modules of the extras that the main job must not import.
OPTIONAL_MODULES = ("scipy", "matplotlib", "cffi", "PIL")


def _name(requirement):
    return re.split(r"[<>=!~;\[ ]", requirement, maxsplit=1)[0].strip().lower()


@pytest.mark.skipif(os.environ.get("REDUCEDMECH_REQUIRE_INSTALLED") != "1", reason="set in CI (.ci/run) only")
def test_tests_use_the_installed_wheel():
    assert PACKAGE != ROOT / "reducedmech"
    assert "site-packages" in PACKAGE.parts


def test_templates_are_package_data():
    base = resources.files("reducedmech.templates")
    for name in ("numpy/MECHANISM.py.jinja", "c/MECHANISM.h.jinja", "c/MECHANISM.c.jinja",
                 "numpy/_reducedmech_runtime.py", "c/_reducedmech_runtime.h", "fmu/fmi2.c.jinja",
                 "fmu/fmi3.c.jinja", "fmu/model_common.c.jinja", "fmu/fmi2/fmi2Functions.h",
                 "fmu/fmi2/LICENSE.txt", "fmu/fmi3/fmi3Functions.h", "fmu/fmi3/LICENSE.txt"):
        assert base.joinpath(*name.split("/")).is_file()


def test_benchmark_data_is_package_data():
    from reducedmech.bench.run import BENCH_SPECS, bench_spec

    for name in BENCH_SPECS:
        path = bench_spec(name)
        assert path.is_file() and path.is_relative_to(PACKAGE), path
    assert resources.files("reducedmech.reference").joinpath("absolute.py").is_file()


def test_version_is_written_only_in_pyproject():
    assert reducedmech.__version__ == metadata.version("reducedmech") == PYPROJECT["project"]["version"]
    stamped = [str(p.relative_to(ROOT)) for p in (ROOT / "reducedmech").rglob("*.py")
               if re.search(r"__version__\s*=\s*['\"]\d+\.\d", p.read_text(encoding="utf-8"))]
    assert stamped == []


def test_every_subpackage_is_in_the_wheel():
    listed = set(PYPROJECT["tool"]["setuptools"]["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "reducedmech").rglob("__init__.py")
             if "__pycache__" not in p.parts}
    assert found, "no packages found: the check would be vacuous"
    assert found - listed == set(), "add these to [tool.setuptools] packages in pyproject.toml"
    assert PYPROJECT["tool"]["setuptools"]["package-dir"]["reducedmech.templates"] == "templates"


def test_dependencies_and_extras():
    project = PYPROJECT["project"]
    assert {_name(r) for r in project["dependencies"]} == RUNTIME
    extras = {k: set(v) for k, v in project["optional-dependencies"].items()}
    assert extras["all"] == extras["sim"] | extras["plot"] | extras["c"]
    assert extras["all"] <= extras["test"] and extras["all"] <= extras["bench"]
    assert extras["sweep"] <= extras["test"]  # CI runs the Dask sweep tests
    assert {"pytest", "mpmath", "hypothesis", "nbclient", "nbformat", "ipykernel", "ruff", "mypy"} <= {
        _name(r) for r in extras["test"]}
    assert all(_name(r) != "reducedmech" for v in extras.values() for r in v)  # no self-reference


def test_extras_match_the_messages_that_name_them():
    """reducedmech.extras names an extra in its one-line message when a module is missing;
    those extras must be the ones pyproject.toml defines, with the same packages."""
    from reducedmech.extras import EXTRAS

    extras = PYPROJECT["project"]["optional-dependencies"]
    for extra, dists in EXTRAS.items():
        assert extra in extras, f"reducedmech.extras names [{extra}], which pyproject.toml does not define"
        assert {d.lower() for d in dists} == {_name(r) for r in extras[extra]}, extra


def test_main_job_needs_no_extra(tmp_path):
    """``reducedmech`` (the demo) in a fresh interpreter, from another folder: it works and
    imports no module of an extra (they are installed here, so an import would show)."""
    script = f"""
import sys
from reducedmech.cli import main
code = main(["--out", "demo"])
print("LOADED", sorted({{m.split(".")[0] for m in sys.modules}} & set({OPTIONAL_MODULES!r})))
sys.exit(code)
"""
    res = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-3000:]
    assert "LOADED []" in res.stdout, res.stdout[-500:]
    assert "-353.3123028391" in res.stdout  # the paper's crank acceleration (docs/method.md section 12)
    assert {"paper_fivebar.c", "paper_fivebar.h", "paper_fivebar.py"} <= {p.name for p in (tmp_path / "demo").iterdir()}


def _docstrings(tree):
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
                out.add(id(first.value))
    return out


def test_package_does_not_reach_into_the_checkout():
    """No module imports the test suite or builds a path into tests/ (an installed copy
    has neither)."""
    offenders = []
    files = list((ROOT / "reducedmech").rglob("*.py"))
    assert files
    for path in files:
        tree = ast.parse(path.read_text(encoding="utf-8"))
        docs = _docstrings(tree)
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                mods = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                mods = [node.module or ""]
            else:
                mods = []
            offenders += [f"{path.relative_to(ROOT)}:{node.lineno} imports {m}" for m in mods
                          if m.split(".")[0] in ("tests", "conftest", "reference")]
            if (isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docs
                    and (node.value == "tests" or node.value.startswith("tests/"))):
                offenders.append(f"{path.relative_to(ROOT)}:{node.lineno} uses the path {node.value!r}")
    assert offenders == []


def test_benchmark_starts_from_any_folder(tmp_path):
    res = subprocess.run([sys.executable, "-m", "reducedmech.bench", "--help"], cwd=tmp_path, capture_output=True,
                         text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert "--quick" in res.stdout


def test_citations_of_the_method_name_existing_sections():
    """Every "docs/method.md section N" (or "sections N-M") in the repository names a
    numbered section of docs/method.md."""
    text = (ROOT / "docs/method.md").read_text(encoding="utf-8")
    sections = {int(n) for n in re.findall(r"^## (\d+)\. ", text, flags=re.M)}
    assert sections == set(range(1, max(sections) + 1)), "docs/method.md: sections must be numbered 1..N"
    cite = re.compile(r"docs/method\.md`?,?\s*\(?(?:sections?\s+)?(\d+)(?:\s*-\s*(\d+))?")
    bad, count = [], 0
    files = [ROOT / "README.md"]
    for folder, pattern in (("reducedmech", "*.py"), ("reducedmech", "*.md"), ("tests", "*.py"), ("docs", "*.md"),
                            ("notebooks", "*.ipynb"), ("notebooks", "*.md"), ("templates", "*.jinja")):
        files += (ROOT / folder).rglob(pattern)
    for path in files:
        for m in cite.finditer(path.read_text(encoding="utf-8")):
            count += 1
            first, last = int(m.group(1)), int(m.group(2) or m.group(1))
            if not {first, last} <= sections or last < first:
                bad.append(f"{path.relative_to(ROOT)}: {m.group(0)!r}")
    assert count > 0, "no citations found: the check would be vacuous"
    assert bad == []


def test_typed_marker_ships():
    assert resources.files("reducedmech").joinpath("py.typed").is_file()


def _import_graph():
    """Module -> modules of the package it imports at module level (not inside functions)."""
    import ast

    src = ROOT / "reducedmech"
    mods = {}
    for f in src.rglob("*.py"):
        parts = f.relative_to(ROOT).with_suffix("").parts
        mods[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = f
    graph = {}
    for m, f in mods.items():
        pkg = m if f.name == "__init__.py" else m.rsplit(".", 1)[0]
        out = set()
        for node in ast.parse(f.read_text(encoding="utf-8")).body:
            if isinstance(node, ast.ImportFrom):
                base = pkg.split(".")[:len(pkg.split(".")) - node.level + 1] if node.level else []
                target = ".".join(base + ([node.module] if node.module else []))
                for a in node.names:
                    hit = f"{target}.{a.name}" if f"{target}.{a.name}" in mods else target
                    if hit in mods and hit != m:
                        out.add(hit)
            elif isinstance(node, ast.Import):
                out |= {a.name for a in node.names if a.name in mods}
        graph[m] = out
    return graph, mods


def test_modules_are_small_and_import_no_circle():
    graph, mods = _import_graph()
    assert len(graph) > 40, "the package's modules were not found: the check would be vacuous"
    long = {m: n for m, f in mods.items() if (n := len(f.read_text(encoding="utf-8").splitlines())) > 600}
    assert long == {}, "split these modules (at most 600 lines each)"
    state, circle = {}, []

    def visit(m, path):
        state[m] = "open"
        for n in sorted(graph[m]):
            if state.get(n) == "open" and not m.startswith(n + "."):  # a package importing its own child is no circle
                circle.append(path[path.index(n):] + [n] if n in path else [m, n])
            elif n not in state:
                visit(n, path + [n])
        state[m] = "done"

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])
    assert circle == []
