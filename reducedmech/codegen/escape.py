"""User text into generated files: one escaping function per target.

Text from a spec (its description, its file name) reaches generated code only through
these functions, and only inside comments or docstrings. Both return printable ASCII
with line breaks as ``\\n``; every other character is written as an escape, so the
text can neither end its comment or string nor hide a character the reader cannot see.
"""

from __future__ import annotations

__all__ = ["python_docstring_text", "c_comment_text", "c_string_literal", "ESCAPERS"]


def _escape_char(ch: str) -> str:
    code = ord(ch)
    if code < 0x100:
        return f"\\x{code:02x}"
    if code < 0x10000:
        return f"\\u{code:04x}"
    return f"\\U{code:08x}"


def _printable(text: str) -> str:
    """Printable ASCII kept (line breaks as ``\\n``), the rest escaped."""
    text = text.replace("\r\n", "\n")
    out = []
    for ch in text:
        if ch == "\\":
            out.append("\\\\")
        elif ch == "\n" or " " <= ch <= "~":
            out.append(ch)
        else:
            out.append(_escape_char(ch))
    return "".join(out)


def python_docstring_text(text: str) -> str:
    """Text for the inside of a (non-raw) triple-quoted Python docstring.

    Backslashes are doubled and every quote escaped, so ``\"\"\"`` cannot close the
    string; the docstring shows the original text with non-ASCII as escapes.
    """
    return _printable(text).replace('"', '\\"').replace("'", "\\'")


def c_comment_text(text: str) -> str:
    """Text for the inside of a C ``/* ... */`` comment (also read by C++).

    No ``*/`` (it would end the comment) or ``/*`` (``-Wcomment``), no ``??`` (a C99
    trigraph such as ``??/`` would splice lines), no backslash at the end of a line.
    """
    out = _printable(text).replace("\\\n", "\\ \n")
    if out.endswith("\\"):
        out += " "
    while "*/" in out or "/*" in out or "??" in out:
        out = out.replace("*/", "* /").replace("/*", "/ *").replace("??", "? ?")
    return out


def c_string_literal(text: str) -> str:
    """A C string literal (quotes included) of ``text``'s UTF-8 bytes: printable ASCII
    kept but for the quote, the backslash and ``?`` (trigraphs), every other byte as a
    three-digit octal escape (which, unlike ``\\x``, cannot run into the next character)."""
    out = []
    for b in text.encode("utf-8"):
        ch = chr(b)
        out.append(ch if " " <= ch <= "~" and ch not in '"\\?' else f"\\{b:03o}")
    return '"' + "".join(out) + '"'


ESCAPERS = {"numpy": python_docstring_text, "c": c_comment_text}
