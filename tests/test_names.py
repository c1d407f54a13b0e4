"""The name table: identifiers are safe, injective and deterministic."""

import keyword
import re

import pytest

from reducedmech.names import RESERVED, IdentifierTable, NameSpace, is_identifier, mangle


@pytest.mark.parametrize("name", ["a\n", "ａ", "1a", "", "a-b", "a b", None, 3])
def test_not_identifiers(name):
    assert not is_identifier(name)


@pytest.mark.parametrize("name, expected", [
    ("L", "L"), ("double", "double_"), ("x", "x_"), ("t1", "t1_"), ("np", "np_"), ("class", "class_"),
    ("__x", "x_"), ("__y", "y"), ("a__b", "a_b"), ("_", "v_"), ("lambda", "lambda_"), ("__debug__", "debug_"),
])
def test_mangle(name, expected):
    assert mangle(name) == expected


def test_mangle_prefix_terminates_and_is_free():
    assert mangle("M_crank_crank", prefixes=("M_",)) == "v_M_crank_crank"
    assert mangle("HUGE_VAL", prefixes=("HUGE_",)) == "v_HUGE_VAL"


def test_table_is_injective_and_keeps_order():
    names = ["x", "x_", "x_2", "double", "double_", "t0", "t0_", "a__b", "a_b", "M_q", "v_M_q"]
    table = IdentifierTable(prefixes=("M_",))
    idents = [table.add(object(), n) for n in names]
    assert len(set(idents)) == len(idents)
    for ident in idents:
        assert is_identifier(ident) and ident not in RESERVED and not keyword.iskeyword(ident)
        assert "__" not in ident and not ident.startswith("_") and not ident.startswith("M_")
    again = IdentifierTable(prefixes=("M_",))
    assert [again.add(object(), n) for n in names] == idents


def test_namespace_suffixes_taken_names():
    ns = NameSpace()
    ns.claim("K_a_b")
    assert ns.allocate("K_a_b") == "K_a_b_2"
    assert ns.allocate("K_a_b") == "K_a_b_3"
    assert ns.allocate("mu", key="k") == ns.allocate("other", key="k")


def test_every_name_of_the_generated_code_is_reserved():
    """A spec name can never equal an argument, an output field or a module constant of
    the generated code (a parameter called ``gamma`` would shadow the augmented kernel's
    output of that name): every one of them, read from the interfaces of the committed
    modules and from the NumPy modules' constants, is in the reserved set."""
    import json
    from pathlib import Path

    from reducedmech.names import RESERVED

    root = Path(__file__).resolve().parents[1] / "generated"
    seen = set()
    for path in sorted(root.glob("*/*.json")):
        iface = json.loads(path.read_text(encoding="utf-8"))
        for f in iface["functions"].values():
            seen |= {a["name"] for a in f["args"]} | {o["name"] for o in f["outputs"]}
        for fields in iface["structs"].values():
            seen |= {f["name"] for f in fields}
        module = path.with_suffix(".py").read_text(encoding="utf-8")
        seen |= set(re.findall(r"^(\w+) = ", module, flags=re.M))
        defs = set(re.findall(r"^def (\w+)\(", module, flags=re.M))
        fns = set(iface["functions"])
        assert all(d.startswith("_rt_") or d in fns or (d[0] == "_" and d[1:-2] in fns and d.endswith("_1"))
                   for d in defs), defs
        assert all(d.startswith("_") or d in RESERVED or d in fns for d in defs)
    assert len(seen) > 40
    assert sorted(seen - RESERVED) == []
