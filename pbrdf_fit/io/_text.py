"""Line-aware reading of delimited text files: every problem is reported with file, line and column.

Readers in :mod:`pbrdf_fit.io` go through :func:`read_text` (existence, size, binary detection,
decoding) and :func:`split_rows` (comment/header lines apart, data rows tokenized with their 1-based
line numbers), then convert columns with :func:`numeric_columns`. Row-level problems are collected in a
:class:`Problems` list, which either raises one :class:`~pbrdf_fit.errors.DataError` listing them
(policy ``"raise"``, the default) or drops the offending rows with one
:class:`~pbrdf_fit.errors.DataWarning` giving the count (policy ``"drop"``).
"""

from __future__ import annotations

import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import DataError, DataWarning

__all__ = ["read_text", "split_rows", "numeric_columns", "Problems", "POLICIES", "check_policy",
           "quote", "check_path"]

POLICIES = ("raise", "drop")
MAX_LISTED = 8
MAX_QUOTED = 200  # characters of input text quoted in an error message
_CONTROL = re.compile(r"[\x00-\x08\x0e-\x1f\x7f]")


def quote(value, limit=MAX_QUOTED) -> str:
    """``repr(value)`` cut to about ``limit`` characters (error messages never echo a whole file)."""
    text = repr(value)
    if len(text) <= limit:
        return text
    return f"{text[:limit]}... (cut; {len(text)} characters)"


def check_path(path, function: str):
    """``path`` as a :class:`~pathlib.Path`; a clear TypeError for anything but str / os.PathLike."""
    if isinstance(path, Path):
        return path
    if isinstance(path, str) or (hasattr(path, "__fspath__") and not isinstance(path, bytes)):
        try:
            return Path(path)
        except TypeError:  # __fspath__ returned bytes or a non-string
            pass
    raise TypeError(f"{function}: path = {quote(path)} ({type(path).__name__}) is not a file path; "
                    f"pass a str or os.PathLike (e.g. pathlib.Path) naming the file to read")


def check_policy(on_invalid) -> str:
    if not isinstance(on_invalid, str) or on_invalid not in POLICIES:
        raise DataError(f"on_invalid = {quote(on_invalid)} is not a valid policy; valid: {POLICIES}")
    return on_invalid


def read_text(path, what="data file", max_bytes=2**31) -> str:
    """Return the text of ``path`` (UTF-8, BOM stripped) or raise a :class:`DataError` that says why not."""
    path = check_path(path, f"reading a {what}")
    try:
        if not path.exists():
            raise DataError(f"{what} {str(path)!r} does not exist")
        if not path.is_file():
            raise DataError(f"{what} {str(path)!r} is not a regular file")
        size = path.stat().st_size
    except OSError as e:  # a name too long, a permission on a parent folder
        raise DataError(f"{what} {str(path)!r} could not be accessed: {e.strerror or e}") from e
    if size == 0:
        raise DataError(f"{what} {str(path)!r} is empty (0 bytes)")
    if size > max_bytes:
        raise DataError(f"{what} {str(path)!r} is {size} bytes; at most {max_bytes} are read")
    try:
        raw = path.read_bytes()
    except OSError as e:  # permissions, a file removed meanwhile, an unreadable device
        raise DataError(f"{what} {str(path)!r} could not be read: {e.strerror or e}") from e
    nul = raw.find(b"\x00")
    if nul >= 0:
        raise DataError(f"{what} {str(path)!r} is not a text file: NUL byte at offset {nul}")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        try:
            text = raw.decode("cp1252")  # Windows lab software writes ° and µ this way
        except UnicodeDecodeError:
            raise DataError(
                f"{what} {str(path)!r} is not UTF-8 or cp1252 text: byte {raw[e.start]:#04x} at "
                f"offset {e.start}") from e
    bad = _CONTROL.search(text)
    if bad:
        raise DataError(f"{what} {str(path)!r} is not a text file: control character "
                        f"{ord(bad.group()):#04x} at character {bad.start()}")
    return text


@dataclass
class Rows:
    """Tokenized text: comment lines and data rows, each with its 1-based line number."""

    path: Path
    comments: list[tuple[int, str]]
    lines: list[int]
    cells: list[list[str]]


def split_rows(text, path, delimiter=None, comment="#", maxsplit=-1) -> Rows:
    """Split ``text`` into comment lines and data rows (``delimiter=None``: any whitespace).

    ``maxsplit`` limits the number of splits per row (the last field keeps any further delimiters).
    """
    comments, lines, cells = [], [], []
    # split on "\n" only, so that line numbers are the ones an editor shows
    for i, line in enumerate(text.split("\n"), start=1):
        s = line.strip()
        if not s:
            continue
        if comment and s.startswith(comment):
            comments.append((i, s[len(comment):].strip()))
            continue
        if delimiter is None:
            tokens = s.split(None, maxsplit)
        elif " " in s or "\t" in s:
            tokens = [t.strip() for t in s.split(delimiter, maxsplit)]
        else:
            tokens = s.split(delimiter, maxsplit)
        lines.append(i)
        cells.append(tokens)
    return Rows(Path(path), comments, lines, cells)


@dataclass
class Problems:
    """Row-level problems of one file; ``finish`` raises or drops according to the policy."""

    path: Path
    lines: np.ndarray
    on_invalid: str = "raise"
    where: str = "line"
    items: list[tuple[int, str, str]] = field(default_factory=list)  # (row index, column, reason)

    def add(self, row: int, column: str, reason: str) -> None:
        self.items.append((int(row), column, reason))

    def add_mask(self, bad: np.ndarray, column: str, reason_of) -> None:
        """Add one problem per ``True`` in ``bad``; ``reason_of(i)`` words the reason for row ``i``."""
        for i in np.flatnonzero(bad):
            self.add(i, column, reason_of(i))

    def bad_rows(self) -> np.ndarray:
        mask = np.zeros(len(self.lines), dtype=bool)
        for row, _, _ in self.items:
            mask[row] = True
        return mask

    def describe(self) -> str:
        shown = sorted(self.items)[:MAX_LISTED]
        text = "; ".join(f"{self.where} {self.lines[r]}, column {c!r}: {why}" for r, c, why in shown)
        more = len(self.items) - len(shown)
        return text + (f"; ... and {more} more" if more > 0 else "")

    def finish(self) -> np.ndarray:
        """Return the mask of rows to keep, raising or warning as the policy says."""
        keep = ~self.bad_rows()
        if not self.items:
            return keep
        n_rows = int(np.count_nonzero(~keep))
        if self.on_invalid == "raise":
            raise DataError(
                f"{str(self.path)!r}: {len(self.items)} invalid value(s) in {n_rows} row(s): "
                f"{self.describe()}. Fix the file, or pass on_invalid='drop' to drop these rows "
                f"with a warning.")
        warnings.warn(
            f"{str(self.path)!r}: dropped {n_rows} of {len(keep)} rows under on_invalid='drop': "
            f"{self.describe()}", DataWarning, stacklevel=3)
        if not keep.any():
            raise DataError(f"{str(self.path)!r}: every data row is invalid ({self.describe()})")
        return keep


def numeric_columns(rows: Rows, index: dict[str, int], problems: Problems) -> dict[str, np.ndarray]:
    """Float64 columns ``name -> values`` from token positions ``index``; bad cells become problems.

    A cell is bad when it is missing (short row), not a number, NaN or infinite. Bad cells are set to
    NaN in the returned arrays and recorded in ``problems``.
    """
    n = len(rows.cells)
    widths = np.fromiter((len(c) for c in rows.cells), dtype=np.int64, count=n)
    fast = _block(rows, index, widths)
    if fast is not None:
        return fast
    out = {}
    for name, j in index.items():
        tokens = [c[j] if j < len(c) else "" for c in rows.cells]
        values = np.array(pd.to_numeric(pd.Series(tokens, dtype=object), errors="coerce").to_numpy(
            dtype=np.float64, na_value=np.nan))  # a writable copy
        bad = ~np.isfinite(values)
        if bad.any():
            for i in np.flatnonzero(bad):
                if widths[i] <= j:
                    problems.add(i, name, f"missing value (row has {widths[i]} fields)")
                elif not tokens[i]:
                    problems.add(i, name, "empty value")
                else:
                    problems.add(i, name, f"{quote(tokens[i])} is not a finite number")
            values[bad] = np.nan
        out[name] = values
    return out


def check_widths(rows: Rows, expected: int, problems: Problems) -> None:
    """Record rows whose field count differs from ``expected`` (short rows lose data, long rows too)."""
    for i, c in enumerate(rows.cells):
        if len(c) != expected:
            problems.add(i, "<row>", f"has {len(c)} fields, expected {expected}")


def _block(rows: Rows, index: dict[str, int], widths: np.ndarray):
    """Fast path: every row complete and every selected cell a finite number (else ``None``)."""
    if not index or widths.size == 0 or widths.min() <= max(index.values()):
        return None
    cols = list(index.values())
    try:
        block = np.array([[c[j] for j in cols] for c in rows.cells], dtype=np.float64)
    except ValueError:
        return None
    if not np.isfinite(block).all():
        return None
    return {name: np.ascontiguousarray(block[:, k]) for k, name in enumerate(index)}
