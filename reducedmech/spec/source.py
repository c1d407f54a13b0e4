"""Reading a spec file into its parsed document: a bounded regular file, UTF-8, TOML or
JSON, with syntax errors reported at their line and column, duplicate JSON keys and
numbers beyond a double's range refused, nesting bounded by MAX_DEPTH."""

import json
import math
import os
import re
import stat
import sys
import tomllib
from pathlib import Path

from ..errors import SpecError
from .limits import MAX_DEPTH, MAX_SPEC_BYTES
from .reader import printable

__all__ = ["read_raw", "check_depth"]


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
    check_depth(raw, source)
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


def check_depth(raw, source):
    """Refuse a document nested deeper than MAX_DEPTH, and a number that over- or
    underflowed on reading (iteratively: no recursion)."""
    stack = [(raw, "", 0)]
    while stack:
        node, path, depth = stack.pop()
        if isinstance(node, _OutOfRange):
            big = math.isinf(node)
            raise SpecError(f"the number {node.text} is too {'large' if big else 'small'} for a float "
                            f"(it would read as {'infinity' if big else '0'})", source=source,
                            where=printable(path) or "top level",
                            hint="give a finite number of ordinary size; see docs/spec.md for the caps of each field")
        if isinstance(node, dict):
            items = [(f"{path}.{k}" if path else str(k), v) for k, v in node.items()]
        elif isinstance(node, list):
            items = [(f"{path}[{i}]", v) for i, v in enumerate(node)]
        else:
            continue
        if depth >= MAX_DEPTH:
            raise SpecError(f"nested more than {MAX_DEPTH} levels deep", source=source,
                            where=printable(path) or "top level",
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
    check_depth(raw, source)
    found = _json_duplicate(raw)
    if found:
        path, key = found
        raise SpecError(f"the key {key!r} appears twice in this object (JSON would silently keep the last one)",
                        source=source, where=printable(f"{path}.{key}" if path else key),
                        hint="merge the two entries or rename one")
    return raw


