"""The one decoding step of every input file (study TOML, catalog CSVs, MEF XML).

Inputs are UTF-8 text, with or without a byte-order mark. Anything else (a binary file, UTF-16
or UTF-32, Latin-1, ...) is refused with an :class:`InputError` naming the file and the place of
the first byte that is not UTF-8, rather than misread or left to end in a traceback.
"""

from __future__ import annotations

import codecs
from pathlib import Path

from fault_catalog.errors import InputError

_WIDE_BOMS = (  # longest first: the UTF-32 LE mark begins with the UTF-16 LE one
    (codecs.BOM_UTF32_LE, "UTF-32"),
    (codecs.BOM_UTF32_BE, "UTF-32"),
    (codecs.BOM_UTF16_LE, "UTF-16"),
    (codecs.BOM_UTF16_BE, "UTF-16"),
)
_SAVE_AS = "save it as UTF-8 text"


def _looks_utf16(data: bytes) -> bool:
    """Most NUL bytes on one parity: ASCII text stored as UTF-16 without a byte-order mark."""
    even, odd = data[0::2].count(0), data[1::2].count(0)
    return max(even, odd) > 0.3 * len(data) / 2 and min(even, odd) < 0.1 * max(even, odd)


def decode(data: bytes, name: str) -> str:
    """``data`` read from file ``name`` as text; InputError unless it is UTF-8."""
    for bom, kind in _WIDE_BOMS:
        if data.startswith(bom):
            raise InputError(name, 0, "", f"is {kind} text (byte-order mark); {_SAVE_AS}")
    if b"\x00" in data:
        what = "is UTF-16 text" if _looks_utf16(data) else "is a binary file (it holds NUL bytes)"
        raise InputError(name, 0, "", f"{what}, not UTF-8; {_SAVE_AS}")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        line = data.count(b"\n", 0, err.start) + 1
        column = err.start - (data.rfind(b"\n", 0, err.start) + 1) + 1
        raise InputError(
            name,
            line,
            "",
            f"is not UTF-8 text (byte 0x{data[err.start]:02x} at column {column}): "
            f"binary files and other encodings are not read; {_SAVE_AS}",
        ) from None


def read_text(path: str | Path) -> str:
    """The text of input file ``path`` (see the module docstring); InputError if unreadable."""
    name = str(path)
    try:
        data = Path(path).read_bytes()
    except OSError as err:
        raise InputError(name, 0, "", f"cannot open: {err.strerror}") from None
    return decode(data, name)
