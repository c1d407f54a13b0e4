"""Field access with messages that name the source and the field path, the name rules,
single values (``--set``) and the caps on values."""

import difflib
import hashlib
import json
import keyword
from typing import NamedTuple

import sympy as sp

from ..errors import SpecError
from ..expr import ExpressionError, decimal_number, is_zero
from ..names import C99_KEYWORDS, CXX_KEYWORDS
from .limits import _IDENT, _SHADOWED_LOWER, CAPS, MAX_NAME_LENGTH, SHADOWED_MODULES

__all__ = ["Reader", "check_mechanism_name", "parse_value", "check_cap", "type_name", "did_you_mean",
           "describe", "canonical_hash", "Value"]


def type_name(value):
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


def printable(where):
    """A field path as shown: a key with a newline or another unprintable character
    (which the reader refuses) appears escaped, so the message stays one line."""
    if where is None or where.isprintable():
        return where
    return "".join(ch if ch.isprintable() else repr(ch)[1:-1] for ch in where)


class Reader:
    """Field access with error messages that name the source and the field path."""

    def __init__(self, source):
        self.source = source

    def error(self, where, message, hint=None):
        return SpecError(message, source=self.source, where=printable(where), hint=hint)

    def table(self, parent, key, where, required=True, hint=None):
        value = parent.get(key)
        if value is None:
            if required:
                raise self.error(where, "required field is missing", hint or f"add {where}; see docs/spec.md")
            return {}
        if not isinstance(value, dict):
            raise self.error(where, f"must be a table, got {type_name(value)}",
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
            raise self.error(where, f"a name must be a string, got {type_name(name)}: {name!r}", hint)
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
            raise self.error(where, f"must be the name of {what} (a string), got {type_name(value)}",
                             f"write the name in quotes, e.g. {example}")
        return value


def check_mechanism_name(name, *, source=None, where="name"):
    """The mechanism's name becomes a Python module's file name and a C prefix: an
    identifier that starts with a letter, holds no ``__``, is no Python, C99 or C++
    keyword and no module it could shadow (SHADOWED_MODULES, case-insensitively: a
    file system may ignore case). Raises :class:`SpecError`."""
    r = Reader(source)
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
    r = Reader(source)
    if not isinstance(text, str):
        raise r.error(where, f"expected a number, got {type_name(text)}", "give a number, e.g. 0.5")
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


def canonical_hash(raw):
    text = json.dumps(raw, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


class Value(NamedTuple):
    """One numeric field: the model's expression, its float at the parameters' values
    and its exact value (see :func:`reducedmech.expr.exact_value`)."""

    expr: sp.Expr
    value: float
    exact: sp.Expr


def describe(value):
    return f"{value!r}" if isinstance(value, str) else f"{value}"



def check_cap(r, where, kind, v, exact):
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
                     "free_length": "a spring's free length is >= 0 [m]: the distance at which it is relaxed",
                     "friction": "a Coulomb friction's magnitude is >= 0 [N m or N]: mu r N or mu N"}
            raise r.error(where, f"{cap.what} must be non-negative and finite, got {v:g}", hints[kind])
    if abs(v) > cap.limit:
        raise r.error(where, f"{cap.what} of {v:g}{unit} is beyond the cap of {cap.limit:g}{unit}",
                      "check the value and its unit (SI); the caps are listed in docs/spec.md")



def did_you_mean(name, names):
    close = difflib.get_close_matches(str(name), list(names), n=1)
    return f"did you mean {close[0]!r}?" if close else f"one of {', '.join(names)}"

