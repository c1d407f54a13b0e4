"""A sweep's results on disk: one file per chunk, the final table.

A chunk is ``OUT/chunks/chunk-NNNNNN.npz`` written atomically (a temporary, then a
rename: :mod:`reducedmech.io`): its columns, the sweep's key (a hash of everything that
fixes the results, :func:`sweep_key`), its index and a SHA-256 digest of its columns. A
chunk is taken as done only when it loads, carries the same key and index, has the
chunk's number of rows and its digest matches; anything else (a file of another sweep,
a truncated or altered one) is computed again.

The final table concatenates the chunks in index order, so that its bytes do not depend
on which process computed which chunk or in which order they finished.
"""

from __future__ import annotations

import hashlib
import json
import math
import zipfile
from pathlib import Path

import numpy as np

from .. import io

__all__ = ["sweep_key", "chunk_path", "write_chunk", "read_chunk", "write_csv", "write_parquet", "TABLE_VERSION"]

#: The layout of a chunk file and of the tables (part of the key: a change recomputes).
TABLE_VERSION = 1


def sweep_key(setup) -> str:
    """A hash of the :class:`~reducedmech.grid.evaluate.SweepSetup`'s description."""
    text = json.dumps({"version": TABLE_VERSION, **setup.describe()}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def chunk_path(out, index: int) -> Path:
    return Path(out) / "chunks" / f"chunk-{index:06d}.npz"


def _digest(columns: dict) -> str:
    h = hashlib.sha256()
    for name in sorted(columns):
        a = np.ascontiguousarray(columns[name])
        h.update(name.encode() + b"\0" + a.dtype.str.encode() + b"\0" + a.tobytes())
    return h.hexdigest()


def write_chunk(out, index: int, key: str, columns: dict) -> Path:
    """Write chunk ``index`` of the sweep ``key`` (atomically)."""
    path = chunk_path(out, index)
    path.parent.mkdir(parents=True, exist_ok=True)
    meta = {"__key__": np.array(key), "__index__": np.array(index), "__digest__": np.array(_digest(columns))}
    return io.write_npz(path, **meta, **{f"c_{k}": np.asarray(v) for k, v in columns.items()})


def read_chunk(out, index: int, key: str, rows: int, names) -> dict | None:
    """Chunk ``index``'s columns if it is a complete chunk of the sweep ``key`` with
    ``rows`` rows and the columns ``names``, else None (missing or not valid)."""
    path = chunk_path(out, index)
    if not path.is_file():
        return None
    try:
        with open(path, "rb") as fh, np.load(fh, allow_pickle=False) as z:
            if str(z["__key__"]) != key or int(z["__index__"]) != index:
                return None
            cols = {k[2:]: z[k] for k in z.files if k.startswith("c_")}
            digest = str(z["__digest__"])
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
        return None
    if sorted(cols) != sorted(names) or any(len(v) != rows for v in cols.values()) or _digest(cols) != digest:
        return None
    return {n: cols[n] for n in names}


def _cell(v) -> str:
    if isinstance(v, str):
        return v
    f = float(v)
    if not math.isfinite(f):
        return "nan" if math.isnan(f) else ("inf" if f > 0 else "-inf")
    return repr(f).removesuffix(".0")  # the shortest digits that read back to the same double


def write_csv(path, columns: dict) -> Path:
    """The table as CSV: a header, one row per design; numbers in the shortest digits
    that read back to the same double (0.05, not 0.050000000000000003)."""
    names = list(columns)
    cols = [c.tolist() for c in columns.values()]
    lines = [",".join(names)] + [",".join(_cell(c[i]) for c in cols) for i in range(len(cols[0]) if cols else 0)]
    return io.write_atomic(path, "\n".join(lines) + "\n")


def write_parquet(path, columns: dict, metadata: dict | None = None) -> Path:
    """The table as Parquet (pyarrow), with ``metadata`` (str -> str) in the schema."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.table({k: pa.array(v) for k, v in columns.items()})
    if metadata:
        table = table.replace_schema_metadata({k.encode(): v.encode() for k, v in metadata.items()})
    with io.atomic_path(path) as tmp:
        pq.write_table(table, tmp)
    return Path(path)
