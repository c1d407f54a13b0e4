"""Long generated C functions split into parts, so that the C compiler's work stays
linear in the code.

``gcc -O2`` spends time superlinear in the length of one straight-line function (its
alias walks, dead-store elimination and register allocation see every statement), and a
kernel of a chain of ``N`` loops is ``O(N)`` statements long. A function of more than
:data:`SPLIT_STATEMENTS` statements and outputs is written as consecutive parts of at
most :data:`PART_STATEMENTS` statements each, static functions that the compiler may not
inline: a part reads the function's inputs, the values earlier parts left in the work
struct (one named ``double`` per value, on the caller's stack) and leaves there what
later parts or the outputs read. The statements are the same in the same order, so the
results are the same numbers. The function writes its outputs after the last part;
a failed check anywhere leaves NaN in every output (once, at ``fail:``), and an output
field of many zero entries is zeroed by a loop before its other entries are written.
Shorter functions are written as before.
"""

__all__ = ["SPLIT_STATEMENTS", "PART_STATEMENTS", "ZERO_LOOP", "split_function"]

#: A function of more statements and outputs than this is split.
SPLIT_STATEMENTS = 400
#: Statements per part (a check does not count).
PART_STATEMENTS = 200
#: In a split function, an array field with at least this many zero entries is zeroed by a loop.
ZERO_LOOP = 16

_ZERO = ("0", "0.0", "-0.0")


def _chunks(statements):
    parts, current, count = [], [], 0
    for st in statements:
        if st["kind"] != "check" and count == PART_STATEMENTS:
            parts.append(current)
            current, count = [], 0
        current.append(st)
        if st["kind"] != "check":
            count += 1
    if current:
        parts.append(current)
    return parts


def split_function(prefix, name, statements, fields, unpack, inputs, scalars, struct, reads):
    """The parts of one generated function, or None when it is short enough.

    ``fields`` are the render data of its output fields (``codes``, ``lvalues``),
    ``reads`` the identifiers each output reads, ``unpack`` its inputs by group.
    """
    n_out = sum(f["size"] for f in fields)
    if len(statements) + n_out <= SPLIT_STATEMENTS:
        return None
    inputs_of = {it["name"]: (g, it["index"]) for g, items in unpack.items() for it in items}
    chunks = _chunks(statements)
    defined_in = {}
    for k, chunk in enumerate(chunks):
        for st in chunk:
            if st["kind"] != "check":
                defined_in[st["name"]] = k
    out_reads = sorted({r for rs in reads for r in rs})
    later = [set() for _ in chunks]  # names read after each part
    seen = set(r for r in out_reads if r in defined_in)
    for k in range(len(chunks) - 1, -1, -1):
        later[k] = set(seen)
        for st in chunks[k]:
            seen.update(u for u in st["uses"] if u in defined_in)
    groups = [g for g in inputs] + list(scalars)
    work, parts = [], []
    for k, chunk in enumerate(chunks):
        mine = [st["name"] for st in chunk if st["kind"] != "check"]
        reads_k = sorted({u for st in chunk for u in st["uses"]})
        imports = [u for u in reads_k if u in defined_in and defined_in[u] < k]
        exports = [n for n in mine if n in later[k]]
        work += exports
        used_inputs = [u for u in reads_k if u in inputs_of and u not in defined_in]
        used_groups = {inputs_of[u][0] for u in used_inputs} | ({"t"} if "t" in reads_k else set())
        parts.append({
            "name": f"{prefix}_{name}_part{k + 1}",
            "statements": chunk,
            "unpack": [{"name": u, "group": inputs_of[u][0], "index": inputs_of[u][1]} for u in used_inputs],
            "imports": imports, "exports": exports,
            "unused": [g for g in groups if g not in used_groups] + ([] if imports or exports else ["w"]),
            "checks": any(st["kind"] == "check" for st in chunk),
        })
    out_fields = []
    for f in fields:
        zeros = [c in _ZERO for c in f["codes"]]
        loop = struct is None and f["size"] > 1 and sum(zeros) >= ZERO_LOOP
        out_fields.append({"name": f["name"], "size": f["size"], "zero_loop": loop,
                           "stores": [(lv, c) for lv, c, z in zip(f["lvalues"], f["codes"], zeros)
                                      if not (loop and z)]})
    final_inputs = [u for u in out_reads if u in inputs_of and u not in defined_in]
    return {
        "work_type": f"{prefix}_{name}_work",
        "work": work,
        "params": [{"group": g, "decl": "double t" if g == "t" else f"const double *{g}"} for g in groups],
        "parts": parts,
        "checks": any(p["checks"] for p in parts),
        "unpack": [{"name": u, "group": inputs_of[u][0], "index": inputs_of[u][1]} for u in final_inputs],
        "imports": [u for u in out_reads if u in defined_in],
        "fields": out_fields,
    }
