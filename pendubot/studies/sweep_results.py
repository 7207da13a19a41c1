"""A sweep's results folder: the manifest, Parquet parts and CSV written together, resumption.

See :class:`ResultStore` for the files; :func:`read_results` reads a finished folder.
"""

from __future__ import annotations

import csv
import json
import time
from pathlib import Path
from typing import TYPE_CHECKING

from .sweep_spec import SpecError

if TYPE_CHECKING:
    from .sweep_spec import Job

#: Rows buffered before a Parquet part and the CSV are written (and at most this many seconds).
FLUSH_ROWS = 500
FLUSH_SECONDS = 10.0


class ResultStore:
    """The results folder of one sweep: ``sweep.json``, ``runs/part-*.parquet``, ``results.csv``,
    ``results.parquet`` and ``logs/``.

    Rows are buffered and written in batches, a Parquet part and the same rows appended to the CSV
    together, so the two always hold the same runs; ``results.parquet`` is the parts consolidated
    at the end of each call.
    """

    def __init__(self, out_dir: Path, job: Job):
        self.out_dir = Path(out_dir)
        self.job = job
        self.columns = job.columns()
        self._rows: list[dict] = []
        self._last_flush = time.monotonic()

    @property
    def manifest(self) -> Path:
        """``sweep.json``."""
        return self.out_dir / "sweep.json"

    @property
    def parts(self) -> Path:
        """The folder of the Parquet parts."""
        return self.out_dir / "runs"

    @property
    def csv_path(self) -> Path:
        """``results.csv``."""
        return self.out_dir / "results.csv"

    @property
    def parquet_path(self) -> Path:
        """``results.parquet``."""
        return self.out_dir / "results.parquet"

    def check(self) -> None:
        """Raise :class:`SpecError` when the folder holds the results of another spec."""
        if not self.manifest.exists():
            if self.out_dir.exists() and any(self.out_dir.iterdir()):
                raise SpecError(f"{self.out_dir}: --out: folder exists and is not a sweep's results folder")
            return
        try:
            found = json.loads(self.manifest.read_text())["spec_hash"]
        except (OSError, ValueError, KeyError):
            raise SpecError(f"{self.manifest}: unreadable sweep manifest") from None
        if found != self.job.spec_hash:
            raise SpecError(
                f"{self.out_dir}: --out: holds the results of another spec (hash {found}, this spec "
                f"{self.job.spec_hash}); choose another folder"
            )

    def done(self) -> set[str]:
        """Run ids already written."""
        import pyarrow.parquet as pq

        ids: set[str] = set()
        for part in sorted(self.parts.glob("part-*.parquet")) if self.parts.exists() else []:
            ids.update(pq.read_table(part, columns=["run_id"]).column("run_id").to_pylist())
        return ids

    def open(self, description: dict) -> None:
        """Create the folder and the manifest (first call) before any run starts."""
        self.parts.mkdir(parents=True, exist_ok=True)
        if not self.manifest.exists():
            self.manifest.write_text(json.dumps({"spec_hash": self.job.spec_hash, **description, "columns": self.columns}, indent=2) + "\n")
        if not self.csv_path.exists():
            with open(self.csv_path, "w", newline="", encoding="utf-8") as f:
                csv.writer(f).writerow(self.columns)

    def add(self, row: dict, log_data: bytes | None) -> None:
        """Buffer one row (and write its log); flush when the batch is full or old."""
        if log_data is not None:
            import gzip

            logs = self.out_dir / "logs"
            logs.mkdir(exist_ok=True)
            target = logs / f"{row['run_id']}.csv"
            target.write_bytes(gzip.decompress(log_data))
            row["log"] = str(target.relative_to(self.out_dir))
        self._rows.append(row)
        if len(self._rows) >= FLUSH_ROWS or time.monotonic() - self._last_flush > FLUSH_SECONDS:
            self.flush()

    def _schema(self):
        import pyarrow as pa

        types = {"float64": pa.float64(), "int64": pa.int64(), "string": pa.string(), "bool": pa.bool_()}
        return pa.schema([(name, types[kind]) for name, kind in self.columns.items()])

    def flush(self) -> None:
        """Write the buffered rows as one Parquet part and append them to the CSV."""
        self._last_flush = time.monotonic()
        if not self._rows:
            return
        import pyarrow as pa
        import pyarrow.parquet as pq

        rows, self._rows = self._rows, []
        schema = self._schema()
        table = pa.Table.from_pylist([{c: r.get(c) for c in self.columns} for r in rows], schema=schema)
        existing = sorted(self.parts.glob("part-*.parquet"))
        number = int(existing[-1].stem.split("-")[1]) + 1 if existing else 0
        target = self.parts / f"part-{number:06d}.parquet"
        tmp = target.with_suffix(".tmp")
        pq.write_table(table, tmp)
        with open(self.csv_path, "a", newline="", encoding="utf-8") as f:
            writer = csv.writer(f)
            for r in rows:
                writer.writerow(["" if r.get(c) is None else _csv_value(r.get(c)) for c in self.columns])
        tmp.replace(target)

    def consolidate(self) -> None:
        """Rewrite ``results.parquet`` from the parts, one part in memory at a time."""
        import pyarrow.parquet as pq

        parts = sorted(self.parts.glob("part-*.parquet")) if self.parts.exists() else []
        if not parts:
            return
        tmp = self.parquet_path.with_suffix(".tmp")
        schema = self._schema()
        with pq.ParquetWriter(tmp, schema) as writer:
            for part in parts:
                writer.write_table(pq.read_table(part, schema=schema))
        tmp.replace(self.parquet_path)


def _csv_value(value):
    return repr(value) if isinstance(value, float) else value


def read_results(out_dir: Path | str):
    """The results of a sweep folder as a pyarrow Table (from ``results.parquet``)."""
    import pyarrow.parquet as pq

    return pq.read_table(Path(out_dir) / "results.parquet")
