"""The spec reader: names, exact zero tests, caps, bounded input, and that every valid
spec still reads as before.

Each case edits the bundled four-bar (or slider-crank) as a dict and runs it through
:func:`parse_spec` (or a file through :func:`load_spec`); the expected values come from
the spec's numbers by Python's own arithmetic (math, fractions).
"""

import copy
import json
import math
import os
import tomllib
from pathlib import Path

import pytest
import sympy as sp

from reducedmech.errors import SpecError
from reducedmech.spec import (
    CAPS,
    MAX_DESCRIPTION_LENGTH,
    MAX_NAME_LENGTH,
    MAX_SPEC_BYTES,
    check_mechanism_name,
    load_spec,
    parse_spec,
    parse_value,
)

EXAMPLES = Path(__file__).parent.parent / "reducedmech" / "examples"
FOURBAR = tomllib.loads((EXAMPLES / "fourbar.toml").read_text())
SLIDER = tomllib.loads((EXAMPLES / "slider_crank.toml").read_text())


def fourbar(**top):
    raw = copy.deepcopy(FOURBAR)
    raw.update(top)
    return raw


def renamed(raw, old, new):
    """The spec with every quoted occurrence of ``old`` (a name) replaced by ``new``."""
    text = json.dumps(raw)
    for q in ('"', "."):
        text = text.replace(f'{q}{old}"', f'{q}{new}"').replace(f'"{old}{q}', f'"{new}{q}')
    return json.loads(text)


def refused(raw, where=None):
    with pytest.raises(SpecError) as info:
        parse_spec(raw, source="t.toml")
    if where is not None:
        assert info.value.where == where, info.value.format()
    return info.value


def with_load(raw, load):
    raw = copy.deepcopy(raw)
    raw["loads"] = raw["loads"] + [load]
    return raw


# -- names ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["fourbar\n", "four bar", "4bar", "four-bar", "fourbar\u00e9", "\uff46ourbar", "",
                                  "a" * (MAX_NAME_LENGTH + 1)])
def test_mechanism_name_not_an_identifier(name):
    refused(fourbar(name=name), "name")


@pytest.mark.parametrize("name,why", [
    ("class", "Python keyword"), ("lambda", "Python keyword"), ("None", "Python keyword"),
    ("volatile", "C or C++ keyword"), ("double", "C or C++ keyword"), ("template", "C or C++ keyword"),
    ("os", "shadow the module 'os'"), ("OS", "shadow the module 'os'"), ("math", "shadow"), ("json", "shadow"),
    ("numpy", "shadow"), ("SciPy", "shadow the module 'scipy'"), ("sympy", "shadow"), ("cffi", "shadow"),
    ("mpmath", "shadow"), ("jinja2", "shadow"), ("reducedmech", "shadow"), ("pytest", "shadow"),
    ("matplotlib", "shadow"), ("_fourbar", "start with a letter"), ("four__bar", "'__'"),
])
def test_mechanism_name_that_cannot_be_a_module_or_prefix(name, why):
    err = refused(fourbar(name=name), "name")
    assert why in err.message


@pytest.mark.parametrize("name", ["fourbar", "Fourbar_2", "a" * MAX_NAME_LENGTH, "x", "my_linkage_", "t1"])
def test_mechanism_names_that_are_fine(name):
    assert parse_spec(fourbar(name=name)).name == name
    assert check_mechanism_name(name) == name


@pytest.mark.parametrize("new", ["double", "class", "x", "np", "t1", "int", "__x", "lambda_", "a" * MAX_NAME_LENGTH])
def test_body_names_may_be_keywords_elsewhere(new):
    raw = renamed(fourbar(), "rocker", new)
    model = parse_spec(raw)
    assert new in model.bodies and "rocker" not in model.bodies
    assert model.instant.guess[new] == math.radians(77)


@pytest.mark.parametrize("new", ["double", "x", "np", "t1", "int", "e", "I", "E"])
def test_parameter_names_may_be_keywords_elsewhere(new):
    raw = renamed(fourbar(), "px", new)
    model = parse_spec(raw)
    assert model.defaults[new] == 0.12
    assert model.bodies["coupler"].points["P"][0] == sp.Symbol(new, real=True)


@pytest.mark.parametrize("pname,hint", [("class", "'class' is a Python keyword"), ("None", "None is a Python constant"),
                                        ("True", "True is a Python constant")])
def test_parameter_named_like_a_python_keyword_is_defined_but_not_usable(pname, hint):
    raw = fourbar()
    raw["parameters"] = {**raw["parameters"], pname: 1.0}
    assert parse_spec(raw).defaults[pname] == 1.0
    raw["bodies"]["crank"]["points"]["B"] = [f"a*{pname}", 0]
    err = refused(raw, "bodies.crank.points.B[0]")
    assert hint in err.hint


@pytest.mark.parametrize("pname", ["t", "pi", "sqrt", "atan2", "phi_rocker", "dphi_crank"])
def test_parameter_names_that_are_ambiguous_in_the_expressions(pname):
    raw = fourbar()
    raw["parameters"] = {**raw["parameters"], pname: 1.0}
    refused(raw, f"parameters.{pname}")


@pytest.mark.parametrize("where,edit", [
    ("bodies.coupler.points.P\\n", lambda r: r["bodies"]["coupler"]["points"].update({"P\n": [0, 1]})),
    ("ground.points.D\\n", lambda r: r["ground"]["points"].update({"D\n": [0, 1]})),
    ("parameters.a\\n", lambda r: r["parameters"].update({"a\n": 1})),
    ("joints[0].name", lambda r: r["joints"][0].update({"name": "A\n"})),
    ("bodies.rocker\u00e9", lambda r: r["bodies"].update({"rocker\u00e9": r["bodies"]["rocker"]})),
])
def test_every_name_is_matched_in_full(where, edit):
    raw = fourbar()
    edit(raw)
    err = refused(raw, where)
    assert "\n" not in err.format()


# -- exact zero tests ----------------------------------------------------------------------------------------
def test_float_residue_divisor_is_refused_and_a_true_divisor_accepted():
    raw = fourbar()
    raw["parameters"] = {**raw["parameters"], "r": "0.15 - 0.1"}
    raw["bodies"]["coupler"]["mass"]["m"] = "m2*0.05/(r - 0.05)"
    err = refused(raw, "bodies.coupler.mass.m")
    assert "divides by 'r - 0.05', which is exactly 0" in err.message
    raw["bodies"]["coupler"]["mass"]["m"] = "m2*0.01/(r - 0.04)"
    model = parse_spec(raw)
    # 0.9 * 0.01 / (0.15 - 0.1 - 0.04), in rational arithmetic: 0.9
    assert float(model.bodies["coupler"].mass.subs(model.parameter_values())) == pytest.approx(0.9, rel=1e-14)


def test_parameter_divisions_are_checked_exactly():
    raw = fourbar()
    raw["parameters"] = {**raw["parameters"], "r": "0.3 - 0.1 - 0.2", "q": "1/r"}
    assert 0.3 - 0.1 - 0.2 != 0
    err = refused(raw, "parameters.q")
    assert "divides by 'r'" in err.message


def test_overrides_are_checked_exactly(tmp_path):
    raw = fourbar()
    raw["parameters"] = {**raw["parameters"], "r": 0.06}
    raw["bodies"]["coupler"]["mass"]["m"] = "m2/(r - 0.05)*0.01"
    path = tmp_path / "spec.json"
    path.write_text(json.dumps(raw))
    assert load_spec(path).defaults["r"] == 0.06
    with pytest.raises(SpecError) as info:
        load_spec(path, overrides={"r": 0.05})
    assert info.value.where == "bodies.coupler.mass.m" and "exactly 0" in info.value.message


def slider(axis):
    raw = copy.deepcopy(SLIDER)
    raw["parameters"] = {**raw["parameters"], "u": "0.15 - 0.1"}
    raw["joints"][3]["axis"] = axis
    return raw


@pytest.mark.parametrize("axis", [[0, 0], ["u - 0.05", 0], ["u - 0.05", "r - 0.05"], [0.0, -0.0]])
def test_prismatic_axis_of_zero_length(axis):
    err = refused(slider(axis), "joints[3].axis")
    assert "zero length" in err.message


def test_prismatic_axis_is_normalised():
    model = parse_spec(slider(["3*u", "4*u"]))
    ux, uy = (float(c.subs(model.parameter_values())) for c in model.joints[3].axis)
    assert (ux, uy) == pytest.approx((0.6, 0.8), rel=1e-14)


def test_parallel_axis_exact():
    raw = fourbar()
    # the crank: m1 = 0.35 at [0.02, 0]; J about A exactly m1 * 0.02^2: J_C = 0, accepted
    raw["bodies"]["crank"]["inertia"] = {"J": "0.35*0.02**2", "about": "A"}
    model = parse_spec(raw)
    assert abs(float(model.bodies["crank"].inertia.subs(model.parameter_values()))) < 1e-18
    raw["bodies"]["crank"]["inertia"] = {"J": "0.35*0.02**2 - 1e-9", "about": "A"}
    err = refused(raw, "bodies.crank.inertia.J")
    assert "smaller than m*d^2" in err.message


# -- springs and dampers ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("ends,why", [
    (["coupler.P", "coupler.P"], "both are coupler.P"),
    (["crank.B", "coupler.B"], "pinned together"),
    (["ground.A", "crank.A"], "pinned together"),
])
def test_spring_ends_that_coincide(ends, why):
    err = refused(with_load(fourbar(), {"spring": ends, "k": 100.0}), "loads[3].spring")
    assert why in err.message


@pytest.mark.parametrize("ends", [["ground.D", "coupler.C"], ["ground.A", "coupler.B"], ["crank.A", "rocker.C"]])
def test_spring_ends_that_are_apart(ends):
    # ground.D pins rocker.D, coupler.C pins rocker.C: the rocker keeps them apart
    assert parse_spec(with_load(fourbar(), {"spring": ends, "k": 100.0})).loads[-1].k == 100


def test_spring_ends_at_the_same_coordinates_of_one_body():
    raw = fourbar()
    raw["bodies"]["coupler"]["points"]["Q"] = ["0.06*2", "0.07"]  # px = 0.12, py = 0.07 exactly
    raw = with_load(raw, {"damper": ["coupler.P", "coupler.Q"], "c": 1.0})
    err = refused(raw, "loads[3].damper")
    assert "coupler.P and coupler.Q have the same coordinates" in err.message
    raw["bodies"]["coupler"]["points"]["Q"] = ["0.06*2", "0.0700001"]
    assert len(parse_spec(raw).loads) == 4


@pytest.mark.parametrize("load,where,fragment", [
    ({"spring": ["ground.D", "coupler.P"], "k": -1.0}, "loads[3].k", "stiffness must be non-negative"),
    ({"spring": ["ground.D", "coupler.P"], "k": "0.1 - 0.3 + 0.2 - 1e-30"}, "loads[3].k",
     "stiffness must be non-negative"),
    ({"spring": ["ground.D", "coupler.P"], "k": 1.0, "length": -0.01}, "loads[3].length",
     "free length must be non-negative"),
    ({"damper": ["ground.D", "coupler.P"], "c": -0.5}, "loads[3].c", "damping must be non-negative"),
    ({"spring": ["ground.D", "coupler.P"], "k": 2e12}, "loads[3].k", "beyond the cap"),
])
def test_spring_and_damper_values(load, where, fragment):
    err = refused(with_load(fourbar(), load), where)
    assert fragment in err.message


def test_spring_with_zero_stiffness_and_length_residue_is_fine():
    # 0.3 - 0.1 - 0.2 is -2.8e-17 in floats, exactly 0: not a negative free length
    raw = with_load(fourbar(), {"spring": ["ground.D", "coupler.P"], "k": 0, "length": "0.3 - 0.1 - 0.2"})
    assert len(parse_spec(raw).loads) == 4


# -- loads ---------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("moment,fragment", [
    ("M1*0/0", "divides by '0'"),
    ("M1/t", "and t = 0"),
    ("M1/(M1 - 6)", "divides by 'M1 - 6'"),
    ("sqrt(-M1) + t", "is not a real number"),
    ("1e13 + 0*t", "beyond the cap"),
    ("phi_rocker + tan(pi/2)", "undefined or not real whatever the state"),
    ("dphi_crank*sqrt(-2)", "undefined or not real whatever the state"),
])
def test_load_values_checked(moment, fragment):
    raw = fourbar()
    raw["loads"][0]["moment"] = moment
    err = refused(raw, "loads[0].moment")
    assert fragment in err.message


@pytest.mark.parametrize("moment", ["M1*(1 - dphi_crank/100)", "M1/dphi_crank", "M1*sin(2*pi*t)", "1e13*phi_rocker"])
def test_load_values_of_the_state_pass(moment):
    raw = fourbar()
    raw["loads"][0]["moment"] = moment
    assert parse_spec(raw).loads[0].value is not None


# -- caps ----------------------------------------------------------------------------------------------------------
def at(raw, path, value):
    node = raw
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value
    return raw


CAP_FIELDS = [
    # (kind, path in the dict, field path, value at the cap, beyond it)
    ("mass", ("bodies", "coupler", "mass", "m"), "bodies.coupler.mass.m", 1e12, 1.0001e12),
    ("inertia", ("bodies", "rocker", "inertia", "J"), "bodies.rocker.inertia.J", 1e12, 1.0001e12),
    ("length", ("ground", "points", "D"), "ground.points.D[0]", [1e6, 0], [1.0001e6, 0]),
    ("length", ("bodies", "coupler", "mass", "at"), "bodies.coupler.mass.at[1]", [0, -1e6], [0, -1.0001e6]),
    ("rate", ("instant", "rates", "crank"), "instant.rates.crank", -1e8, -1.0001e8),
    ("angle", ("instant", "angles", "crank"), "instant.angles.crank", math.degrees(1e6) * (1 - 1e-12),
     math.degrees(1e6) * 1.0001),
    ("angle", ("instant", "guess", "rocker"), "instant.guess.rocker", -math.degrees(1e6) * (1 - 1e-12),
     -math.degrees(1e6) * 1.0001),
    ("load", ("loads", 2, "force"), "loads[2].force[0]", [1e12, 0], [1.0001e12, 0]),
    ("gravity", ("loads", 1, "gravity"), "loads[1].gravity[1]", [0, -1e6], [0, -1.0001e6]),
]


@pytest.mark.parametrize("kind,path,where,ok,bad", CAP_FIELDS, ids=[f"{c[0]}-{c[2]}" for c in CAP_FIELDS])
def test_caps(kind, path, where, ok, bad):
    assert kind in CAPS
    parse_spec(at(fourbar(), path, ok))
    err = refused(at(fourbar(), path, bad), where)
    assert "beyond the cap" in err.message and "docs/spec.md" in err.hint


def test_caps_follow_the_parameters():
    raw = fourbar()
    raw["parameters"]["d"] = 2e6
    err = refused(raw, "ground.points.D[0]")
    assert "2e+06 m is beyond the cap of 1e+06 m" in err.message


def test_slider_caps():
    raw = copy.deepcopy(SLIDER)
    raw["instant"]["guess"]["guide"] = 2e6
    refused(raw, "instant.guess.guide")
    raw = copy.deepcopy(SLIDER)
    raw["joints"][3]["axis"] = [2e6, 0]
    refused(raw, "joints[3].axis[0]")
    raw = copy.deepcopy(SLIDER)
    raw["joints"][3]["angle"] = 1e9  # degrees
    refused(raw, "joints[3].angle")


def test_mass_and_inertia_signs():
    err = refused(at(fourbar(), ("bodies", "coupler", "mass", "m"), -0.0), "bodies.coupler.mass.m")
    assert err.message == "mass must be positive and finite, got 0"
    # -2.8e-17 in floats, exactly 0
    assert refused(at(fourbar(), ("bodies", "coupler", "mass", "m"), "0.3 - 0.1 - 0.2"),
                   "bodies.coupler.mass.m").message == "mass must be positive and finite, got 0"
    assert parse_spec(at(fourbar(), ("bodies", "rocker", "inertia", "J"), 0)).bodies["rocker"].inertia == 0


# -- description, types, nesting -----------------------------------------------------------------------------------
@pytest.mark.parametrize("value", [{"a": 1}, 42, ["x"], True, None])
def test_description_must_be_a_string(value):
    refused(fourbar(description=value), "description")


def test_description_any_characters_up_to_the_limit():
    text = "line one\nline two \x00 \u00e9\u4e2d \"quoted\" */ {{ }} \\" + "x" * (MAX_DESCRIPTION_LENGTH - 40)
    text = text[:MAX_DESCRIPTION_LENGTH]
    assert parse_spec(fourbar(description=text)).description == text
    refused(fourbar(description=text + "x"), "description")


@pytest.mark.parametrize("path,value,where", [
    (("drivers", "list"), [{"body": "crank"}], "drivers.list[0]"),
    (("drivers", "list"), [["crank"]], "drivers.list[0]"),
    (("drivers", "list"), [1], "drivers.list[0]"),
    (("loads", 0, "on"), ["crank"], "loads[0].on"),
    (("loads", 0, "reacts"), {"b": 1}, "loads[0].reacts"),
    (("bodies", "crank", "inertia", "about"), ["A"], "bodies.crank.inertia.about"),
    (("bodies", "crank", "mass", "m"), True, "bodies.crank.mass.m"),
    (("bodies", "crank", "mass", "m"), "", "bodies.crank.mass.m"),
    (("bodies", "crank", "mass", "m"), {}, "bodies.crank.mass.m"),
    (("bodies", "crank", "points", "B"), [1, 2, 3], "bodies.crank.points.B"),
    (("instant", "rates", "crank"), "1e400", "instant.rates.crank"),
    (("joints", 0, "name"), 5, "joints[0].name"),
])
def test_wrong_types_are_one_error(path, value, where):
    refused(at(fourbar(), path, value), where)


@pytest.mark.parametrize("path,where,fragment", [
    (("bodies", "rocker", "points"), "bodies.rocker.points", "a body needs at least one point"),
    (("bodies", "rocker", "mass"), "bodies.rocker.mass.m", "required field is missing"),
    (("bodies", "rocker", "inertia"), "bodies.rocker.inertia.J", "required field is missing"),
    (("bodies",), "bodies", "at least one moving body"),
    (("drivers",), "drivers.list", "the list of driver names"),
    (("instant",), "instant.angles.crank", "the driver's value"),
    (("loads", 0), "loads[0]", "a load needs exactly one of"),
    (("joints", 0), "joints[0]", "a joint needs exactly one of"),
])
def test_empty_tables(path, where, fragment):
    assert fragment in refused(at(fourbar(), path, {}), where).message


def test_empty_lists():
    assert "the list of driver names" in refused(at(fourbar(), ("drivers", "list"), []), "drivers.list").message
    assert "a list of [[joints]]" in refused(at(fourbar(), ("joints",), []), "joints").message
    assert len(parse_spec(at(fourbar(), ("loads",), [])).loads) == 0


def test_nesting_is_bounded_without_recursion():
    deep = 1.0
    for _ in range(100_000):
        deep = [deep]
    raw = fourbar()
    raw["parameters"] = {**raw["parameters"], "X": deep}
    err = refused(raw)
    assert "nested more than 20 levels deep" in err.message


# -- files ----------------------------------------------------------------------------------------------------------
def test_symlink_to_a_spec_is_read(tmp_path):
    link = tmp_path / "link.toml"
    link.symlink_to(EXAMPLES / "fourbar.toml")
    assert load_spec(link).name == "fourbar"


def test_size_limit_is_inclusive(tmp_path):
    text = (EXAMPLES / "fourbar.toml").read_text()
    spec = tmp_path / "padded.toml"
    spec.write_bytes((text + "#" * (MAX_SPEC_BYTES - len(text.encode()))).encode())
    assert spec.stat().st_size == MAX_SPEC_BYTES
    assert load_spec(spec).name == "fourbar"
    with spec.open("ab") as f:
        f.write(b"#")
    with pytest.raises(SpecError, match="at most 1000000"):
        load_spec(spec)


def test_missing_and_unreadable(tmp_path):
    with pytest.raises(SpecError, match="No such file"):
        load_spec(tmp_path / "none.toml")
    spec = tmp_path / "locked.toml"
    spec.write_text((EXAMPLES / "fourbar.toml").read_text())
    spec.chmod(0)
    try:
        if os.access(spec, os.R_OK):  # running as root: permissions do not apply
            pytest.skip("permissions are not enforced for this user")
        with pytest.raises(SpecError, match="cannot read the spec"):
            load_spec(spec)
    finally:
        spec.chmod(0o600)


@pytest.mark.parametrize("text,where", [
    ("x = 1e309", "x"),
    ("x = -1e309", "x"),
    ("x = 1e-400", "x"),
    ("[a]\nx = [1.5, 1e999]", "a.x[1]"),
])
def test_toml_numbers_a_float_cannot_hold(tmp_path, text, where):
    spec = tmp_path / "n.toml"
    spec.write_text(text)
    with pytest.raises(SpecError) as info:
        load_spec(spec)
    assert info.value.where == where and "for a float" in info.value.message


def test_toml_inf_and_nan_are_values_not_overflow(tmp_path):
    raw = tomllib.loads((EXAMPLES / "fourbar.toml").read_text().replace("m1 = 0.35", "m1 = inf"))
    err = refused(raw, "parameters.m1")
    assert "inf is not a finite number" in err.message


def test_every_valid_spec_still_reads():
    specs = sorted(EXAMPLES.glob("*.toml")) + sorted((Path(__file__).parent / "data" / "specs").glob("*.toml"))
    assert len(specs) >= 8
    for spec in specs:
        model = load_spec(spec)
        assert model.name == tomllib.loads(spec.read_text())["name"]


# -- parse_value: a --set value read by the spec's number rules --------------------------------------------------------
@pytest.mark.parametrize("text,value", [("0.5", 0.5), (" 2.5e-3 ", 2.5e-3), ("-12", -12.0), ("+.5", 0.5),
                                        ("1E+3", 1000.0), ("1e300", 1e300)])
def test_parse_value(text, value):
    assert parse_value(text, "--set x") == value


def test_parse_value_negative_zero_is_zero():
    assert math.copysign(1.0, parse_value("-0", "--set x")) == 1.0


@pytest.mark.parametrize("text,fragment", [
    ("\uff11\uff12", "non-ASCII character"),  # full-width 12: float() would take it
    ("1_000", "is not a number"),             # float() would take it
    ("0x10", "is not a number"),
    ("nan", "not a finite number"),
    ("-inf", "not a finite number"),
    ("1e400", "not a finite number"),
    ("1e-400", "too small"),
    ("abc", "is not a number"),
    ("", "is not a number"),
])
def test_parse_value_refuses(text, fragment):
    with pytest.raises(SpecError) as info:
        parse_value(text, "--set x", source="s.toml")
    assert info.value.where == "--set x" and fragment in info.value.message and info.value.hint
