"""Refresh the stored outputs of the notebooks: execute each one in place, top to bottom,
from a clean kernel.

    python notebooks/refresh.py                      # every notebook in this folder
    python notebooks/refresh.py 01_paper_example     # only the ones named (with or without .ipynb)

Needs ``nbformat nbclient ipykernel`` in the environment that runs it; the kernel is
``python3`` (the ipykernel of that environment), started with this folder as its working
directory, 300 s allowed per cell. Run it after any change to reducedmech that changes a
printed number: ``tests/test_notebooks.py`` fails while a stored output is stale.
"""

import argparse
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
TIMEOUT = 300  # seconds per cell
KERNEL = "python3"


def execute(nb, cwd=HERE):
    """Execute a notebook object from a clean kernel (cwd = ``cwd``); returns it."""
    from nbclient import NotebookClient

    client = NotebookClient(nb, timeout=TIMEOUT, kernel_name=KERNEL, record_timing=False,
                            coalesce_streams=True, resources={"metadata": {"path": str(cwd)}})
    client.execute()
    return nb


def notebooks(selected=()):
    paths = sorted(HERE.glob("[0-9][0-9]_*.ipynb"))
    if selected:
        want = {s.removesuffix(".ipynb") for s in selected}
        paths = [p for p in paths if p.stem in want]
        missing = want - {p.stem for p in paths}
        if missing:
            raise SystemExit(f"no such notebook: {', '.join(sorted(missing))}")
    return paths


def main(argv=None):
    import nbformat

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("names", nargs="*", help="notebooks to refresh (default: all)")
    args = parser.parse_args(argv)
    for path in notebooks(args.names):
        t0 = time.perf_counter()
        nb = nbformat.read(path, as_version=4)
        execute(nb)
        nbformat.write(nb, path)
        print(f"{path.name}: executed in {time.perf_counter() - t0:.1f} s, {path.stat().st_size / 1024:.0f} kB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
