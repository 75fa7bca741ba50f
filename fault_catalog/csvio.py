"""Reading CSV inputs row by row with errors that name file, line and column.

Line numbers are the physical lines of the file (the header is line 1), so an engineer can
jump to the cell. Empty cells are ``""``; helpers turn them into typed values or raise.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Iterator, Sequence
from pathlib import Path

from fault_catalog.errors import InputError
from fault_catalog.textfile import read_text


class Row:
    """One CSV data row: its cells by column name and its place in the file."""

    def __init__(self, file: str, line: int, cells: dict[str, str]):
        self.file, self.line, self.cells = file, line, cells

    def error(self, column: str, message: str) -> InputError:
        return InputError(self.file, self.line, column, message)

    def text(self, column: str, required: bool = True) -> str:
        value = (self.cells.get(column) or "").strip()
        if required and not value:
            raise self.error(column, "is empty")
        return value

    def number(
        self,
        column: str,
        lo: float | None = None,
        hi: float | None = None,
        default: float | None = None,
    ) -> float:
        """A finite float in [lo, hi]; ``default`` when the cell is empty (else an error)."""
        raw = self.text(column, required=default is None)
        if not raw:
            return default
        try:
            value = float(raw)
        except ValueError:
            raise self.error(column, f"{raw!r} is not a number") from None
        if not math.isfinite(value):
            raise self.error(column, f"{raw!r} is not a finite number")
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            rng = f"[{'-inf' if lo is None else f'{lo:g}'}, {'inf' if hi is None else f'{hi:g}'}]"
            raise self.error(column, f"{raw!r} is outside {rng}")
        return value

    def boolean(self, column: str, default: bool = False) -> bool:
        raw = self.text(column, required=False).lower()
        if not raw:
            return default
        if raw in ("true", "1", "yes", "y"):
            return True
        if raw in ("false", "0", "no", "n"):
            return False
        raise self.error(column, f"{raw!r} is not a boolean (true/false)")


def read_rows(
    path: str | Path, columns: Sequence[str], optional: Sequence[str] = ()
) -> Iterator[Row]:
    """Rows of a CSV file whose header must hold ``columns`` (any order; extra columns are
    an error so that a typo in a header is not silently ignored)."""
    name = str(path)
    with io.StringIO(read_text(path), newline="") as handle:
        reader = csv.reader(handle)
        try:
            header = [h.strip() for h in next(reader)]
        except StopIteration:
            raise InputError(name, 1, "", "empty file (expected a header row)") from None
        except csv.Error as err:
            raise InputError(name, 1, "", f"malformed CSV: {err}") from None
        missing = [c for c in columns if c not in header]
        if missing:
            raise InputError(name, 1, missing[0], "missing column in the header")
        known = set(columns) | set(optional)
        for h in header:
            if h not in known:
                raise InputError(name, 1, h, f"unknown column (expected: {', '.join(columns)})")
        if len(set(header)) != len(header):
            dup = next(h for h in header if header.count(h) > 1)
            raise InputError(name, 1, dup, "column appears twice")
        while True:
            try:
                cells = next(reader)
            except StopIteration:
                return
            except csv.Error as err:
                raise InputError(name, reader.line_num, "", f"malformed CSV: {err}") from None
            if not any(c.strip() for c in cells):
                continue
            if len(cells) != len(header):
                raise InputError(
                    name,
                    reader.line_num,
                    "",
                    f"{len(cells)} cells where the header has {len(header)}",
                )
            yield Row(name, reader.line_num, dict(zip(header, cells)))
