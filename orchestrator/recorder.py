"""Recording of published values, streamed to a columnar results file.

`Recorder` copies one row per recorded tick from the master's value bus into a
fixed buffer of `chunk_rows` rows (in batches: the whole bus per tick, one
memmove, the columns and times picked out per chunk); each full buffer goes to its `sink` as one
chunk as soon as it is full (the one ending at the planned stop, like every run's last
rows, when the recorder is closed, after the stepping loop), so its memory does not grow with the stop time
(tests/orchestrator/test_recorder.py::test_memory_does_not_grow_with_the_stop_time).
Without a sink it keeps every row in memory (the HIL path, which hands its
columns to `write_timeseries` at the end).

The results file is ``timeseries.parquet`` (Apache Parquet via pyarrow): every
column is float64 exactly as on the bus (Integer and Boolean columns too, so a
NaN published at t0 by another engine survives), one row group per chunk,
byte-stream-split encoding + zstd (15 % smaller than plain zstd on the Table I
signals, 3.8 times smaller than the CSV: bench/campaign/bench_campaign.py
storage, bench/RESULTS.md), page CRCs written and verified on reading (a
corrupted page is an error, never a wrong number: test_recorder.py), and the metadata
in the file: per column its unit and FMI type, and the run's `metadata` (the
resolved scenario name, seeds, FMU checksums) under the key ``cfmmr``. The file
is written as ``timeseries.parquet.part`` and renamed when closed, so a
``timeseries.parquet`` is always complete and readable.

Why Parquet: columnar (metrics read 19 of ~70 columns without touching the
others), compressed, written in row groups as the run goes, readable by pandas,
polars, DuckDB, Spark and R without cfmmr, and pyarrow is a well-kept wheel on
every platform we run on.

`read_timeseries(run_dir)` is the one reader every tool uses (plot, metrics,
campaign tables, tests); it also reads the ``timeseries.csv`` of older run
folders. `export_csv` writes the FMI cross-check style CSV from the file
(comma separated, header names quoted exactly as in the modelDescription
prefixed by the instance, time first, Booleans and Integers as integers,
shortest round-trip floats, so the CSV holds the recorded values bit for bit).
"""
from __future__ import annotations

import csv
import ctypes
import json
import math
import os
import threading
from pathlib import Path
from typing import Any, Callable, Iterator, Mapping, Sequence

import numpy as np

from .fmi3.types import INTEGER_TYPES

_memmove = ctypes.memmove
#: rows staged before their columns are picked out together (`Recorder`)
BATCH = 64

#: file names inside a run folder
TIMESERIES = "timeseries.parquet"
TIMESERIES_CSV = "timeseries.csv"
#: version of the layout below (schema metadata "cfmmr.format")
FORMAT_VERSION = 1
#: default buffer of one chunk [bytes]: about this many bytes of rows before a write
CHUNK_BYTES = 1 << 20

#: FMI types recorded as text (the bus carries them as tokens: orchestrator/fmi3/opaque.py)
TEXT_TYPES = ("String", "Binary")


# --------------------------------------------------------------------------- #
# Writing                                                                      #
# --------------------------------------------------------------------------- #

class ParquetSink:
    """A timeseries.parquet written one chunk (one row group) at a time.

    columns: recorded names ("inst.var"; "time" is added first); types: FMI type
    of each column (default Real); units: unit of each column (time is "s");
    metadata: JSON-able data stored in the file under "cfmmr". A column of a
    TEXT_TYPES type is a Parquet string column; `decode(column, values)` turns the
    bus's tokens of a chunk into its text (values that are already str pass).
    """

    def __init__(self, path: Path, columns: Sequence[str], *, types: Mapping[str, str] | None = None,
                 units: Mapping[str, str | None] | None = None, metadata: Mapping[str, Any] | None = None,
                 compression_level: int = 3,
                 decode: Callable[[str, np.ndarray], Sequence[str]] | None = None):
        import numpy.ma  # noqa: F401  (pyarrow's pa.array imports it on first use, 60 ms: here, not in a run's first chunk)
        import pyarrow as pa
        import pyarrow.parquet as pq

        self.path = Path(path)
        self.columns = list(columns)
        if "time" in self.columns:
            raise ValueError("'time' is the recorder's own first column; do not record it")
        types = dict(types or {})
        units = dict(units or {})
        fields = [pa.field("time", pa.float64(), nullable=False,
                           metadata={"unit": "s", "type": "Real"})]
        self._text = [types.get(c) in TEXT_TYPES for c in self.columns]
        self._decode = decode
        for c, text in zip(self.columns, self._text):
            meta = {"type": types.get(c, "Real")}
            if units.get(c):
                meta["unit"] = str(units[c])
            fields.append(pa.field(c, pa.string() if text else pa.float64(), nullable=False, metadata=meta))
        info = {"format": FORMAT_VERSION, **(metadata or {})}
        self.schema = pa.schema(fields, metadata={"cfmmr": json.dumps(info, default=_json_default)})
        self.part = self.path.with_name(self.path.name + ".part")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        # dictionary encoding does not pay for float signals; byte-stream-split
        # groups the bytes of each float by significance so zstd finds the runs
        floats = [c for c, text in zip(self.columns, self._text) if not text]
        texts = [c for c, text in zip(self.columns, self._text) if text]
        self._writer = pq.ParquetWriter(
            self.part, self.schema, compression="zstd", compression_level=compression_level,
            use_dictionary=texts or False, use_byte_stream_split=["time", *floats],
            write_page_checksum=True, write_statistics=False)
        self._pa = pa
        self.rows = 0

    def write(self, time: np.ndarray, data: "np.ndarray | Mapping[str, np.ndarray]") -> None:
        """One chunk: `time` (n,) and `data` (n, len(columns)) float64, or {column: (n,)}."""
        if len(time) == 0:
            return
        arrays = [self._pa.array(np.ascontiguousarray(time, dtype=np.float64))]
        for i, (c, text) in enumerate(zip(self.columns, self._text)):
            col = data[:, i] if isinstance(data, np.ndarray) else data[c]
            if text:
                vals = list(col) if len(col) and isinstance(col[0], str) or self._decode is None \
                    else list(self._decode(c, np.asarray(col)))
                arrays.append(self._pa.array([str(v) for v in vals], type=self._pa.string()))
            else:
                arrays.append(self._pa.array(np.ascontiguousarray(col, dtype=np.float64)))
        self._writer.write_batch(self._pa.RecordBatch.from_arrays(arrays, schema=self.schema))
        self.rows += len(time)

    def close(self) -> Path:
        """Finish the file (footer) and give it its final name."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None
            os.replace(self.part, self.path)
        return self.path


class Recorder:
    """Rows of (time, values) taken from a value bus at chosen ticks.

    bus: the float64 array the master publishes into; index: bus position of
    each column; time_of(tick) gives the row time. Rows are recorded at ticks
    that are multiples of `every` (and the initial tick). With a `sink`, rows go
    to it every `chunk_rows` rows (default: about CHUNK_BYTES of rows) and at
    `close()`; without one they stay in memory (`columns_dict`).
    """

    def __init__(self, columns: Sequence[str], bus: np.ndarray, index: Sequence[int], n_ticks: int,
                 time_of: Callable[[int], float], every: int = 1, integer_columns: Sequence[str] = (),
                 *, sink: ParquetSink | None = None, chunk_rows: int | None = None):
        if every < 1:
            raise ValueError(f"record interval must be >= 1 tick, got {every}")
        self.columns = list(columns)
        self._bus = bus
        self._idx = np.asarray(index, dtype=np.intp)
        self._time_of = time_of
        self.every = every
        self.integer_columns = set(integer_columns)
        self.sink = sink
        planned = n_ticks // every + 1
        self._n_ticks = n_ticks
        if sink is None:
            self.n_max = planned
        else:
            per_row = 8 * (len(self.columns) + 1)
            self.n_max = max(1, chunk_rows if chunk_rows else min(planned, max(64, CHUNK_BYTES // per_row)))
        self._data = np.empty((self.n_max, len(self.columns)))
        self._time = np.empty(self.n_max)
        # Batches: a recorded tick copies the whole bus (one memmove) and its tick number
        # into a small staging block; the columns are picked and the times computed for
        # BATCH rows at once (`_settle`). Only when the bus is a float64 block not much
        # wider than the selection; otherwise one take per row.
        self._batched = (bus.dtype == np.float64 and bus.flags.c_contiguous and bus.ndim == 1
                         and bus.size <= 4 * len(self.columns) + 64)
        if self._batched:
            self._batch = min(self.n_max, BATCH)
            self._raw = np.empty((self._batch, bus.size))
            self._ticks = np.zeros(self._batch, dtype=np.int64)
            self._row_bytes = 8 * bus.size
            self._raw_addr, self._bus_addr = self._raw.ctypes.data, bus.ctypes.data
        self._settled = 0     # rows of the buffer whose data/time are computed
        self._fill = 0        # rows in the buffer
        self.rows = 0         # rows recorded in all
        self._last: np.ndarray | None = None
        self._last_time: float | None = None
        # held while rows go to the sink or are settled: `abort` (the signal watcher thread)
        # never writes a chunk twice, into a writer the main thread is using, or from a
        # staging block being reused
        self._lock = threading.RLock()

    def _settle(self) -> None:
        """Compute data and time of the rows recorded since the last call."""
        lo, hi = self._settled, self._fill
        if hi <= lo:
            return
        with self._lock:
            if self._batched:
                k = hi - lo
                np.take(self._raw[:k], self._idx, axis=1, out=self._data[lo:hi])
                time_of = self._time_of
                self._time[lo:hi] = [time_of(t) for t in self._ticks[:k].tolist()]
            self._settled = hi

    @property
    def data(self) -> np.ndarray:
        """The buffer's rows x columns (rows [0, fill) recorded)."""
        self._settle()
        return self._data

    @property
    def time(self) -> np.ndarray:
        """The buffer's row times."""
        self._settle()
        return self._time

    def record(self, tick: int, force: bool = False) -> None:
        """Record the bus at `tick` if it is on the `every` grid, or if `force` (the
        run's last point, e.g. where an FMU ended the simulation)."""
        if tick % self.every and not force:
            return
        r = self._fill
        if r >= self.n_max and self.sink is not None:   # the planned stop's full chunk, and the run goes on
            self.flush()
            r = 0
        elif r >= self.n_max:  # in memory, stepping past the planned stop (HIL, interactive use): grow
            self._settle()
            self._data = np.concatenate([self._data, np.empty_like(self._data)])
            self._time = np.concatenate([self._time, np.empty_like(self._time)])
            self.n_max *= 2
        if self._batched:
            p = r - self._settled
            _memmove(self._raw_addr + p * self._row_bytes, self._bus_addr, self._row_bytes)
            self._ticks[p] = tick
            if p + 1 == self._batch:
                self._fill = r + 1
                self._settle()
        else:
            np.take(self._bus, self._idx, out=self._data[r])
            self._time[r] = self._time_of(tick)
            self._settled = r + 1
        self._fill = r + 1
        self.rows += 1
        if self.sink is not None and self._fill == self.n_max and tick < self._n_ticks:
            # a full chunk goes to disk now, not at the next row; the one ending at the planned
            # stop is written by close(), with every run's last rows, after the stepping loop
            self.flush()

    def can_stage(self, bus: np.ndarray) -> bool:
        """Whether a caller may copy rows of `bus` (this recorder's own) into the staging
        block itself (`staged`)."""
        return self._batched and bus is self._bus

    def staged(self, k: int, more: bool = True) -> tuple[int, int, int, int] | None:
        """For a caller that copies the rows itself (the master's C loop): count the `k`
        rows it copied into the window last returned (the whole bus per row, its tick in
        the tick array; as `record` would have, rows on the `every` grid), then, with
        `more`, give the next window: (address of its first row, address of its first
        tick (int64), row bytes, room: how many rows may be copied before calling this
        again, >= 1). Without `more` (the caller stops copying) nothing is prepared: a
        full chunk at the planned stop stays for close(), as with `record`."""
        if k:
            last = int(self._ticks[self._fill - self._settled + k - 1])
            self._fill += k
            self.rows += k
            if self._fill - self._settled == self._batch:
                self._settle()
            if self.sink is not None and self._fill == self.n_max and last < self._n_ticks:
                self.flush()   # as `record`: a full chunk goes to disk now
        if not more:
            return None
        r = self._fill
        if r >= self.n_max and self.sink is not None:
            self.flush()
            r = 0
        elif r >= self.n_max:
            self._settle()
            self._data = np.concatenate([self._data, np.empty_like(self._data)])
            self._time = np.concatenate([self._time, np.empty_like(self._time)])
            self.n_max *= 2
        p = r - self._settled
        return (self._raw_addr + p * self._row_bytes, int(self._ticks.ctypes.data) + 8 * p, self._row_bytes,
                min(self._batch - p, self.n_max - r))

    def flush(self) -> None:
        """Hand the buffered rows to the sink (no-op without one)."""
        if self.sink is None or self._fill == 0:
            return
        with self._lock:
            r = self._fill
            data, time_ = self.data, self.time
            self._last, self._last_time = data[r - 1].copy(), float(time_[r - 1])
            self.sink.write(time_[:r], data[:r])
            self._fill = self._settled = 0

    def abort(self, timeout: float = 5.0) -> Path | None:
        """From another thread while the main thread may be inside an FMU call: write
        the rows recorded so far and finish the file (readable, under its final name).
        Rows [0, fill) are complete (`record` counts a row after copying it). None if
        the main thread holds the file for longer than `timeout` seconds, or no sink."""
        if self.sink is None or not self._lock.acquire(timeout=timeout):
            return None
        try:
            r = self._fill
            if r:
                data, time_ = self.data, self.time
                self._last, self._last_time = data[r - 1].copy(), float(time_[r - 1])
                self.sink.write(time_[:r].copy(), data[:r].copy())
                self._fill = self._settled = 0
            return self.sink.close()
        finally:
            self._lock.release()

    def close(self) -> Path | None:
        """Flush and finish the sink's file; return its path (None without a sink)."""
        if self.sink is None:
            return None
        self.flush()
        return self.sink.close()

    @property
    def last_time(self) -> float | None:
        """Time of the last recorded row (None before the first)."""
        if self._fill:
            return float(self.time[self._fill - 1])
        return self._last_time

    def last_values(self) -> dict[str, float]:
        """{"inst.var": value} of the last recorded row ({} before the first)."""
        row = self.data[self._fill - 1] if self._fill else self._last
        if row is None:
            return {}
        return {c: float(v) for c, v in zip(self.columns, row)}

    def columns_dict(self) -> dict[str, np.ndarray]:
        """{"time": ..., "inst.var": ...} of every row (in-memory recorders only)."""
        if self.sink is not None:
            raise RuntimeError("a streaming recorder keeps no history: read its file with read_timeseries")
        out = {"time": self.time[: self._fill]}
        for i, c in enumerate(self.columns):
            out[c] = self.data[: self._fill, i]
        return out


def column_types(slaves: Mapping[str, Any], columns: Sequence[str]) -> dict[str, str]:
    """FMI type of each "inst.var" column, from the slaves' variable tables."""
    out = {}
    for c in columns:
        inst, _, var = c.partition(".")
        v = getattr(slaves.get(inst), "variables", {}).get(var)
        out[c] = v.type if v is not None else "Real"
    return out


def column_units(slaves: Mapping[str, Any], columns: Sequence[str]) -> dict[str, str | None]:
    """Unit of each "inst.var" column from the slaves' modelDescriptions."""
    return variable_units({n: getattr(s, "model_description", None) for n, s in slaves.items()}, columns)


def variable_units(model_descriptions: Mapping[str, Any], columns: Sequence[str]) -> dict[str, str | None]:
    """Unit of each "inst.var" from fmpy ModelDescriptions by instance (the
    variable's unit, else its declared type's), None where none is declared."""
    out: dict[str, str | None] = {}
    for c in columns:
        inst, _, var = c.partition(".")
        md = model_descriptions.get(inst)
        unit = None
        if md is not None:
            sv = next((v for v in md.modelVariables if v.name == var), None)
            if sv is not None:
                unit = getattr(sv, "unit", None) or getattr(getattr(sv, "declaredType", None), "unit", None)
        out[c] = unit
    return out


def write_timeseries(out_dir: Path, columns: Mapping[str, np.ndarray], integer_columns: Sequence[str] = (),
                     *, units: Mapping[str, str | None] | None = None,
                     metadata: Mapping[str, Any] | None = None) -> Path:
    """timeseries.parquet of in-memory columns ("time" first), in chunks."""
    names = list(columns)
    if not names or names[0] != "time":
        raise ValueError("the first column must be 'time'")
    ints = set(integer_columns)

    def is_text(a: Any) -> bool:
        a = np.asarray(a)
        return a.dtype == object or a.dtype.kind in "US"

    types = {n: ("String" if is_text(columns[n]) else "Integer" if n in ints else "Real") for n in names[1:]}
    sink = ParquetSink(Path(out_dir) / TIMESERIES, names[1:], types=types, units=units, metadata=metadata)
    t = np.asarray(columns["time"], dtype=np.float64)
    step = max(64, CHUNK_BYTES // (8 * len(names)))
    for a in range(0, len(t), step):
        sink.write(t[a:a + step], {n: np.asarray(columns[n])[a:a + step] for n in names[1:]})
    return sink.close()


# --------------------------------------------------------------------------- #
# Reading                                                                      #
# --------------------------------------------------------------------------- #

def timeseries_path(run: Path | str) -> Path:
    """The results file of a run folder (timeseries.parquet, else an older
    folder's timeseries.csv), or `run` itself when it is a file."""
    run = Path(run)
    if run.is_file():
        return run
    for name in (TIMESERIES, TIMESERIES_CSV):
        if (run / name).is_file():
            return run / name
    raise FileNotFoundError(f"{run}: no {TIMESERIES} or {TIMESERIES_CSV} (is it a run folder?)")


def read_timeseries(run: Path | str, columns: Sequence[str] | None = None) -> dict[str, np.ndarray]:
    """{"time": ..., "inst.var": ...} float64 arrays of a run folder's (or a
    results file's) recorded signals; `columns` reads only those (plus time)."""
    path = timeseries_path(run)
    if path.suffix == ".csv":
        cols = read_csv(path)
        if columns is None:
            return cols
        missing = [c for c in columns if c not in cols]
        if missing:
            raise KeyError(f"{path}: no column {', '.join(missing)}")
        return {"time": cols["time"], **{c: cols[c] for c in columns}}
    import pyarrow.parquet as pq

    want = None if columns is None else ["time"] + [c for c in dict.fromkeys(columns) if c != "time"]
    try:
        # ParquetFile, not read_table: one file needs no pyarrow.dataset (whose import
        # is most of a campaign trial's first read-back) and is read in half the time
        with pq.ParquetFile(path, memory_map=True, page_checksum_verification=True) as file:
            if want is not None:
                have = set(file.schema_arrow.names)
                missing = [c for c in want if c not in have]
                if missing:
                    raise KeyError(f"{path}: no column {', '.join(missing)}")
            table = file.read(columns=want)
    except KeyError:
        raise
    except Exception as exc:  # a truncated or foreign file: say which
        raise ValueError(f"{path}: not a readable results file ({type(exc).__name__}: {exc})") from None
    return {name: table.column(name).to_numpy() for name in table.column_names}


def read_metadata(run: Path | str) -> dict[str, Any]:
    """{"columns": {name: {"unit", "type"}}, "cfmmr": {...}} of a results file."""
    import pyarrow.parquet as pq

    path = timeseries_path(run)
    if path.suffix == ".csv":
        return {"columns": {}, "cfmmr": {}}
    schema = pq.read_schema(path)
    cols = {}
    for f in schema:
        meta = {k.decode(): v.decode() for k, v in (f.metadata or {}).items()}
        cols[f.name] = {"unit": meta.get("unit"), "type": meta.get("type", "Real")}
    raw = (schema.metadata or {}).get(b"cfmmr")
    return {"columns": cols, "cfmmr": json.loads(raw) if raw else {}}


def iter_chunks(run: Path | str) -> Iterator[dict[str, np.ndarray]]:
    """The results file one row group at a time (bounded memory for exports)."""
    import pyarrow.parquet as pq

    path = timeseries_path(run)
    if path.suffix == ".csv":
        yield read_csv(path)
        return
    f = pq.ParquetFile(path, memory_map=True, page_checksum_verification=True)
    for g in range(f.num_row_groups):
        t = f.read_row_group(g)
        yield {name: t.column(name).to_numpy() for name in t.column_names}


# --------------------------------------------------------------------------- #
# CSV                                                                          #
# --------------------------------------------------------------------------- #

def _fmt_float(v: float) -> str:
    return repr(v) if math.isfinite(v) else ("nan" if v != v else ("inf" if v > 0 else "-inf"))


def _csv_rows(f, names: Sequence[str], columns: Mapping[str, np.ndarray], ints: set[str]) -> None:
    cols = []
    for n in names:
        vals = np.asarray(columns[n]).tolist()
        if n in ints:
            cols.append([str(int(v)) if math.isfinite(v) else _fmt_float(v) for v in vals])
        elif vals and isinstance(vals[0], str):   # String/Binary values: quoted text
            cols.append(['"' + v.replace('"', '""') + '"' for v in vals])
        else:
            cols.append([_fmt_float(float(v)) for v in vals])
    for row in zip(*cols):
        f.write(",".join(row))
        f.write("\n")


def _csv_header(names: Sequence[str]) -> str:
    return ",".join('"' + n.replace('"', '""') + '"' for n in names) + "\n"


def write_csv(path: Path, columns: Mapping[str, np.ndarray], integer_columns: Sequence[str] = ()) -> None:
    """Cross-check style CSV: quoted header names, time first, shortest round-trip floats."""
    names = list(columns)
    if names[0] != "time":
        raise ValueError("the first column must be 'time'")
    with open(path, "w", newline="") as f:
        f.write(_csv_header(names))
        _csv_rows(f, names, columns, set(integer_columns))


def export_csv(run: Path | str, out: Path | str | None = None) -> Path:
    """The cross-check style CSV of a run's results file, written chunk by chunk
    (default: timeseries.csv beside it); Integer/Boolean columns as integers."""
    src = timeseries_path(run)
    if src.suffix == ".csv":
        raise ValueError(f"{src} is already a CSV")
    meta = read_metadata(src)["columns"]
    ints = {n for n, m in meta.items() if m["type"] in INTEGER_TYPES}
    out = Path(out) if out is not None else src.with_name(TIMESERIES_CSV)
    tmp = out.with_name(out.name + ".part")
    with open(tmp, "w", newline="") as f:
        names = list(meta)
        f.write(_csv_header(names))
        for chunk in iter_chunks(src):
            _csv_rows(f, names, chunk, ints)
    os.replace(tmp, out)
    return out


def read_csv(path: Path) -> dict[str, np.ndarray]:
    """Columns of a timeseries.csv (any cross-check style CSV) as float arrays;
    a column of quoted text (String/Binary values) as an array of str."""
    with open(path, newline="") as f:
        reader = csv.reader(f)
        try:
            header = next(reader)
        except StopIteration:
            raise ValueError(f"{path}: empty file (no header)") from None
        rows = [r for r in reader if r]
    # a file with String/Binary columns: quoted fields are text, unquoted ones numbers
    with open(path, newline="") as f:
        f.readline()
        try:
            typed = [r for r in csv.reader(f, quoting=csv.QUOTE_NONNUMERIC) if r]
        except ValueError:
            typed = None
    if typed and any(isinstance(x, str) for x in typed[0]) and all(len(r) == len(header) for r in typed):
        out: dict[str, np.ndarray] = {}
        for i, name in enumerate(header):
            col = [r[i] for r in typed]
            text = any(isinstance(x, str) for x in col)
            out[name] = np.array(col, dtype=object) if text else np.array(col, dtype=float)
        if not isinstance(out[header[0]][0], str):
            return out
    if not header or header[0].strip() != "time":
        raise ValueError(f"{path}: the first column must be 'time', got {header[:1]}")
    data = np.array([[float(x) for x in r] for r in rows]) if rows else np.empty((0, len(header)))
    if data.ndim != 2 or data.shape[1] != len(header):
        raise ValueError(f"{path}: rows do not have {len(header)} values")
    return {name: data[:, i] for i, name in enumerate(header)}


# --------------------------------------------------------------------------- #
# JSON                                                                         #
# --------------------------------------------------------------------------- #

def _json_default(o: object):
    if isinstance(o, Path):
        return str(o)
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, set):
        return sorted(o)
    return repr(o)


def json_clean(o):
    """JSON has no NaN/Inf: write them as strings so files stay valid JSON."""
    if isinstance(o, float) and not math.isfinite(o):
        return str(o)
    if isinstance(o, dict):
        return {str(k): json_clean(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [json_clean(v) for v in o]
    return o


def write_json(path: Path, obj: object) -> None:
    Path(path).write_text(json.dumps(json_clean(obj), indent=2, default=_json_default) + "\n")
