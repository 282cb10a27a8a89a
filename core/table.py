"""Delimited numeric tables (CSV, TSV, whitespace) with ``file:line`` errors.

One parser for every text reader: the demonstration CSV of docs/formats.md
(``core.trajectory.read_csv``), logs with other column names, TUM/KITTI pose files and the data
rows of an OptiTrack Motive export. ``read_table`` splits off the header; ``Table.numbers``
converts the columns a reader needs. Numbers are parsed by NumPy's C reader (``np.loadtxt``);
only when that fails (text in a cell, a ragged row, quotes, blank lines) does a Python pass
find the first bad cell and name its line, or fill the gaps.

Empty cells and ``nan`` are NaN (a gap to the trajectory readers); blank rows (every cell
empty) are skipped; lines are counted from 1, the header included, as a text editor does.
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tacit.core.errors import InputError

WHITESPACE = None  # ``delimiter`` value: runs of spaces and tabs separate the cells


def read_text_file(path: str | os.PathLike, kind: str = "CSV") -> str:
    """The text of ``path`` (UTF-8, a leading BOM dropped, as Excel writes it).

    Missing, unreadable or non-UTF-8 files are ``InputError`` naming the file (``kind`` says
    what was expected: "not a UTF-8 CSV file").
    """
    path = Path(path)
    try:
        handle = open(path, newline="", encoding="utf-8-sig")
    except FileNotFoundError as err:
        raise InputError("file not found", str(path)) from err
    except IsADirectoryError as err:
        raise InputError(f"expected a {kind} file, got a folder", str(path)) from err
    except OSError as err:
        raise InputError(f"cannot open ({err.strerror})", str(path)) from err
    with handle:
        try:
            return handle.read()
        except UnicodeDecodeError as err:
            raise InputError(f"not a UTF-8 {kind} file ({err})", f"{path}:1") from err


def sniff_delimiter(line: str) -> str | None:
    """The delimiter of a header or data line: comma, tab, semicolon, else whitespace."""
    for delimiter in (",", "\t", ";"):
        if delimiter in line:
            return delimiter
    return WHITESPACE


def split_line(line: str, delimiter: str | None) -> list[str]:
    """The stripped cells of one line (CSV quoting understood for real delimiters)."""
    if delimiter is WHITESPACE:
        return line.split()
    return [c.strip() for c in next(csv.reader([line], delimiter=delimiter), [])]


def is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


@dataclass
class Table:
    """The data rows of a delimited text file, below its header.

    path: the file (for messages). names: the header cells, stripped (None: no header).
    first_line: the file line of the first text line after the header (1-based).
    delimiter: ``","``, ``"\\t"``, ``";"`` or ``WHITESPACE``. comment: lines starting with it
    (after blanks) are skipped, as blank lines are.
    """

    path: Path
    names: list[str] | None
    first_line: int
    delimiter: str | None
    body: str = field(repr=False)
    comment: str | None = None
    from_file: bool = False  # ``body`` is the file's text from ``first_line`` on, unchanged
    _rows: tuple[list[list[str]], list[int]] | None = field(default=None, repr=False)

    @property
    def width(self) -> int:
        """Cells per row: the header's, else the first data row's."""
        if self.names is not None:
            return len(self.names)
        rows, _ = self._split()
        return len(rows[0]) if rows else 0

    def numbers(
        self, indices: Sequence[int], labels: Sequence[str]
    ) -> tuple[np.ndarray, Sequence[int]]:
        """Columns ``indices`` (0-based) as floats (N, k), and each row's file line (N,).

        Empty cells are NaN; the first cell that is not a number raises ``InputError``
        ``"{file}:{line}: column '{label}': expected a number, got 'abc'"``.
        """
        indices = list(indices)
        fast = self._fast(indices)
        if fast is not None:
            return fast
        rows, lines = self._split()
        out = np.empty((len(rows), len(indices)))
        for j, (index, label) in enumerate(zip(indices, labels, strict=True)):
            values = [r[index] if index < len(r) else "" for r in rows]
            out[:, j] = _parse_column(values, lines, label, self.path)
        return out, lines

    # ----- fast path: NumPy's C reader -----------------------------------------------------
    def _fast(self, indices: list[int]) -> tuple[np.ndarray, np.ndarray] | None:
        """``np.loadtxt`` on the whole body; None when any row needs the careful path
        (quotes, comments, text in a used cell, ragged or blank rows)."""
        body, d = self.body, self.delimiter
        if not body.strip() or '"' in body:
            return None
        if self.comment and self.comment in body:
            return None
        source = None
        if d is not WHITESPACE and (d + d in body or f"\n{d}" in body or f"{d}\n" in body):
            # empty cells -> "nan" (two passes: ",,," holds two empty cells)
            body = "\n" + body.rstrip("\n") + "\n"
            body = body.replace(f"\n{d}", f"\nnan{d}").replace(f"{d}\n", f"{d}nan\n")
            body = body.replace(f"{d}{d}", f"{d}nan{d}").replace(f"{d}{d}", f"{d}nan{d}")
            body = body[1:]
        elif self.from_file:
            source = self.path  # NumPy reads the file itself: no copy of a large text
        try:
            data = np.loadtxt(
                io.StringIO(body) if source is None else source,
                delimiter=d,
                usecols=indices,
                ndmin=2,
                comments=None,
                skiprows=0 if source is None else self.first_line - 1,
                encoding="utf-8-sig",
            )
        except (ValueError, UnicodeDecodeError):
            return None  # text in a cell or a ragged row: find it the careful way
        n = len(data)
        n_lines = body.count("\n") + (not body.endswith("\n"))
        if n != n_lines or np.isnan(data).all(axis=1).any():
            return None  # loadtxt skipped blank lines, or a row may be all blank
        return data.reshape(n, len(indices)), np.arange(self.first_line, self.first_line + n)

    # ----- careful path --------------------------------------------------------------------
    def _split(self) -> tuple[list[list[str]], list[int]]:
        """Every non-blank data row's cells and file line."""
        if self._rows is not None:
            return self._rows
        rows, lines = [], []
        comment = self.comment
        if self.delimiter is WHITESPACE:
            for k, line in enumerate(self.body.splitlines()):
                cells = line.split()
                if not cells or (comment and cells[0].startswith(comment)):
                    continue
                rows.append(cells)
                lines.append(self.first_line + k)
        else:
            reader = csv.reader(io.StringIO(self.body, newline=""), delimiter=self.delimiter)
            try:
                for row in reader:
                    if not row or all(not cell.strip() for cell in row):
                        continue
                    if comment and row[0].lstrip().startswith(comment):
                        continue
                    rows.append(row)
                    lines.append(self.first_line + reader.line_num - 1)
            except csv.Error as err:
                line = self.first_line + reader.line_num - 1
                raise InputError(
                    f"not a readable delimited text file ({err})", f"{self.path}:{line}"
                ) from err
        self._rows = (rows, lines)
        return self._rows


def _parse_column(values: list[str], lines: list[int], name: str, path: Path) -> np.ndarray:
    """Floats from strings; empty -> NaN; the first non-numeric cell raises with file:line."""
    try:
        return np.asarray(values, dtype=float)
    except ValueError:
        pass  # empty cells (gaps) or text: clean up, then locate any bad cell
    cleaned = [v.strip() or "nan" for v in values]
    try:
        return np.asarray(cleaned, dtype=float)
    except ValueError:
        for value, line in zip(cleaned, lines, strict=True):
            try:
                float(value)
            except ValueError:
                raise InputError(
                    f"column '{name}': expected a number, got {value!r}", f"{path}:{line}"
                ) from None
        raise


def read_table(
    path: str | os.PathLike,
    delimiter: str | None | type = ...,
    header: bool | None = True,
    comment: str | None = None,
    skip_lines: int = 0,
    text: str | None = None,
) -> Table:
    """Split a delimited text file into its header and its data rows.

    delimiter: a character, ``WHITESPACE``, or ``...`` to take it from the header line.
    header: True (the first line that is not blank or a comment is the header), False (no
    header), None (a header when that line holds a cell that is not a number).
    comment: a prefix of lines to skip (``"#"`` for TUM files). skip_lines: lines above the
    table (metadata rows of an export). text: the file's text when already read (as
    ``read_text_file`` returns it).
    """
    path = Path(path)
    from_file = True  # the body is the file's own text (NumPy may read the file itself)
    if text is None:
        text = read_text_file(path)
    if "\r" in text:
        text, from_file = text.replace("\r\n", "\n"), False
    start, line = 0, 1  # offset and file line of the line being looked at
    for _ in range(skip_lines):
        end = text.find("\n", start)
        start, line = (len(text), line) if end < 0 else (end + 1, line + 1)
    while start < len(text):
        end = text.find("\n", start)
        end = len(text) if end < 0 else end
        stripped = text[start:end].strip()
        if stripped and not (comment and stripped.startswith(comment)):
            break
        start, line = end + 1, line + 1
    else:
        return Table(path, None, line, ",", "", comment)
    first = text[start:end]
    if delimiter is ...:
        delimiter = sniff_delimiter(first)
    cells = split_line(first, delimiter)
    if header is None:
        header = any(not is_number(c) for c in cells if c)
    if header:
        return Table(path, cells, line + 1, delimiter, text[end + 1 :], comment, from_file)
    return Table(path, None, line, delimiter, text[start:], comment, from_file)
