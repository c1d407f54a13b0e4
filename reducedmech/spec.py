"""Reading and validating a mechanism spec (TOML or JSON) into a :class:`~reducedmech.model.Model`.

The format is documented in ``docs/spec.md``. Every error is a :class:`SpecError` that
names the file and the field path (or line and column for a syntax error), says what is
wrong and what to do.

Every value is read twice (see :mod:`reducedmech.expr`): as the model's SymPy expression
with floats, checked at the parameters' values to be real, finite and within the caps
below, and exactly (decimal numbers as rationals), for the tests that float rounding
could fool: divisions by zero, a prismatic axis of zero length, the two ends of a spring
at one point, the signs of masses, inertias, stiffnesses and lengths.
"""

import difflib
import hashlib
import json
import keyword
import math
import os
import re
import stat
import sys
import tomllib
from importlib import resources
from pathlib import Path
from typing import NamedTuple

import sympy as sp

from .errors import SpecError
from .expr import ExpressionError, decimal_number, exact_value, is_zero, parse_expression, real_value, used_names
from .model import (
    GROUND,
    Body,
    Damper,
    Driver,
    Force,
    Gravity,
    Instant,
    Joint,
    Model,
    Moment,
    PointRef,
    Spring,
)
from .names import C99_KEYWORDS, CXX_KEYWORDS

__all__ = [
    "load_spec",
    "parse_spec",
    "read_raw",
    "bundled_spec",
    "parse_value",
    "check_mechanism_name",
    "BUNDLED",
    "CAPS",
    "MAX_SPEC_BYTES",
    "MAX_NAME_LENGTH",
    "MAX_DESCRIPTION_LENGTH",
    "MAX_DEPTH",
    "SHADOWED_MODULES",
]

BUNDLED = ("paper_fivebar", "fourbar", "slider_crank", "slider_2dof")

#: The largest spec file read [bytes].
MAX_SPEC_BYTES = 1_000_000
#: The longest name (of the mechanism, a body, point, joint, parameter) [characters].
MAX_NAME_LENGTH = 64
#: The longest description [characters].
MAX_DESCRIPTION_LENGTH = 10_000
#: The deepest nesting of tables and lists in a spec.
MAX_DEPTH = 20


class Cap(NamedTuple):
    """The range of one kind of value: ``|v| <= limit`` (``0 < v <= limit`` when
    ``positive``, ``0 <= v <= limit`` when ``non_negative``)."""

    limit: float
    unit: str
    what: str
    positive: bool = False
    non_negative: bool = False


#: The caps on a spec's values at the parameters' values, in SI units (docs/spec.md).
CAPS = {
    "length": Cap(1e6, "m", "a length or coordinate"),
    "axis": Cap(1e6, "", "an axis component"),
    "mass": Cap(1e12, "kg", "mass", positive=True),
    "inertia": Cap(1e12, "kg m^2", "moment of inertia", non_negative=True),
    "angle": Cap(1e6, "rad", "an angle"),
    "rate": Cap(1e8, "rad/s or m/s", "a rate"),
    "load": Cap(1e12, "N or N m", "a load"),
    "gravity": Cap(1e6, "m/s^2", "a gravity component"),
    "stiffness": Cap(1e12, "N/m", "stiffness", non_negative=True),
    "damping": Cap(1e12, "N s/m", "damping", non_negative=True),
    "free_length": Cap(1e6, "m", "free length", non_negative=True),
}

#: Modules a generated module named like them would shadow when imported from its folder.
SHADOWED_MODULES = frozenset(sys.stdlib_module_names) | frozenset(
    {"numpy", "scipy", "matplotlib", "sympy", "cffi", "mpmath", "jinja2", "reducedmech", "pytest"})
_SHADOWED_LOWER = frozenset(m.lower() for m in SHADOWED_MODULES)

_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_TOP_KEYS = ("name", "description", "angle_unit", "parameters", "ground", "bodies", "joints", "loads", "drivers",
             "instant")
_BODY_KEYS = ("points", "mass", "inertia")
_LOAD_KINDS = ("moment", "force", "gravity", "spring", "damper")
_LOAD_KEYS = {
    "moment": ("moment", "on", "reacts"),
    "force": ("force", "at", "frame"),
    "gravity": ("gravity",),
    "spring": ("spring", "k", "length"),
    "damper": ("damper", "c"),
}
_RESERVED_PARAMETERS = ("pi", "t", "sqrt", "sin", "cos", "tan", "atan2", "abs")


def bundled_spec(name="paper_fivebar"):
    """Path of a bundled example spec (package data)."""
    if name not in BUNDLED:
        raise SpecError(f"no bundled example {name!r}", hint=f"choose one of {', '.join(BUNDLED)}")
    return resources.files("reducedmech.examples").joinpath(f"{name}.toml")


def load_spec(path, overrides=None):
    """Read and validate a spec file; returns the :class:`Model`.

    ``overrides`` (parameter name -> number) replace parameters' values before the spec
    is validated, so that a ``--set`` value is checked as if it were in the file.
    """
    raw, _ = read_raw(path)
    return parse_spec(raw, source=str(path), overrides=overrides)


def read_raw(path):
    """Read a spec file into its parsed document (a dict) and its text, refusing what
    is not a spec: not a regular file, larger than MAX_SPEC_BYTES, not UTF-8, a syntax
    error, a document nested deeper than MAX_DEPTH."""
    path = Path(str(path))
    source = str(path)
    text = _read_text(path, source)
    if path.suffix.lower() == ".json":
        raw = _json_loads(text, source)
    else:
        raw = _toml_loads(text, source)
    return raw, text


def _line_col(text, pos):
    line = text.count("\n", 0, pos) + 1
    return line, pos - (text.rfind("\n", 0, pos) + 1) + 1


def _not_regular(mode):
    if stat.S_ISDIR(mode):
        return "it is a folder"
    for test, what in ((stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return f"it is {what}, not a regular file"
    return None if stat.S_ISREG(mode) else "it is not a regular file"


def _read_bytes(path, source):
    """At most MAX_SPEC_BYTES bytes of a regular file, checked before it is opened (a
    FIFO would block the open, a device never end) and again on the open file."""
    hint_file = "give the path of a .toml or .json file"
    try:
        st = os.stat(path)
    except OSError as exc:
        raise SpecError(f"cannot read the spec: {exc.strerror or exc}", source=source,
                        hint="check the path and the file's permissions") from None
    why = _not_regular(st.st_mode)
    if why:
        raise SpecError(f"cannot read the spec: {why}", source=source, hint=hint_file)
    if st.st_size > MAX_SPEC_BYTES:
        raise SpecError(f"the spec is {st.st_size} bytes long (at most {MAX_SPEC_BYTES})", source=source,
                        hint="a spec is a short text file: check the path")
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0))
    except OSError as exc:
        raise SpecError(f"cannot read the spec: {exc.strerror or exc}", source=source,
                        hint="check the path and the file's permissions") from None
    try:
        why = _not_regular(os.fstat(fd).st_mode)  # the path may have changed since the stat
        if why:
            raise SpecError(f"cannot read the spec: {why}", source=source, hint=hint_file)
        chunks, size = [], 0
        while size <= MAX_SPEC_BYTES:
            chunk = os.read(fd, MAX_SPEC_BYTES + 1 - size)
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
    except OSError as exc:
        raise SpecError(f"cannot read the spec: {exc.strerror or exc}", source=source,
                        hint="check the path and the file's permissions") from None
    finally:
        os.close(fd)
    data = b"".join(chunks)
    if len(data) > MAX_SPEC_BYTES:
        raise SpecError(f"the spec is more than {MAX_SPEC_BYTES} bytes long", source=source,
                        hint="a spec is a short text file: check the path")
    return data


def _read_text(path, source):
    data = _read_bytes(path, source)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        before = data[: exc.start].decode("utf-8", "replace")
        line, col = _line_col(before, len(before))
        raise SpecError(f"the file is not UTF-8 text (byte 0x{data[exc.start]:02X})", source=source,
                        where=f"line {line}, column {col}", hint="save the spec as UTF-8") from None
    return text.removeprefix("\ufeff")


def _too_many_digits(text, source, syntax):
    """The error for an integer beyond Python's int-str conversion limit (which the
    TOML and JSON readers meet as a ValueError without a position)."""
    limit = sys.get_int_max_str_digits()
    m = re.search("[0-9][0-9_]{" + str(max(limit - 1, 1)) + ",}", text)
    where, digits = None, None
    if m:
        line, col = _line_col(text, m.start())
        where, digits = f"line {line}, column {col}", len(m.group().replace("_", ""))
    shown = f"{digits} digits" if digits else f"more than {limit} digits"
    return SpecError(f"{syntax} syntax error: a number has {shown}", source=source, where=where,
                     hint="give a finite number of a few digits, e.g. 1.5e3")


_TOML_AT = re.compile(r"\s*\(at (?:line (\d+), column (\d+)|end of document)\)\s*$")


def _toml_loads(text, source):
    try:
        raw = tomllib.loads(text, parse_float=_read_float)
    except tomllib.TOMLDecodeError as exc:
        raise _toml_error(exc, text, source) from None
    except RecursionError:
        raise SpecError("TOML syntax error: nested too deeply", source=source, where=_deep_position(text),
                        hint=f"a spec nests tables and lists at most {MAX_DEPTH} deep: check the brackets") from None
    except ValueError as exc:
        if "digits" in str(exc):
            raise _too_many_digits(text, source, "TOML") from None
        raise SpecError(f"TOML syntax error: {exc}", source=source, hint="fix the TOML syntax") from None
    _check_depth(raw, source)
    return raw


def _toml_error(exc, text, source):
    """A :class:`SpecError` for a TOML syntax error, its position as the location."""
    msg = str(exc)
    m = _TOML_AT.search(msg)
    where = None
    if m:
        msg = msg[: m.start()]
        if m.group(1):
            where = f"line {m.group(1)}, column {m.group(2)}"
        else:
            line, col = _line_col(text, len(text.rstrip()))
            where = f"line {line}, column {col} (end of the file)"
    hint = "fix the TOML syntax there: key = value, strings in quotes, brackets closed"
    dup = re.match(r"Cannot declare \((.*)\) twice", msg)
    if dup:
        name = ".".join(k.strip().strip("'\"") for k in dup.group(1).split(",") if k.strip())
        msg, hint = f"the table [{name}] is declared twice", "merge the two tables or rename one"
    elif msg.startswith("Cannot overwrite a value") or msg.startswith("Cannot mutate immutable namespace"):
        key = re.search(r"\((.*)\)", msg)
        name = ".".join(k.strip().strip("'\"") for k in key.group(1).split(",") if k.strip()) if key else None
        msg = f"the key {name} is defined twice" if name else "a key is defined twice"
        hint = "each key may appear once in a table (an inline table cannot be extended): remove or rename one"
    return SpecError(f"TOML syntax error: {msg}", source=source, where=where, hint=hint)


def _deep_position(text):
    """Where the brackets of a TOML or JSON text first nest deeper than MAX_DEPTH
    ("line L, column C"), skipping strings and comments; for the message of a parser
    that ran out of stack."""
    depth, i, n = 0, 0, len(text)
    while i < n:
        ch = text[i]
        if ch == "#":
            j = text.find("\n", i)
            i = n if j < 0 else j
            continue
        if ch in "\"'":
            quote = text[i:i + 3] if text[i:i + 3] in ('"""', "'''") else ch
            j = i + len(quote)
            while j < n and not text.startswith(quote, j):
                j += 2 if text[j] == "\\" and quote[0] == '"' else 1
            i = j + len(quote)
            continue
        if ch in "[{":
            depth += 1
            if depth > MAX_DEPTH:
                line, col = _line_col(text, i)
                return f"line {line}, column {col}"
        elif ch in "]}":
            depth -= 1
        i += 1
    return "line 1, column 1"


class _OutOfRange(float):
    """A float of the document whose decimal text a float cannot hold: it overflowed to
    infinity or underflowed to zero (``text`` is what was written)."""

    text = ""


def _read_float(text):
    """The TOML and JSON readers' float hook: marks a number that over- or underflowed."""
    value = float(text)
    mantissa = re.split(r"[eE]", text)[0]
    overflow = math.isinf(value) and "inf" not in text.lower()
    underflow = value == 0 and any(c in "123456789" for c in mantissa)
    if overflow or underflow:
        marked = _OutOfRange(value)
        marked.text = text
        return marked
    return value


def _check_depth(raw, source):
    """Refuse a document nested deeper than MAX_DEPTH, and a number that over- or
    underflowed on reading (iteratively: no recursion)."""
    stack = [(raw, "", 0)]
    while stack:
        node, path, depth = stack.pop()
        if isinstance(node, _OutOfRange):
            big = math.isinf(node)
            raise SpecError(f"the number {node.text} is too {'large' if big else 'small'} for a float "
                            f"(it would read as {'infinity' if big else '0'})", source=source,
                            where=_printable(path) or "top level",
                            hint="give a finite number of ordinary size; see docs/spec.md for the caps of each field")
        if isinstance(node, dict):
            items = [(f"{path}.{k}" if path else str(k), v) for k, v in node.items()]
        elif isinstance(node, list):
            items = [(f"{path}[{i}]", v) for i, v in enumerate(node)]
        else:
            continue
        if depth >= MAX_DEPTH:
            raise SpecError(f"nested more than {MAX_DEPTH} levels deep", source=source,
                            where=_printable(path) or "top level",
                            hint="a spec's values are numbers, strings, pairs [x, y] and small tables")
        stack.extend((v, p, depth + 1) for p, v in items)


class _JSONObject(dict):
    """A JSON object that remembers its duplicate keys (plain ``json`` keeps the last)."""

    duplicates = ()


def _json_object(pairs):
    obj = _JSONObject()
    dups = []
    for k, v in pairs:
        if k in obj and k not in dups:
            dups.append(k)
        obj[k] = v
    obj.duplicates = tuple(dups)
    return obj


def _json_duplicate(raw):
    """The field path and key of the first duplicate key in a parsed JSON document
    (depth-first, in document order; iterative)."""
    stack = [(raw, "")]
    while stack:
        node, path = stack.pop()
        if isinstance(node, _JSONObject):
            if node.duplicates:
                return path, node.duplicates[0]
            items = [(f"{path}.{k}" if path else str(k), v) for k, v in node.items()]
        elif isinstance(node, list):
            items = [(f"{path}[{i}]", v) for i, v in enumerate(node)]
        else:
            continue
        stack.extend((v, p) for p, v in reversed(items))
    return None


def _json_loads(text, source):
    try:
        raw = json.loads(text, object_pairs_hook=_json_object, parse_float=_read_float)
    except json.JSONDecodeError as exc:
        msg, hint = exc.msg, "fix the JSON syntax there"
        before = text[: exc.pos].rstrip()
        if exc.pos < len(text) and text[exc.pos] in "]}" and before.endswith(","):
            msg = f"trailing comma before {text[exc.pos]!r}"
            hint = "remove the comma: JSON allows none after the last item"
        elif msg.startswith("Expecting property name enclosed in double quotes"):
            hint = "JSON keys and strings take double quotes, and there is no comma after the last item"
        raise SpecError(f"JSON syntax error: {msg}", source=source, where=f"line {exc.lineno}, column {exc.colno}",
                        hint=hint) from None
    except RecursionError:
        raise SpecError("JSON syntax error: nested too deeply", source=source, where=_deep_position(text),
                        hint=f"a spec nests objects and lists at most {MAX_DEPTH} deep: check the brackets") from None
    except ValueError as exc:
        if "digits" in str(exc):
            raise _too_many_digits(text, source, "JSON") from None
        raise SpecError(f"JSON syntax error: {exc}", source=source, hint="fix the JSON syntax") from None
    _check_depth(raw, source)
    found = _json_duplicate(raw)
    if found:
        path, key = found
        raise SpecError(f"the key {key!r} appears twice in this object (JSON would silently keep the last one)",
                        source=source, where=_printable(f"{path}.{key}" if path else key),
                        hint="merge the two entries or rename one")
    return raw


def _type_name(value):
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, (list, tuple)):
        return "a list"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, (int, float)):
        return "a number"
    if value is None:
        return "null"
    return type(value).__name__


def _non_ascii(text):
    for ch in text:
        if not ch.isascii():
            return f"{ch!r} (U+{ord(ch):04X})"
    return None


def _printable(where):
    """A field path as shown: a key with a newline or another unprintable character
    (which the reader refuses) appears escaped, so the message stays one line."""
    if where is None or where.isprintable():
        return where
    return "".join(ch if ch.isprintable() else repr(ch)[1:-1] for ch in where)


class _Reader:
    """Field access with error messages that name the source and the field path."""

    def __init__(self, source):
        self.source = source

    def error(self, where, message, hint=None):
        return SpecError(message, source=self.source, where=_printable(where), hint=hint)

    def table(self, parent, key, where, required=True, hint=None):
        value = parent.get(key)
        if value is None:
            if required:
                raise self.error(where, "required field is missing", hint or f"add {where}; see docs/spec.md")
            return {}
        if not isinstance(value, dict):
            raise self.error(where, f"must be a table, got {_type_name(value)}",
                             hint or "write it as a table: [name] or { key = value }")
        return value

    def known_keys(self, table, allowed, where):
        for key in table:
            if key not in allowed:
                close = difflib.get_close_matches(key, allowed, n=1)
                hint = f"did you mean {close[0]!r}?" if close else f"allowed: {', '.join(allowed)}"
                raise self.error(f"{where}.{key}" if where else key, "unknown key", hint)

    def ident(self, name, where):
        """A name of the spec: an ASCII identifier (full match) of at most MAX_NAME_LENGTH."""
        hint = "use ASCII letters, digits and underscores, not starting with a digit"
        if not isinstance(name, str):
            raise self.error(where, f"a name must be a string, got {_type_name(name)}: {name!r}", hint)
        bad = _non_ascii(name)
        if bad:
            raise self.error(where, f"{name!r} is not a valid name: it holds the non-ASCII character {bad}", hint)
        if not _IDENT.fullmatch(name):
            raise self.error(where, f"{name!r} is not a valid name", hint)
        if len(name) > MAX_NAME_LENGTH:
            raise self.error(where, f"the name {name[:20]}... is {len(name)} characters long "
                             f"(at most {MAX_NAME_LENGTH})", "use a shorter name")
        return name

    def name_ref(self, value, where, what, example):
        """A field that names something (a body, a point): it must be a string."""
        if not isinstance(value, str):
            raise self.error(where, f"must be the name of {what} (a string), got {_type_name(value)}",
                             f"write the name in quotes, e.g. {example}")
        return value


def check_mechanism_name(name, *, source=None, where="name"):
    """The mechanism's name becomes a Python module's file name and a C prefix: an
    identifier that starts with a letter, holds no ``__``, is no Python, C99 or C++
    keyword and no module it could shadow (SHADOWED_MODULES, case-insensitively: a
    file system may ignore case). Raises :class:`SpecError`."""
    r = _Reader(source)
    r.ident(name, where)
    why = None
    if not name[0].isalpha():
        why = "it must start with a letter"
    elif "__" in name:
        why = "it must not hold '__' (reserved in C and C++)"
    elif keyword.iskeyword(name):
        why = "it is a Python keyword"
    elif name in C99_KEYWORDS or name in CXX_KEYWORDS:
        why = "it is a C or C++ keyword"
    elif name.lower() in _SHADOWED_LOWER:
        known = next(m for m in sorted(SHADOWED_MODULES) if m.lower() == name.lower())
        why = f"the generated module would shadow the module {known!r} when imported from its folder"
    if why:
        raise r.error(where, f"{name!r} cannot name a mechanism: {why}",
                      "the name becomes a Python module and a C prefix: choose another, e.g. my_linkage")
    return name


def parse_value(text, where, *, source=None):
    """A ``--set`` value (or any value) read as a plain decimal number by the spec's
    rules: ASCII, an optional sign and a decimal number (no ``0x``, no ``_``, no
    ``inf``/``nan``) of magnitude 0 or within the expression numbers' range
    (:func:`reducedmech.expr.decimal_number`). Returns a float; raises :class:`SpecError`
    naming ``where``."""
    r = _Reader(source)
    if not isinstance(text, str):
        raise r.error(where, f"expected a number, got {_type_name(text)}", "give a number, e.g. 0.5")
    bad = _non_ascii(text)
    if bad:
        raise r.error(where, f"{text!r} holds the non-ASCII character {bad}",
                      "give the number in ASCII digits, e.g. 0.5")
    value = text.strip()
    sign, digits = (value[0], value[1:]) if value[:1] in ("+", "-") else ("", value)
    if digits.lower() in ("nan", "inf", "infinity"):
        raise r.error(where, f"{text!r} is not a finite number", "give a finite number, e.g. 0.5")
    try:
        v = decimal_number(digits)
    except ExpressionError as exc:
        if "not written in decimal" in str(exc):
            raise r.error(where, f"{text!r} is not a number", "give a number in decimal, e.g. 0.5 or 2.5e-3") from None
        if "too large" in str(exc) or "finite" in str(exc):
            raise r.error(where, f"{text!r} is not a finite number ({exc})", "give a finite number, e.g. 0.5") from None
        raise r.error(where, f"{text!r}: {exc}", exc.hint) from None
    return -v + 0.0 if sign == "-" else v


def _canonical_hash(raw):
    text = json.dumps(raw, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


class _Value(NamedTuple):
    """One numeric field: the model's expression, its float at the parameters' values
    and its exact value (see :func:`reducedmech.expr.exact_value`)."""

    expr: sp.Expr
    value: float
    exact: sp.Expr


def _describe(value):
    return f"{value!r}" if isinstance(value, str) else f"{value}"


def parse_spec(raw, source="<spec>", overrides=None):
    """Validate a spec given as a dict (the parsed TOML/JSON) and build the :class:`Model`.

    ``overrides`` (parameter name -> number) replace parameters' values first.
    """
    r = _Reader(source)
    if not isinstance(raw, dict):
        raise r.error("top level", f"the spec must be a table at the top level, got {_type_name(raw)}",
                      "see docs/spec.md for the format")
    _check_depth(raw, source)
    r.known_keys(raw, _TOP_KEYS, "")
    if "name" not in raw:
        raise r.error("name", "required field is missing", "add name = \"my_mechanism\"")
    name = check_mechanism_name(raw["name"], source=source)
    description = raw.get("description", "")
    if not isinstance(description, str):
        raise r.error("description", f"must be a string, got {_type_name(description)}",
                      "write description = \"free text\" in quotes")
    if len(description) > MAX_DESCRIPTION_LENGTH:
        raise r.error("description", f"is {len(description)} characters long (at most {MAX_DESCRIPTION_LENGTH})",
                      "shorten it; longer notes belong in a comment")
    angle_unit = raw.get("angle_unit", "deg")
    if angle_unit not in ("deg", "rad"):
        raise r.error("angle_unit", f"{angle_unit!r} is not an angle unit", "use \"deg\" or \"rad\"")
    to_rad = (lambda v: v * sp.pi / 180) if angle_unit == "deg" else (lambda v: v)
    to_rad_f = (lambda v: math.radians(v)) if angle_unit == "deg" else (lambda v: v)

    state = _state_symbols(raw)
    symbols, defaults, exact_params = _parameters(r, raw, overrides, state)
    at_default_values = {symbols[k]: defaults[k] for k in defaults}

    def exact(value, where, names=exact_params):
        try:
            return exact_value(value, names)
        except ExpressionError as exc:
            raise r.error(where, str(exc), exc.hint) from None

    def field(value, where, kind=None):
        """A numeric field: real and finite at the parameters' values, within its cap."""
        try:
            e = parse_expression(value, symbols)
        except ExpressionError as exc:
            raise r.error(where, str(exc), exc.hint) from None
        v, why = real_value(e, at_default_values)
        if why:
            raise r.error(where, f"{_describe(value)} {why} at the parameters' values", "give a real, finite value")
        x = exact(value, where)
        if kind is not None:
            _check_cap(r, where, kind, v, x)
        return _Value(e, v, x)

    def load_expr(value, where, kind="load"):
        """A load value: may also use the time ``t`` and the state (``phi_<body>``,
        ``dphi_<body>``, ``s_<prismatic joint>``, ``ds_<prismatic joint>``). Its
        divisions are checked at the parameters' values and t = 0 (the state is not
        known yet); a load of the parameters and t alone is also checked there."""
        hint = "a load may use parameters, t, phi_BODY, dphi_BODY, s_JOINT, ds_JOINT"
        try:
            e = parse_expression(value, {**state, **symbols})
        except ExpressionError as exc:
            raise r.error(where, str(exc), exc.hint or hint) from None
        names = {**{n: None for n in state}, "t": sp.Integer(0), **exact_params}
        x = exact(value, where, names)
        if e.has(sp.zoo, sp.nan, sp.oo, -sp.oo, sp.I):
            raise r.error(where, f"{_describe(value)} is undefined or not real whatever the state",
                          "give a real, finite value")
        if not (e.free_symbols - set(symbols.values()) - {state["t"]}):
            v, why = real_value(e, {**at_default_values, state["t"]: 0.0})
            if why:
                raise r.error(where, f"{_describe(value)} {why} at the parameters' values and t = 0",
                              "give a real, finite value")
            _check_cap(r, where, kind, v, x)
        return e

    def angle(value, where):
        """An angle at the instant, in rad. In radians, more than a full turn is taken for
        degrees written under angle_unit = "rad" (a silent wrong pose otherwise)."""
        v = field(value, where).value
        if angle_unit == "rad" and abs(v) > 2 * math.pi + 1e-9:
            raise r.error(where, f"{v:g} rad is more than a full turn: the angles look like degrees",
                          "set angle_unit = \"deg\", the default, or give the angle in radians")
        rad = to_rad_f(v)
        _check_cap(r, where, "angle", rad, None)
        return rad

    def vector(value, where, kind=None):
        if not isinstance(value, (list, tuple)) or len(value) != 2:
            got = f"a list of {len(value)}" if isinstance(value, (list, tuple)) else _type_name(value)
            raise r.error(where, f"must be a pair [x, y], got {got}", "write [x, y]")
        return (field(value[0], f"{where}[0]", kind), field(value[1], f"{where}[1]", kind))

    ground, exact_points = {}, {}
    ground_t = r.table(raw, "ground", "ground", required=False)
    r.known_keys(ground_t, ("points",), "ground")
    for pname, xy in r.table(ground_t, "points", "ground.points", required=False).items():
        r.ident(pname, f"ground.points.{pname}")
        vx, vy = vector(xy, f"ground.points.{pname}", "length")
        ground[pname] = (vx.expr, vy.expr)
        exact_points[(GROUND, pname)] = (vx.exact, vy.exact)

    bodies = {}
    bodies_t = r.table(raw, "bodies", "bodies", hint="add a [bodies.NAME] table with the points of each moving body")
    if not bodies_t:
        raise r.error("bodies", "a mechanism needs at least one moving body",
                      "add a [bodies.NAME] table with its points")
    for bname, bt in bodies_t.items():
        where = f"bodies.{bname}"
        r.ident(bname, where)
        if bname == GROUND:
            raise r.error(where, "'ground' is reserved for the fixed frame", "rename the body")
        if not isinstance(bt, dict):
            raise r.error(where, f"must be a table, got {_type_name(bt)}",
                          f"write [bodies.{bname}] with points = {{ ... }}")
        r.known_keys(bt, _BODY_KEYS, where)
        points = {}
        points_t = r.table(bt, "points", f"{where}.points", hint="add points = { P = [x, y], ... } in the body's frame")
        for pname, xy in points_t.items():
            r.ident(pname, f"{where}.points.{pname}")
            if pname == "com":
                raise r.error(f"{where}.points.com", "'com' is reserved for the centre of mass", "rename the point")
            vx, vy = vector(xy, f"{where}.points.{pname}", "length")
            points[pname] = (vx.expr, vy.expr)
            exact_points[(bname, pname)] = (vx.exact, vy.exact)
        if not points:
            raise r.error(f"{where}.points", "a body needs at least one point", "add points = { P = [x, y] }")
        mass = com = inertia = None
        m_exact = com_exact = None
        if "mass" in bt:
            mt = r.table(bt, "mass", f"{where}.mass")
            r.known_keys(mt, ("m", "at"), f"{where}.mass")
            if "m" not in mt:
                raise r.error(f"{where}.mass.m", "required field is missing",
                              "give the mass in kg, e.g. mass = { m = 1.5, at = [x, y] }, or leave out mass")
            mv = field(mt["m"], f"{where}.mass.m", "mass")
            mass, m_exact = mv.expr, mv.exact
            at = mt.get("at", [0, 0])
            if isinstance(at, str):
                if at not in points:
                    raise r.error(f"{where}.mass.at", f"body {bname!r} has no point {at!r}",
                                  f"points: {', '.join(points)}")
                com, com_exact = points[at], exact_points[(bname, at)]
            else:
                cx, cy = vector(at, f"{where}.mass.at", "length")
                com, com_exact = (cx.expr, cy.expr), (cx.exact, cy.exact)
        if "inertia" in bt:
            it = r.table(bt, "inertia", f"{where}.inertia")
            r.known_keys(it, ("J", "about"), f"{where}.inertia")
            if "J" not in it:
                raise r.error(f"{where}.inertia.J", "required field is missing",
                              "give the moment of inertia in kg m^2, e.g. inertia = { J = 0.01, about = \"com\" }")
            Jv = field(it["J"], f"{where}.inertia.J", "inertia")
            J = Jv.expr
            about = r.name_ref(it.get("about", "com"), f"{where}.inertia.about", "a point or com", 'about = "com"')
            if about != "com":
                if about not in points:
                    raise r.error(f"{where}.inertia.about", f"body {bname!r} has no point {about!r}",
                                  f"use \"com\" or one of {', '.join(points)}")
                if mass is not None:
                    px, py = points[about]
                    J = J - mass * ((px - com[0]) ** 2 + (py - com[1]) ** 2)
                    ex, ey = exact_points[(bname, about)]
                    jc = Jv.exact - m_exact * ((ex - com_exact[0]) ** 2 + (ey - com_exact[1]) ** 2)
                    # a float written for J_P may round m*d^2 down by an ulp: allowed
                    if bool(sp.re(jc) < -sp.Rational(1, 10**12) * sp.re(Jv.exact)) and not is_zero(jc):
                        jc_f, _ = real_value(J, at_default_values)
                        raise r.error(f"{where}.inertia.J",
                                      f"J about {about} is smaller than m*d^2 to the centre: J_C would be "
                                      f"{jc_f if jc_f is not None else float(sp.re(jc)):g}",
                                      "check the mass, the centre or J")
            inertia = J  # without a mass: a rotor
        bodies[bname] = Body(bname, points, mass, com, inertia)

    def pointref(value, where):
        if not isinstance(value, str) or value.count(".") != 1:
            raise r.error(where, f"{value!r} is not a point reference", "write \"body.point\", e.g. \"ground.A\"")
        b, p = value.split(".")
        if b == GROUND:
            if p not in ground:
                raise r.error(where, f"the ground has no point {p!r}",
                              f"ground points: {', '.join(ground) or 'none'}")
        elif b not in bodies:
            close = difflib.get_close_matches(b, list(bodies), n=1)
            raise r.error(where, f"unknown body {b!r}",
                          f"did you mean {close[0]!r}?" if close else f"bodies: ground, {', '.join(bodies)}")
        elif p not in bodies[b].points:
            raise r.error(where, f"body {b!r} has no point {p!r}",
                          f"points: {', '.join(bodies[b].points)}")
        return PointRef(b, p)

    def body_ref(value, where, allowed, hint_missing):
        if value is None:
            raise r.error(where, "required field is missing", hint_missing)
        r.name_ref(value, where, "a body", f"{where.rsplit('.', 1)[-1]} = \"BODY\"")
        if value not in allowed:
            raise r.error(where, f"unknown body {value!r}", _did_you_mean(value, allowed))
        return value

    joints = []
    joints_l = raw.get("joints")
    if not isinstance(joints_l, list) or not joints_l:
        raise r.error("joints", "required: a list of [[joints]]",
                      "add [[joints]] tables, e.g. revolute = [\"ground.A\", \"crank.A\"]")
    names = set()
    for i, jt in enumerate(joints_l):
        where = f"joints[{i}]"
        if not isinstance(jt, dict):
            raise r.error(where, f"must be a table, got {_type_name(jt)}", "write [[joints]] tables")
        kinds = [k for k in ("revolute", "prismatic") if k in jt]
        if len(kinds) != 1:
            r.known_keys(jt, ("name", "revolute", "prismatic", "axis", "angle"), where)
            raise r.error(where, "a joint needs exactly one of 'revolute' or 'prismatic'",
                          "write revolute = [\"a.P\", \"b.Q\"] or prismatic = [\"slider.P\", \"guide.Q\"]")
        kind = kinds[0]
        r.known_keys(jt, ("name", kind) + (("axis", "angle") if kind == "prismatic" else ()), where)
        jname = r.ident(jt.get("name", f"j{i + 1}"), f"{where}.name")
        if jname in names or jname in bodies:
            other = f"the body {jname!r}" if jname in bodies else f"joints[{[j.name for j in joints].index(jname)}]"
            raise r.error(f"{where}.name", f"duplicate name {jname!r}: {other} has it too",
                          "rename the joint: joint names must differ from each other and from body names")
        names.add(jname)
        pair = jt[kind]
        if not isinstance(pair, list) or len(pair) != 2:
            raise r.error(f"{where}.{kind}", "must be a list of two point references",
                          "write [\"a.P\", \"b.Q\"]")
        first = pointref(pair[0], f"{where}.{kind}[0]")
        second = pointref(pair[1], f"{where}.{kind}[1]")
        if first.body == second.body:
            raise r.error(f"{where}.{kind}", f"joins body {first.body!r} to itself",
                          "a joint connects points of two different bodies, or of a body and the ground")
        axis = None
        offset = sp.Integer(0)
        if kind == "prismatic":
            if "axis" not in jt:
                raise r.error(f"{where}.axis", "required field is missing",
                              "the sliding direction in the guide's frame, e.g. [1, 0]")
            ax = vector(jt["axis"], f"{where}.axis", "axis")
            if is_zero(ax[0].exact) and is_zero(ax[1].exact):
                raise r.error(f"{where}.axis", "the prismatic axis has zero length",
                              "give the sliding direction in the guide's frame, e.g. [1, 0]")
            if not math.hypot(ax[0].value, ax[1].value) > 0:
                raise r.error(f"{where}.axis", "the prismatic axis is too short: its length underflows to 0 in floats",
                              "give the sliding direction with components of ordinary size, e.g. [1, 0]")
            norm = sp.sqrt(ax[0].expr ** 2 + ax[1].expr ** 2)
            axis = tuple(sp.simplify(a.expr / norm) for a in ax)
            off = field(jt.get("angle", 0), f"{where}.angle")
            if angle_unit == "rad" and abs(off.value) > 2 * math.pi + 1e-9:
                raise r.error(f"{where}.angle", f"{off.value:g} rad is more than a full turn: "
                              "the angle looks like degrees",
                              "set angle_unit = \"deg\", the default, or give it in radians")
            _check_cap(r, f"{where}.angle", "angle", to_rad_f(off.value), None)
            offset = to_rad(off.expr)
        joints.append(Joint(jname, kind, first, second, axis, offset))

    coincident = _Coincidence(exact_points, joints)
    loads = []
    loads_l = raw.get("loads", [])
    if not isinstance(loads_l, list):
        raise r.error("loads", f"must be a list of [[loads]], got {_type_name(loads_l)}", "write [[loads]] tables")
    for i, lt in enumerate(loads_l):
        where = f"loads[{i}]"
        if not isinstance(lt, dict):
            raise r.error(where, f"must be a table, got {_type_name(lt)}", "write [[loads]] tables")
        kinds = [k for k in _LOAD_KINDS if k in lt]
        if len(kinds) != 1:
            if not kinds:
                r.known_keys(lt, tuple(dict.fromkeys(k for keys in _LOAD_KEYS.values() for k in keys)), where)
            raise r.error(where, f"a load needs exactly one of {', '.join(_LOAD_KINDS)}",
                          "write one load per [[loads]] table")
        kind = kinds[0]
        r.known_keys(lt, _LOAD_KEYS[kind], where)
        if kind == "moment":
            on = body_ref(lt.get("on"), f"{where}.on", list(bodies), "name the body it acts on: on = \"BODY\"")
            reacts = body_ref(lt.get("reacts", GROUND), f"{where}.reacts", [GROUND, *bodies], "")
            if reacts == on:
                raise r.error(f"{where}.reacts", "a moment cannot react on the body it acts on",
                              "name another body, or leave out reacts for the ground")
            loads.append(Moment(load_expr(lt["moment"], f"{where}.moment"), on, reacts))
        elif kind == "force":
            if "at" not in lt:
                raise r.error(f"{where}.at", "required field is missing", "name the point it acts at: at = \"body.P\"")
            at = pointref(lt["at"], f"{where}.at")
            frame = lt.get("frame", "world")
            if frame not in ("world", "body"):
                raise r.error(f"{where}.frame", f"{frame!r} is not a frame", "use \"world\" or \"body\"")
            if not isinstance(lt["force"], (list, tuple)) or len(lt["force"]) != 2:
                raise r.error(f"{where}.force", "must be a pair [fx, fy]", "write force = [fx, fy] in N")
            fx, fy = (load_expr(lt["force"][k], f"{where}.force[{k}]") for k in (0, 1))
            if at.body == GROUND:
                raise r.error(f"{where}.at", "a force on the ground does no work", "apply it to a moving body")
            loads.append(Force(fx, fy, at, frame))
        elif kind == "gravity":
            gx, gy = vector(lt["gravity"], f"{where}.gravity", "gravity")
            loads.append(Gravity(gx.expr, gy.expr))
        else:
            pair = lt[kind]
            if not isinstance(pair, list) or len(pair) != 2:
                raise r.error(f"{where}.{kind}", "must be a list of two point references", "write [\"a.P\", \"b.Q\"]")
            a = pointref(pair[0], f"{where}.{kind}[0]")
            b = pointref(pair[1], f"{where}.{kind}[1]")
            why = coincident.why(a, b)
            if why:
                raise r.error(f"{where}.{kind}", f"the two ends coincide ({why}): the {kind}'s direction is undefined",
                              f"attach the {kind} between two points that are apart")
            if kind == "spring":
                if "k" not in lt:
                    raise r.error(f"{where}.k", "required field is missing", "give the stiffness in N/m: k = ...")
                k = field(lt["k"], f"{where}.k", "stiffness")
                length = field(lt.get("length", 0), f"{where}.length", "free_length")
                loads.append(Spring(a, b, k.expr, length.expr))
            else:
                if "c" not in lt:
                    raise r.error(f"{where}.c", "required field is missing", "give the damping in N s/m: c = ...")
                loads.append(Damper(a, b, field(lt["c"], f"{where}.c", "damping").expr))

    drivers_t = r.table(raw, "drivers", "drivers",
                        hint="add [drivers] list = [...], the driving bodies or prismatic joints")
    r.known_keys(drivers_t, ("list",), "drivers")
    dlist = drivers_t.get("list")
    if not isinstance(dlist, list) or not dlist:
        raise r.error("drivers.list", "required: the list of driver names",
                      "a body's name (its angle) or a prismatic joint's name")
    jointmap = {j.name: j for j in joints}
    drivers = []
    for i, d in enumerate(dlist):
        where = f"drivers.list[{i}]"
        r.name_ref(d, where, "a body or prismatic joint", 'list = ["crank"]')
        if d in bodies:
            drivers.append(Driver(d, "angle"))
        elif d in jointmap and jointmap[d].kind == "prismatic":
            drivers.append(Driver(d, "displacement"))
        elif d in jointmap:
            raise r.error(where, f"{d!r} is a revolute joint", "name the body whose angle drives, or a prismatic joint")
        else:
            close = difflib.get_close_matches(d, list(bodies) + list(jointmap), n=1)
            raise r.error(where, f"unknown driver {d!r}",
                          f"did you mean {close[0]!r}?" if close else "a body or prismatic joint name")
        if d in [x.name for x in drivers[:-1]]:
            raise r.error(where, f"driver {d!r} is listed twice", "list each driver once")

    inst_t = r.table(raw, "instant", "instant",
                     hint="add [instant] with the drivers' angles (or displacements) and guesses")
    r.known_keys(inst_t, ("angles", "displacements", "guess", "rates"), "instant")
    angles_t = r.table(inst_t, "angles", "instant.angles", required=False)
    disp_t = r.table(inst_t, "displacements", "instant.displacements", required=False)
    guess_t = r.table(inst_t, "guess", "instant.guess", required=False)
    rates_t = r.table(inst_t, "rates", "instant.rates", required=False)
    dvals, rates = {}, {}
    for d in drivers:
        table, tname = (angles_t, "angles") if d.kind == "angle" else (disp_t, "displacements")
        if d.name not in table:
            raise r.error(f"instant.{tname}.{d.name}", "required: the driver's value at the instant",
                          f"add {d.name} = ... to {tname} under [instant]")
        if d.kind == "angle":
            dvals[d.name] = angle(table[d.name], f"instant.{tname}.{d.name}")
        else:
            dvals[d.name] = field(table[d.name], f"instant.{tname}.{d.name}", "length").value
        rates[d.name] = field(rates_t.get(d.name, 0), f"instant.rates.{d.name}", "rate").value
    for key, tname in [(k, "angles") for k in angles_t] + [(k, "displacements") for k in disp_t]:
        if key not in dvals:
            raise r.error(f"instant.{tname}.{key}", f"{key!r} is not a driver",
                          "give dependent coordinates under instant.guess")
    for key in rates_t:
        if key not in dvals:
            raise r.error(f"instant.rates.{key}", f"{key!r} is not a driver", "rates are given for the drivers only")
    guess = {}
    for key, value in guess_t.items():
        if key in bodies:
            guess[key] = angle(value, f"instant.guess.{key}")
        elif key in jointmap and jointmap[key].kind == "prismatic":
            guess[key] = field(value, f"instant.guess.{key}", "length").value
        else:
            coords = list(bodies) + [j for j in jointmap if jointmap[j].kind == "prismatic"]
            close = difflib.get_close_matches(str(key), coords, n=1)
            raise r.error(f"instant.guess.{key}", f"unknown coordinate {key!r}",
                          f"did you mean {close[0]!r}?" if close else
                          "a body (its angle) or a prismatic joint (its displacement)")
        if key in dvals:
            raise r.error(f"instant.guess.{key}", f"{key!r} is a driver",
                          "give its value under instant.angles or instant.displacements")

    return Model(
        name=name,
        source=source,
        description=description,
        parameters=tuple(symbols[k] for k in symbols),
        defaults=dict(defaults),
        ground=ground,
        bodies=bodies,
        joints=tuple(joints),
        loads=tuple(loads),
        drivers=tuple(drivers),
        instant=Instant(dvals, guess, rates),
        spec_hash=_canonical_hash(raw),
        angle_unit=angle_unit,
    )


def _check_cap(r, where, kind, v, exact):
    """Refuse a value beyond its cap (CAPS[kind]); the sign tests use the exact value
    when there is one, so that a float residue neither hides nor makes a negative."""
    cap = CAPS[kind]
    v = 0.0 if exact is not None and is_zero(exact) else v + 0.0  # no "-0" or float residue in a message
    unit = f" {cap.unit}" if cap.unit else ""
    if cap.positive or cap.non_negative:
        sign = v if exact is None else (0.0 if is_zero(exact) else float(sp.sign(sp.re(exact))))
        if cap.positive and not sign > 0:
            raise r.error(where, f"{cap.what} must be positive and finite, got {v:g}",
                          "leave out mass for a massless body" if kind == "mass" else f"give a positive {cap.what}")
        if cap.non_negative and sign < 0:
            hints = {"inertia": "give J >= 0 in kg m^2, or leave out inertia",
                     "stiffness": "a spring's stiffness is k >= 0 [N/m]",
                     "damping": "a damper's coefficient is c >= 0 [N s/m]",
                     "free_length": "a spring's free length is >= 0 [m]: the distance at which it is relaxed"}
            raise r.error(where, f"{cap.what} must be non-negative and finite, got {v:g}", hints[kind])
    if abs(v) > cap.limit:
        raise r.error(where, f"{cap.what} of {v:g}{unit} is beyond the cap of {cap.limit:g}{unit}",
                      "check the value and its unit (SI); the caps are listed in docs/spec.md")


class _Coincidence:
    """Which pairs of points always coincide: the same point, two points of one body (or
    of the ground) at exactly the same coordinates, or points pinned together by
    revolute joints (through any chain of those)."""

    def __init__(self, exact_points, joints):
        self.parent = {}
        self.reason = {}
        by_coords = {}
        for (body, point), xy in exact_points.items():
            key = (body, tuple(c if isinstance(c, sp.Rational) else str(sp.N(c, 100)) for c in xy))
            if key in by_coords:
                self._union((body, point), by_coords[key])
            else:
                by_coords[key] = (body, point)
        for j in joints:
            if j.kind == "revolute":
                self._union((j.first.body, j.first.point), (j.second.body, j.second.point))

    def _find(self, p):
        while self.parent.get(p, p) != p:
            p = self.parent[p]
        return p

    def _union(self, a, b):
        ra, rb = self._find(a), self._find(b)
        if ra != rb:
            self.parent[ra] = rb

    def why(self, a, b):
        """None if the points ``a``, ``b`` may be apart, else why they coincide."""
        ka, kb = (a.body, a.point), (b.body, b.point)
        if ka == kb:
            return f"both are {a}"
        if self._find(ka) != self._find(kb):
            return None
        if a.body == b.body:
            return f"{a} and {b} have the same coordinates"
        return f"{a} and {b} are pinned together by revolute joints"


def _state_symbols(raw):
    """The time and state symbols a load expression may use (same names and assumptions
    as the derivation's coordinates and rates)."""
    names = ["t"]
    bodies = raw.get("bodies") if isinstance(raw.get("bodies"), dict) else {}
    for b in bodies:
        names += [f"phi_{b}", f"dphi_{b}"]
    joints = raw.get("joints") if isinstance(raw.get("joints"), list) else []
    for i, j in enumerate(joints):
        if isinstance(j, dict) and "prismatic" in j:
            name = j.get("name", f"j{i + 1}")
            names += [f"s_{name}", f"ds_{name}"]
    return {n: sp.Symbol(n, real=True) for n in names}


def _did_you_mean(name, names):
    close = difflib.get_close_matches(str(name), list(names), n=1)
    return f"did you mean {close[0]!r}?" if close else f"one of {', '.join(names)}"


def _parameters(r, raw, overrides, state):
    """Parameter symbols, their default values (floats) and their exact values,
    resolving expressions between them. ``overrides`` (name -> number) replace the
    values of existing parameters."""
    table = r.table(raw, "parameters", "parameters", required=False)
    if overrides:
        table = {**table, **{k: v for k, v in overrides.items() if k in table}}
    symbols = {}
    for name in table:
        r.ident(name, f"parameters.{name}")
        if name in _RESERVED_PARAMETERS:
            raise r.error(f"parameters.{name}", f"{name!r} is a reserved name", "rename the parameter")
        if name in state:
            raise r.error(f"parameters.{name}", f"{name!r} is the name of a coordinate or rate",
                          "rename the parameter")
        symbols[name] = sp.Symbol(name, real=True)
    exprs = {}
    for name, value in table.items():
        try:
            exprs[name] = parse_expression(value, symbols)
        except ExpressionError as exc:
            raise r.error(f"parameters.{name}", str(exc), exc.hint) from None
    defaults, exact = {}, {}
    visiting = []

    def resolve(name):
        if name in defaults:
            return defaults[name]
        if name in visiting:
            cycle = " -> ".join(visiting[visiting.index(name):] + [name])
            raise r.error(f"parameters.{name}", f"parameters defined in a cycle: {cycle}",
                          "give one of them a number")
        visiting.append(name)
        e = exprs[name]
        deps = [d for d in used_names(table[name]) if d in symbols]
        sub = {symbols[d]: resolve(d) for d in deps}
        visiting.pop()
        v, why = real_value(e, sub)
        if why:
            raise r.error(f"parameters.{name}", f"{_describe(table[name])} {why}", "give a real, finite value")
        try:
            exact[name] = exact_value(table[name], {d: exact[d] for d in deps})
        except ExpressionError as exc:
            raise r.error(f"parameters.{name}", str(exc), exc.hint) from None
        defaults[name] = v
        return v

    for name in table:
        resolve(name)
    return symbols, defaults, exact

