"""Delimited text files as labs write them: the separator, the decimal mark, a preamble, a header or
none, sniffed from the file's head (each overridable), then two columns parsed by pandas' C parser.

Separators: comma, semicolon, tab, or runs of spaces (``" "`` here; LabVIEW's spreadsheet files,
whose every line starts with a tab, are read so). The decimal mark is a comma when the data cells
say so (``0,01;1,234``: the semicolon files of spreadsheets set to a comma locale). Without a header
row the columns are named by their 0-based index, and the first one is taken for the time only
when it increases evenly; else every column is a signal and the time comes from a sample rate.

Reading is O(N) in memory: only the columns wanted are parsed, and only when that fails (a
non-numeric cell, a ragged row, undecodable bytes) is the file read again as text, slowly, to say
which line and column are at fault.
"""
from __future__ import annotations

import csv
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from olident.errors import InputError, shown
from olident.io.signal import regular_file

DELIMITERS = (",", "\t", ";")
WHITESPACE = " "         # a run of spaces and tabs separates the fields
SEPARATORS = {",": ",", ";": ";", "tab": "\t", "space": WHITESPACE}    # what --sep names
MISSING = {"", "nan", "na", "n/a", "null", "none"}
# The fast reader's spelling of MISSING (pandas matches na_values exactly); other cases fall back.
NA_VALUES = sorted({v for m in MISSING for v in (m, m.upper(), m.capitalize(), m.title())} | {"NaN"})
HEAD_BYTES = 64 * 1024   # the delimiter, preamble and header are sniffed from the file's head only
HEAD_LINES = 200
SCAN_BLOCK = 1 << 22     # bytes per block when checking every row's field count
COMMENT = re.compile(r"\s*(#|%|//)")     # comment lines, skipped wherever they are in the head
_COMMA_NUMBER = re.compile(r"[+-]?(\d+,\d*|,\d+)([eE][+-]?\d+)?")
# 1,234.5 or 12,345,678 (or 1.234,5 with a decimal comma): digits in groups of three
_THOUSANDS_NUMBER = re.compile(r"[-+]?\d{1,3}([,.]\d{3})+([.,]\d*)?")
_POINT_NUMBER = re.compile(r"[+-]?(\d+\.\d*|\.\d+)([eE][+-]?\d+)?")
EVEN_SPACING = 0.02      # a first column is a time when its steps differ by at most 2 % of the median step


def sep_name(delim: str) -> str:
    return {"\t": "tab", WHITESPACE: "space"}.get(delim, delim)


def _split(line: str, delim: str) -> list[str]:
    """Fields of one line, quotes respected (a header cell "time, ms" is one field)."""
    if delim == WHITESPACE:
        return line.split()
    if '"' not in line:
        return [x.strip() for x in line.split(delim)]
    return [x.strip() for x in next(csv.reader([line], delimiter=delim, skipinitialspace=True), [""])]


def _is_number(x: str, decimal: str = ".") -> bool:
    if decimal == "," and "." not in x:
        x = x.replace(",", ".", 1)
    try:
        float(x)
        return True
    except ValueError:
        return False


@dataclass(frozen=True)
class Layout:
    """How a file's lines split: what the sniffer found or the user said."""
    delim: str
    skip: int            # lines before the header (or before the first row when there is none)
    header: bool
    decimal: str = "."
    units: int | None = None   # the 0-based line of a units row under the header (s;g), if any
    spaced_names: tuple[str, ...] | None = None   # a header aligned by runs of spaces, its names holding single ones


def _spaced_names(line: str, n: int, decimal: str) -> tuple[str, ...] | None:
    """The names of a header aligned over ``n`` columns by runs of two or more spaces (or tabs),
    each name free to hold single spaces ("Time (s)   Disp (mm)"); None when it does not split so."""
    names = tuple(x.strip() for x in re.split(r"\s{2,}|\t", line.strip()) if x.strip())
    if len(names) != n or all(_is_number(x, decimal) for x in names):
        return None
    return names


def _delim_for(lines: list[str], sep: str | None, decimal: str | None = None) -> str | None:
    """The separator of a table starting at ``lines[0]``: ``sep`` when given; else the first of
    semicolon, tab, comma, runs of spaces that splits these lines into one width of ≥ 2 fields
    (semicolon and tab before comma: a file separated by either may write decimal commas; LabVIEW's
    leading tab, an empty first field on every line, read as runs of spaces unless a name holds a
    space: then the empty first column is left out of the choice); else the first line's most
    frequent one; None for a single field."""
    if sep is not None:
        return sep if len(_split(lines[0], sep)) > 1 else None
    quoted = any('"' in ln for ln in lines)     # quoted cells ("0,01","1,5") may share the comma
    for d in (";", "\t", ",", WHITESPACE):
        if d == "," and decimal == "," and not quoted:
            continue
        w = [len(_split(ln, d)) for ln in lines]
        if w[0] > 1 and all(x == w[0] for x in w):
            if d == "\t" and all(ln.startswith("\t") for ln in lines) and \
                    not any(" " in x.strip() for ln in lines for x in ln.split("\t")):
                return WHITESPACE      # LabVIEW's leading tab before numbers and one-word names
            return d
    counts = {d: len(_split(lines[0], d)) - 1 for d in DELIMITERS if not (d == "," and decimal == "," and not quoted)}
    d = max(counts, key=counts.get)
    if counts[d]:
        return d
    return WHITESPACE if len(lines[0].split()) > 1 else None


_FIXED_COMMA = re.compile(r"\s*[+-]?\d+,(\d{2,})\s*")


def _one_comma_column(lines: list[str]) -> bool:
    """One column of decimal-comma numbers written to a fixed number of decimals (``10,006912``),
    under a one-word header or none: not two columns of integers split by a comma."""
    data = [ln for ln in lines if _FIXED_COMMA.fullmatch(ln)]
    rest = [ln for ln in lines if ln not in data]
    if len(data) < 2 or len(rest) > 1 or any("," in ln or ";" in ln or "\t" in ln for ln in rest):
        return False
    fractions = [_FIXED_COMMA.fullmatch(ln).group(1) for ln in data]
    if len({len(x) for x in fractions}) != 1:
        return False
    # two integer columns never write a leading zero; a one-word header names one column
    return bool(rest) or any(x.startswith("0") for x in fractions)


def _decimal_of(lines: list[str], delim: str) -> str:
    """A comma when data cells are written with one (``1,5``) and none with a point; else a point."""
    if delim == ",":
        return "."
    comma = point = False
    for ln in lines[:50]:
        for x in _split(ln, delim):
            comma = comma or bool(_COMMA_NUMBER.fullmatch(x))
            point = point or bool(_POINT_NUMBER.fullmatch(x))
    return "," if comma and not point else "."


def _data_like(line: str, delim: str, decimal: str, n: int) -> bool:
    fields = _split(line, delim)
    return len(fields) == n and all(_is_number(x, decimal) or x.lower() in MISSING for x in fields)


def sniff(lines: list[str], skip_rows: int | None = None, sep: str | None = None, decimal: str | None = None,
          header: bool | None = None) -> Layout:
    """Separator, lines to skip, whether a header row follows them, and the decimal mark: found from
    the head's ``lines``; each of ``skip_rows``, ``sep``, ``decimal``, ``header`` given overrides."""
    if skip_rows is not None and skip_rows >= len(lines):
        raise InputError(f"skip_rows {skip_rows} skips the whole file ({len(lines)} lines)")
    first = skip_rows if skip_rows is not None else 0
    rows = [i for i in range(first, len(lines)) if lines[i].strip() and not COMMENT.match(lines[i])]
    if not rows:
        raise InputError("no table found: every line of the file's head is blank or a comment")

    def layout_at(k):       # the table starting at the k-th of ``rows``
        group = [lines[i] for i in rows[k:k + 5]]
        if sep is None and decimal is None and _one_comma_column([lines[i] for i in rows[k:k + 50]]):
            return WHITESPACE, ",", 1    # one column of decimal-comma numbers
        d = _delim_for(group, sep, decimal) or next(
            (x for x in (_delim_for([g], sep, decimal) for g in group[1:]) if x), None)
        d = d or sep or WHITESPACE       # one column: a signal alone (its time from a sample rate)
        dec = decimal or _decimal_of(group[1:] or group, d)
        return d, dec, len(_split(group[0], d))

    k = 0
    d, dec, n = layout_at(0)
    below = [lines[i] for i in rows[1:11]]
    # a table from the first line: numeric rows of its width below it (a bad cell among them is
    # reported later; lines of text of that width are a preamble's, "Lab: XYZ", "Operator: Bob, Alice")
    whole = bool(below) and sum(_data_like(x, d, dec, n) for x in below) >= 0.8 * len(below) and \
        (n > 1 or header is not False)
    if skip_rows is None and not whole and not _data_like(lines[rows[0]], d, dec, n):
        # a preamble: the table starts at the first line whose next lines are numeric rows of its
        # width (with --no-header, at the first such numeric row itself)
        for j in range(min(len(rows), 30)):
            dj, decj, m = layout_at(j)
            nxt = [lines[i] for i in rows[j + 1:j + 4]]
            if nxt and all(_data_like(x, dj, decj, m) for x in nxt) and \
                    (header is not False or _data_like(lines[rows[j]], dj, decj, m)):
                k, d, dec, n = j, dj, decj, m
                break
        # a space-aligned header whose names hold spaces splits into more fields than the rows:
        # it is the line just above them, read by runs of two or more spaces
        if k > 0 and d == WHITESPACE and header is not False:
            names = _spaced_names(lines[rows[k - 1]], n, dec)
            if names is not None:
                start = rows[k - 1]
                return Layout(d, start, True, dec, None, names)
    if dec == d and not any('"' in ln for ln in lines[:50]):   # quoted cells ("0,01","1,5") may share it
        raise InputError(f"the separator and the decimal mark cannot both be {shown(d)}")
    start = rows[k] if skip_rows is None else skip_rows
    is_header = header if header is not None else not all(_is_number(x, dec) for x in _split(lines[start], d))
    return Layout(d, start, is_header, dec, _units_row(lines, rows, start, d, dec) if is_header else None)


def _units_row(lines: list[str], rows: list[int], start: int, d: str, dec: str) -> int | None:
    """The line of a units row under the header (``s;g``, ``[s]\t[mm]``): as wide as the header,
    short words only, numeric rows under it. None when there is none."""
    after = [i for i in rows if i > start][:4]
    if len(after) < 2:
        return None
    n = len(_split(lines[start], d))
    cells = _split(lines[after[0]], d)
    if len(cells) != n or any(_is_number(x, dec) for x in cells) or not all(len(x) <= 12 for x in cells) \
            or not any(cells):
        return None
    return after[0] if all(_data_like(lines[i], d, dec, n) for i in after[1:]) else None


@dataclass(frozen=True)
class Table:
    """A delimited file as sniffed from its head: where the rows start, how they split, their columns."""
    path: Path
    delim: str
    skip: int                  # lines before the header (or before the first row when there is none)
    header: bool
    columns: tuple[str, ...]
    first_line: int            # 1-based line of the first data row
    warnings: tuple[str, ...] = ()
    decimal: str = "."
    first_is_time: bool | None = None   # headerless: does the first column increase evenly (in the head)?
    keep_blank: bool = False   # blank lines are rows (empty cells): with a sample rate each line is a sample time
    units: int | None = None   # the line of a units row under the header, left out of the rows
    spaced_names: bool = False  # the header is split by runs of spaces: pandas skips it, the names are ours

    @property
    def pandas_header(self) -> int | None:
        """pandas.read_csv's ``header``: the row of names, or None when there is none for it to read."""
        return 0 if self.header and not self.spaced_names else None


def _head(path: Path, skip_rows: int | None) -> list[str]:
    """The file's first lines: about HEAD_BYTES of them, HEAD_LINES at most (past ``skip_rows``), not the rest.

    Blank lines do not count until a line with text is seen, so an empty file reads to its end.
    """
    need = HEAD_LINES if skip_rows is None else skip_rows + HEAD_LINES
    least = 40 if skip_rows is None else skip_rows + 40   # sniff looks at 34 lines at most
    lines: list[str] = []
    size, text = 0, False
    try:
        with path.open(encoding="utf-8-sig", errors="strict", newline=None) as f:
            for ln in f:
                lines.append(ln.rstrip("\n"))
                size += len(ln)
                text = text or bool(ln.strip())
                if text and (len(lines) >= need or (size >= HEAD_BYTES and len(lines) >= least)):
                    break
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a text file (undecodable bytes)") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror})") from None
    return lines


def pandas_args(table_or_layout) -> dict:
    """pandas.read_csv's arguments for a sniffed file (also the chunked reader of long logs)."""
    d = table_or_layout.delim
    units = getattr(table_or_layout, "units", None)
    skip = table_or_layout.skip
    if getattr(table_or_layout, "spaced_names", None):   # its names are split by olident, not pandas
        skip += 1
    kw = dict(skiprows=[*range(skip), units] if units is not None else skip, keep_default_na=False,
              skip_blank_lines=not getattr(table_or_layout, "keep_blank", False), engine="c",
              encoding="utf-8", decimal=table_or_layout.decimal, comment=None)
    if table_or_layout.decimal == ",":   # a decimal comma's thousands mark is the point (1.234,5): never a decimal point
        kw.update(thousands=".")
    if d == WHITESPACE:
        kw.update(sep=r"\s+")
    else:
        kw.update(sep=d, skipinitialspace=True)
    return kw


def _pandas_errors(path: Path, call):
    try:
        return call()
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a text file (undecodable bytes)") from None
    except pd.errors.ParserError as exc:
        raise InputError(f"{path}: malformed table ({str(exc).strip()[:300]})") from None
    except pd.errors.EmptyDataError:
        raise InputError(f"{path}: no data rows") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror})") from None


def _first_is_time(lines: list[str], layout: Layout) -> bool:
    """Headerless, several columns: does the first column increase, in steps equal to 2 %?"""
    vals = []
    for ln in lines[layout.skip:]:
        if not ln.strip() or COMMENT.match(ln):
            continue
        f = _split(ln, layout.delim)
        if len(f) < 2 or not _is_number(f[0], layout.decimal):
            continue
        vals.append(float(f[0].replace(",", ".") if layout.decimal == "," else f[0]))
    if len(vals) < 3:
        return False
    d = np.diff(vals)
    med = float(np.median(d))
    return bool(np.all(d > 0) and np.max(np.abs(d - med)) <= EVEN_SPACING * med)


def open_table(path: Path, skip_rows: int | None = None, sep: str | None = None, decimal: str | None = None,
               header: bool | None = None) -> Table:
    """Sniff a delimited file from its head: separator, decimal mark, preamble, header and column
    names; no rows are read. ``sep`` (``,`` ``;`` ``\\t`` or ``" "`` for runs of spaces), ``decimal``
    and ``header`` override what the head suggests."""
    path = regular_file(Path(path))
    lines = _head(path, skip_rows)
    if not any(ln.strip() for ln in lines):
        raise InputError(f"{path}: the file is empty")
    try:
        lay = sniff(lines, skip_rows, sep, decimal, header)
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None
    kw = pandas_args(lay)
    if lay.spaced_names:
        columns = lay.spaced_names
    elif lay.header:   # pandas names the columns, as the full read would (quotes, duplicates as a.1)
        names = _pandas_errors(path, lambda: pd.read_csv(path, header=0, nrows=0, dtype=str, **kw)).columns
        columns = tuple(str(c).strip() for c in names)
    else:
        width = _pandas_errors(path, lambda: pd.read_csv(path, header=None, nrows=1, dtype=str, **kw)).shape[1]
        columns = tuple(str(i) for i in range(width))
    warnings = []
    first = lay.skip + (2 if lay.header else 1)
    if lay.units is not None:    # the units into the names, as "Time [s]": the time unit is read from there
        units = _split(lines[lay.units], lay.delim)
        columns = tuple(f"{c} [{u.strip('[]() ')}]" if u.strip("[]() ") else c for c, u in zip(columns, units))
        first += 1
        warnings.append(f"{path}: line {lay.units + 1} read as the columns' units ({', '.join(units)})")
    if lay.skip and skip_rows is None:
        warnings.append(f"{path}: skipped {lay.skip} preamble line(s)")
    if lay.decimal == "," and decimal is None:
        warnings.append(f"{path}: read with a decimal comma (separator {sep_name(lay.delim)!r}), as its cells are written")
    first_is_time = None if lay.header or len(columns) < 2 else _first_is_time(lines, lay)
    return Table(path, lay.delim, lay.skip, lay.header, columns, first, tuple(warnings), lay.decimal,
                 first_is_time, units=lay.units, spaced_names=lay.spaced_names is not None)


def read_strings(table: Table) -> pd.DataFrame:
    """Every cell of the file as text (the slow reader, for exact error messages)."""
    frame = _pandas_errors(table.path, lambda: pd.read_csv(
        table.path, header=table.pandas_header, dtype=str, **pandas_args(table)))
    if not table.header:
        frame.columns = [str(i) for i in range(frame.shape[1])]
    elif table.spaced_names and frame.shape[1] == len(table.columns):
        frame.columns = list(table.columns)
    frame.columns = [str(c).strip() for c in frame.columns]
    if table.units is not None and frame.shape[1] == len(table.columns):
        frame.columns = list(table.columns)      # the names with their units, as the table says them
    return frame


def _scan_rows(table: Table) -> tuple[int | None, bool]:
    """(most fields in a data row, whether the file holds quotes), in blocks; None when it cannot tell.

    The C parser does not check the width of rows when it reads selected columns only, so this does:
    a row wider than the header is refused by the slow reader with its line number. Runs of spaces
    cannot be counted byte by byte: such a file is read whole, and pandas checks every row's width.
    """
    if table.delim == WHITESPACE:
        return None, True
    d, widest, line, carry = ord(table.delim), 0, 0, b""
    first = table.skip + (1 if table.header else 0)   # 0-based index of the first data line
    with table.path.open("rb") as f:
        while True:
            block = f.read(SCAN_BLOCK)
            if not block:
                break
            if b'"' in block:
                return None, True      # a quoted field may hold a delimiter or a line break
            block = carry + block
            cut = block.rfind(b"\n") + 1
            if cut == 0:
                if len(block) > SCAN_BLOCK:
                    return None, False  # a line longer than a block (or \r line ends): let pandas judge
                carry = block
                continue
            carry, block = block[cut:], block[:cut]
            a = np.frombuffer(block, np.uint8)
            nl = np.flatnonzero(a == 10)
            counts = np.diff(np.searchsorted(np.flatnonzero(a == d), nl), prepend=0)
            lo = first - line
            if lo < counts.size:
                widest = max(widest, int(counts[max(lo, 0):].max()) + 1)
            line += nl.size
            if widest > len(table.columns):
                return widest, False
    if carry and line >= first:
        widest = max(widest, carry.count(table.delim.encode()) + 1)
    return widest, False


def read_fast(table: Table, wanted: list[int]) -> list[np.ndarray] | None:
    """The columns ``wanted`` (indices) as float64 by pandas' C parser, in that order, or None when
    the slow reader must judge (a non-numeric cell, a ragged row, undecodable bytes)."""
    widest, whole = _scan_rows(table)
    if not whole and (widest is None or widest > len(table.columns)):
        return None
    kw = pandas_args(table)
    kw.update(header=table.pandas_header, dtype="float64", na_values=NA_VALUES)
    try:
        if whole:   # all columns, so that the parser checks every row's width itself
            frame = pd.read_csv(table.path, **kw)
            if frame.shape[1] != len(table.columns):
                return None
            pos = list(wanted)
        else:        # the wanted columns only; the frame keeps them in file order
            order = sorted(set(wanted))
            frame = pd.read_csv(table.path, usecols=order, **kw)
            pos = [order.index(i) for i in wanted]
    except (ValueError, pd.errors.ParserError, pd.errors.EmptyDataError, OSError):
        return None
    # copies: pandas hands out read-only views, and the caller owns what it gets
    return [np.array(frame.iloc[:, i].to_numpy(float)) for i in pos]


def numeric(frame: pd.DataFrame, col: str, label: str, table: Table) -> np.ndarray:
    """One column of the slow reader's text as numbers, or the cells that are not, with their lines."""
    raw = frame[col].astype(str).str.strip()
    missing = raw.str.lower().isin(MISSING)
    text = raw.str.replace(".", "", regex=False).str.replace(",", ".", n=1, regex=False) \
        if table.decimal == "," else raw
    vals = pd.to_numeric(text.where(~missing), errors="coerce")
    bad = vals.isna() & ~missing
    if bad.any():
        idx = np.flatnonzero(bad.to_numpy())
        cells = ", ".join(f"line {table.first_line + i}: {shown(raw.iloc[i])}" for i in idx[:5])
        more = f" and {idx.size - 5:,} more" if idx.size > 5 else ""
        hint = ""
        if table.decimal == "." and all(_COMMA_NUMBER.fullmatch(raw.iloc[i]) for i in idx[:5]):
            hint = "; these are numbers with a decimal comma: give --decimal , (and --sep if the separator is not found)"
        elif all(_THOUSANDS_NUMBER.fullmatch(raw.iloc[i]) for i in idx[:5]):
            mark = "," if table.decimal == "." else "."
            hint = (f"; these numbers hold a thousands separator ({mark!r} between groups of three digits), which "
                    "olident does not read: write the numbers without it")
        raise InputError(f"{label}: column {shown(col)} holds non-numeric values ({cells}{more}){hint}")
    return vals.to_numpy(float)


def count_rows(path: Path, stop_after: int | None = None, block: int = 1 << 20) -> int:
    """Lines a text file holds, counted in blocks of ``block`` bytes before it is parsed (memory O(1));
    counting stops once past ``stop_after`` (so a hostile file costs at most that many rows' reading).

    Exact, not extrapolated from the head: a file whose first kilobytes are one long line would
    otherwise hide a hundred million short rows behind it. A file with bare CR line ends counts those.
    """
    nl = cr = 0
    last = b""
    with Path(path).open("rb") as f:
        while chunk := f.read(block):
            nl += chunk.count(b"\n")
            cr += chunk.count(b"\r")
            last = chunk[-1:]
            if stop_after is not None and max(nl, cr) > stop_after:
                break
    rows = nl if nl else cr
    return rows + (1 if last not in (b"", b"\n", b"\r") else 0)   # a last row without its line end
