"""Shared machinery for the delimited-text formats (binding force, IMU CSV, button log).

Layout sniffing looks only at the first ``HEAD_BYTES`` of a file: header lines, column-name rows, the
delimiter (tab, semicolon or comma) and the decimal mark. The numeric body is then parsed by
``pyarrow.csv`` (compiled, multi-threaded, linear in the input; it won the comparison in
``benchmarks/io_bench.py`` against ``numpy.loadtxt`` and ``pandas.read_csv``). When pyarrow rejects the
body, a second linear pass finds the first offending line so the error can name it.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.csv as pacsv

from xcski.io.errors import CorruptFileError, DataError, LimitExceededError, ReadError

HEAD_BYTES = 65536
DEFAULT_MAX_BYTES = 1 << 30  # 1 GiB: an hour of 1 kHz 9-axis IMU CSV is ~0.4 GB
MAX_COLUMNS = 4096
_DECIMAL_COMMA = re.compile(r"^[-+]?\d+,\d+([eE][-+]?\d+)?$")


def check_size(path: Path, max_bytes: int | None) -> int:
    """File size in bytes; ReadError for missing, empty or over-limit files (checked before reading)."""
    try:
        size = os.stat(path).st_size
    except OSError as exc:
        raise ReadError(path, f"cannot open file: {exc.strerror or exc}") from None
    if not path.is_file():
        raise ReadError(path, "not a regular file")
    limit = DEFAULT_MAX_BYTES if max_bytes is None else int(max_bytes)
    if size == 0:
        raise CorruptFileError(path, "file is empty", "byte 0")
    if size > limit:
        raise LimitExceededError(path, f"file is {size} bytes, over the {limit}-byte limit for this reader")
    return size


def read_head(path: Path, n: int = HEAD_BYTES) -> bytes:
    try:
        with open(path, "rb") as fh:
            return fh.read(n)
    except OSError as exc:
        raise ReadError(path, f"cannot read file: {exc.strerror or exc}") from None


def _to_float(token: str, decimal: str) -> float | None:
    """Parse one cell; None for non-numeric. Empty cell → NaN."""
    token = token.strip()
    if not token:
        return math.nan
    if decimal == ",":
        token = token.replace(",", ".")
    try:
        return float(token)
    except ValueError:
        return None


def pick_delimiter(line: str) -> str | None:
    """Tab, then semicolon, then comma: a decimal comma only ever appears with the first two."""
    for d in ("\t", ";", ","):
        if d in line:
            return d
    return None


def split_fields(line: str, delimiter: str) -> list[str]:
    fields_ = line.split(delimiter)
    if len(fields_) > 1 and fields_[-1].strip() == "":  # trailing delimiter (LabVIEW/Excel exports)
        fields_ = fields_[:-1]
    return fields_


def numeric_fields(line: str, delimiter: str, decimal: str) -> list[float] | None:
    values = [_to_float(t, decimal) for t in split_fields(line, delimiter)]
    numbers = [v for v in values if v is not None]
    if len(numbers) < len(values) or all(math.isnan(v) for v in numbers):
        return None
    return numbers


@dataclass
class TextLayout:
    """What the first bytes of a delimited text file look like."""

    path: Path
    delimiter: str
    decimal: str
    n_fields: int
    trailing_delimiter: bool
    first_data_line: int  # 1-based line number of the first numeric row
    data_offset: int  # byte offset of that row
    header_lines: list[str] = field(default_factory=list)  # every line before the data, stripped
    name_rows: list[list[str]] = field(default_factory=list)  # header rows with n_fields cells
    name_lines: list[int] = field(default_factory=list)  # 1-based line number of each name row
    header_meta: dict[str, str] = field(default_factory=dict)  # "key: value" / "key<TAB>value" lines
    first_values: list[float] = field(default_factory=list)
    # non-numeric columns of the data rows: column → "iso_time" (ISO 8601 timestamps, read as seconds
    # since the Unix epoch) or "text" (labels such as a 'part' column, read as NaN)
    text_columns: dict[int, str] = field(default_factory=dict)

    @property
    def column_names(self) -> list[str] | None:
        return self.name_rows[-1] if self.name_rows else None


def sniff(path: Path, head: bytes | None = None) -> TextLayout:
    """Find header lines, delimiter, decimal mark and the first numeric row from the file's head."""
    if head is None:
        head = read_head(path)
    if b"\x00" in head:
        raise CorruptFileError(path, "binary content (NUL byte) in a text format", f"byte {head.index(0)}")
    start = 3 if head.startswith(b"\xef\xbb\xbf") else 0  # UTF-8 byte-order mark (Excel)
    complete = len(head) < HEAD_BYTES
    raw_lines = head[start:].split(b"\n")
    if not complete:
        raw_lines = raw_lines[:-1]  # the last piece may be cut mid-line
    offset = start
    header: list[str] = []
    for i, raw in enumerate(raw_lines):
        line = raw.decode("utf-8", errors="replace").rstrip("\r")
        stripped = line.strip()
        if stripped:
            delim = pick_delimiter(stripped)
            if delim is not None:
                cells = split_fields(stripped, delim)
                decimal = (
                    "." if delim == "," or not any(_DECIMAL_COMMA.match(c.strip()) for c in cells) else ","
                )
                values = numeric_fields(stripped, delim, decimal)
                if values is not None and len(cells) >= 2 and delim != "," and decimal == ".":
                    # the first row may hold only integers ("0;8;600"): look further for "1,25"
                    for later in raw_lines[i + 1 : i + 200]:
                        text = later.decode("utf-8", errors="replace")
                        if any(_DECIMAL_COMMA.match(c.strip()) for c in text.split(delim)):
                            decimal = ","
                            values = numeric_fields(stripped, delim, decimal)
                            break
                if values is not None and len(cells) >= 2:
                    if len(cells) > MAX_COLUMNS:
                        raise LimitExceededError(
                            path, f"{len(cells)} columns, over {MAX_COLUMNS}", f"line {i + 1}"
                        )
                    layout = TextLayout(
                        path=path,
                        delimiter=delim,
                        decimal=decimal,
                        n_fields=len(cells),
                        trailing_delimiter=stripped.rstrip().endswith(delim),
                        first_data_line=i + 1,
                        data_offset=offset,
                        header_lines=header,
                        first_values=values,
                    )
                    _classify_header(layout)
                    return layout
            if delim is not None and len(cells) >= 2:
                text_cols = _text_columns(cells, raw_lines[i + 1 : i + 3], delim, decimal)
                if text_cols is not None:
                    layout = TextLayout(
                        path=path,
                        delimiter=delim,
                        decimal=decimal,
                        n_fields=len(cells),
                        trailing_delimiter=stripped.rstrip().endswith(delim),
                        first_data_line=i + 1,
                        data_offset=offset,
                        header_lines=header,
                        first_values=[
                            math.nan if j in text_cols else float(_to_float(c, decimal) or 0.0)
                            for j, c in enumerate(cells)
                        ],
                        text_columns=text_cols,
                    )
                    _classify_header(layout)
                    return layout
        header.append(stripped)
        offset += len(raw) + 1
    where = f"line {len(raw_lines)}" if raw_lines else "byte 0"
    raise DataError(path, f"no numeric data rows found in the first {len(head)} bytes", where)


def iso_seconds(cells: list[str]) -> np.ndarray | None:
    """ISO 8601 timestamps ('2024-01-05T10:00:00.125', '... 10:00:00.125', '...Z') → s since the epoch."""
    arr = pa.array([c.strip().strip('"') for c in cells])
    for unit in (pa.timestamp("ns"), pa.timestamp("ns", tz="UTC")):
        try:
            ns = pc.cast(arr, unit).cast(pa.int64()).to_numpy(zero_copy_only=False)
        except (pa.ArrowInvalid, pa.ArrowNotImplementedError):
            continue
        return ns.astype(np.float64) / 1e9
    return None


def _text_columns(
    cells: list[str], following: list[bytes], delim: str, decimal: str
) -> dict[int, str] | None:
    """A data row with some text cells (an ISO time, a 'part' label): which columns are text, if the
    next rows have the same numeric/text pattern and at least two numeric cells; else None."""
    mask = [_to_float(c, decimal) is not None for c in cells]
    if sum(mask) < 2 or all(mask):
        return None
    for raw in following:
        nxt = split_fields(raw.decode("utf-8", errors="replace").strip(), delim)
        if len(nxt) != len(cells) or [_to_float(c, decimal) is not None for c in nxt] != mask:
            return None
    return {
        j: "iso_time" if iso_seconds([c]) is not None else "text" for j, c in enumerate(cells) if not mask[j]
    }


def _classify_header(layout: TextLayout) -> None:
    for number, line in enumerate(layout.header_lines, start=1):
        if not line:
            continue
        cells = split_fields(line, layout.delimiter)
        if len(cells) == layout.n_fields:
            layout.name_rows.append([c.strip().strip('"') for c in cells])
            layout.name_lines.append(number)
            continue
        for sep in (":", "=", "\t", ";", ","):
            if sep in line:
                key, _, value = line.lstrip("#% ").partition(sep)
                key = key.strip().lower()
                if key:
                    layout.header_meta[key] = value.strip().strip(layout.delimiter).strip()
                break


def read_numeric(layout: TextLayout) -> np.ndarray:
    """Parse the numeric body into a float64 ``(n_rows, n_fields)`` array (empty cells → NaN)."""
    path = layout.path
    n_cols = layout.n_fields + (1 if layout.trailing_delimiter else 0)
    names = [f"c{i}" for i in range(n_cols)]
    try:
        with pa.OSFile(str(path), "rb") as fh:
            fh.seek(layout.data_offset)
            table = pacsv.read_csv(
                fh,
                read_options=pacsv.ReadOptions(column_names=names, block_size=1 << 22),
                parse_options=pacsv.ParseOptions(
                    delimiter=layout.delimiter, quote_char=False, ignore_empty_lines=True
                ),
                convert_options=pacsv.ConvertOptions(
                    column_types={
                        n: pa.string() if j in layout.text_columns else pa.float64()
                        for j, n in enumerate(names)
                    },
                    decimal_point=layout.decimal,
                    strings_can_be_null=False,
                ),
            )
    except (pa.ArrowInvalid, pa.ArrowTypeError, pa.ArrowNotImplementedError) as exc:
        raise locate_bad_line(layout, str(exc)) from None
    except OSError as exc:
        raise ReadError(path, f"cannot read file: {exc}") from None
    if table.num_rows == 0:
        raise DataError(path, "no data rows", f"line {layout.first_data_line}")
    columns = [table.column(i).to_numpy(zero_copy_only=False) for i in range(layout.n_fields)]
    if layout.trailing_delimiter:
        extra = table.column(n_cols - 1)
        if extra.null_count != table.num_rows:
            raise locate_bad_line(layout, "some rows have an extra field")
    out = np.empty((table.num_rows, layout.n_fields), dtype=np.float64)
    for j, col in enumerate(columns):
        kind = layout.text_columns.get(j)
        if kind is None:
            out[:, j] = col
        elif kind == "iso_time":
            seconds = iso_seconds([str(c) for c in col])
            if seconds is None:
                raise locate_bad_line(layout, f"column {j + 1} holds ISO timestamps, then something else")
            out[:, j] = seconds
        else:
            out[:, j] = np.nan
    return out


def locate_bad_line(layout: TextLayout, detail: str) -> ReadError:
    """Second linear pass after a parse failure: name the first line that breaks the layout."""
    path = layout.path
    n_expected = layout.n_fields
    try:
        with open(path, "rb") as fh:
            fh.seek(layout.data_offset)
            for k, raw in enumerate(fh):
                lineno = layout.first_data_line + k
                line = raw.decode("utf-8", errors="replace").strip()
                if not line:
                    continue
                cells = split_fields(line, layout.delimiter)
                if len(cells) != n_expected:
                    other = pick_delimiter(line)
                    hint = (
                        f" (mixed delimiters: {other!r} here, {layout.delimiter!r} above)"
                        if other is not None and other != layout.delimiter and len(cells) == 1
                        else ""
                    )
                    return DataError(
                        path,
                        f"expected {n_expected} fields separated by {layout.delimiter!r}, "
                        f"found {len(cells)}{hint}",
                        f"line {lineno}",
                    )
                for j, cell in enumerate(cells):
                    if layout.text_columns.get(j) == "text":
                        continue
                    if layout.text_columns.get(j) == "iso_time":
                        if iso_seconds([cell]) is None:
                            return DataError(
                                path,
                                f"column {j + 1}: {cell.strip()[:40]!r} is not an ISO 8601 time",
                                f"line {lineno}",
                            )
                        continue
                    if _to_float(cell, layout.decimal) is None:
                        return DataError(
                            path,
                            f"non-numeric value {cell.strip()[:40]!r} in column {j + 1}"
                            + (" (decimal comma file)" if layout.decimal == "," else ""),
                            f"line {lineno}",
                        )
    except OSError as exc:
        return ReadError(path, f"cannot read file: {exc}")
    return DataError(path, f"unparseable numeric body: {detail[:200]}", f"line {layout.first_data_line}")


def require_finite_channels(path: Path, data: np.ndarray, names: list[str], first_line: int = 0) -> None:
    """A channel that is NaN everywhere is unusable, an infinite value is out of range: name them."""
    if data.shape[0] == 0:
        return
    inf = np.isinf(data)
    if inf.any():
        row, col = (int(v[0]) for v in np.nonzero(inf))
        where = f"line {first_line + row}, channel {names[col]}" if first_line else f"channel {names[col]}"
        raise DataError(path, "value out of range (infinite after unit conversion)", where)
    all_nan = np.isnan(data).all(axis=0)
    if all_nan.any():
        bad = [names[j] for j in np.flatnonzero(all_nan)]
        raise DataError(path, "channel has no numeric values (NaN only)", f"channel {', '.join(bad[:5])}")


def check_rate(path: Path, rate: float, where: str, lo: float = 1e-3, hi: float = 1e6) -> float:
    """Sampling rates outside [1 mHz, 1 MHz] are absurd for these devices."""
    if not math.isfinite(rate) or not lo <= rate <= hi:
        raise LimitExceededError(
            path, f"absurd sampling rate {rate!r} Hz (accepted {lo:g}..{hi:g} Hz)", where
        )
    return float(rate)


def rate_from_time(path: Path, time: np.ndarray, where: str) -> float:
    """Rate from the median sampling interval (robust to a few dropped samples)."""
    if time.size < 2:
        raise DataError(path, "need at least two samples to know the sampling rate", where)
    dt = np.diff(time)
    step = float(np.median(dt))
    if not step > 0:
        raise DataError(path, "time column does not increase", where)
    # 9 significant digits: 1/median(dt) of a 1 kHz clock gives 999.9999999999991, not 1000
    return check_rate(path, float(f"{1.0 / step:.9g}"), where)


def write_table(
    path: Path,
    header_lines: list[str],
    data: np.ndarray,
    delimiter: str = ",",
    decimal: str = ".",
    fmt: str = "%.9g",
) -> None:
    """Write header lines then the numeric rows (decimal comma supported for Excel-style exports)."""
    data = np.asarray(data, dtype=np.float64)
    with open(path, "w", encoding="utf-8", newline="\n") as fh:
        for line in header_lines:
            fh.write(line + "\n")
        if decimal == ".":
            table = pa.table({f"c{j}": data[:, j] for j in range(data.shape[1])})
            fh.flush()
            with open(path, "ab") as raw:
                pacsv.write_csv(
                    table,
                    raw,
                    write_options=pacsv.WriteOptions(
                        include_header=False, delimiter=delimiter, quoting_style="none"
                    ),
                )
            return
        row_fmt = delimiter.join([fmt] * data.shape[1])
        for row in data:
            text = row_fmt % tuple(row)
            fh.write((text.replace(".", ",") if decimal == "," else text).replace("nan", "") + "\n")
