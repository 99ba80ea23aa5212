"""Java ``.properties`` files, as Sweet Home 3D writes its furniture catalogs.

Why a parser of our own: the catalogs are Java properties (ISO-8859-1 bytes with
``\\uXXXX`` escapes, ``=``, ``:`` or blank as the separator, backslash line
continuations, ``#`` / ``!`` comments) and Python's ``configparser`` reads none of that
faithfully. Each piece of furniture is a group of keys ``name#N``, ``model#N``, ...
sharing the index ``N``; :func:`indexed` gathers them.
"""

from __future__ import annotations

import re

from compassnav.sim.assets.errors import AssetError

_SIMPLE_ESCAPES = {"t": "\t", "n": "\n", "r": "\r", "f": "\f"}
_INDEXED_KEY = re.compile(r"^(?P<field>[^#]+)#(?P<index>[0-9]+)$")


def _logical_lines(text: str) -> list[tuple[int, str]]:
    """Join continuation lines (an odd number of trailing backslashes); keep the number
    of the first physical line for error messages. Comment and blank lines are dropped."""
    out: list[tuple[int, str]] = []
    pending: str | None = None
    start = 0
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.lstrip(" \t\f")  # Java strips leading blanks of every natural line
        if pending is None:
            if not line or line[0] in "#!":
                continue
            start = number
        trailing = len(line) - len(line.rstrip("\\"))
        if trailing % 2 == 1:
            pending = (pending or "") + line[:-1]
            continue
        out.append((start, (pending or "") + line))
        pending = None
    if pending is not None:  # a continuation at end of file ends the value (as Java does)
        out.append((start, pending))
    return out


def _unescape(chars: str, source: str, line: int) -> str:
    if "\\" not in chars:  # most keys and values: nothing to undo
        return chars
    out: list[str] = []
    i = 0
    while i < len(chars):
        c = chars[i]
        if c != "\\":
            out.append(c)
            i += 1
            continue
        if i + 1 >= len(chars):
            i += 1
            continue
        e = chars[i + 1]
        if e == "u":
            digits = chars[i + 2 : i + 6]
            if len(digits) != 4 or not all(d in "0123456789abcdefABCDEF" for d in digits):
                raise AssetError(source, f"line {line}: malformed \\uxxxx escape {chars[i:i + 6]!r}")
            out.append(chr(int(digits, 16)))
            i += 6
        else:
            out.append(_SIMPLE_ESCAPES.get(e, e))
            i += 2
    return "".join(out)


def _split(line: str) -> tuple[str, str]:
    """Key ends at the first unescaped ``=``, ``:`` or blank; then blanks, at most one
    ``=`` / ``:``, and blanks again separate it from the value."""
    i = 0
    while i < len(line):
        c = line[i]
        if c == "\\":
            i += 2
            continue
        if c in "=: \t\f":
            break
        i += 1
    key, rest = line[:i], line[i:]
    rest = rest.lstrip(" \t\f")
    if rest[:1] in ("=", ":"):
        rest = rest[1:].lstrip(" \t\f")
    return key, rest


def parse_properties(data: bytes, source: str) -> dict[str, str]:
    """Keys to values of a ``.properties`` file's bytes; ``source`` names it in errors.

    Later duplicates win, as in ``java.util.Properties.load``.
    """
    text = data.decode("latin-1")  # Properties.load(InputStream) is ISO-8859-1 by definition
    props: dict[str, str] = {}
    for number, line in _logical_lines(text):
        key, value = _split(line)
        props[_unescape(key, source, number)] = _unescape(value, source, number)
    return props


def indexed(props: dict[str, str]) -> dict[int, dict[str, str]]:
    """Group ``field#N`` keys by ``N``: ``{N: {field: value}}``, in increasing ``N``.

    Keys without an index (the catalog's own ``name``, ``license``, ...) are left out.
    """
    groups: dict[int, dict[str, str]] = {}
    for key, value in props.items():
        m = _INDEXED_KEY.match(key)
        if m:
            groups.setdefault(int(m["index"]), {})[m["field"]] = value
    return dict(sorted(groups.items()))
