"""Result files: an incrementally written CSV and a plot in the style of the report's Fig. 6.1.

The CSV has a ``time`` column (s) and one column per recorded variable named
``<node>.<variable>``. Floats are written with Python's shortest round-trip
representation, so a CSV read back gives the simulated doubles exactly.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np


class CsvRecorder:
    """Writes result rows as they come; flushes every ``flush_every`` rows and on close.

    Parameters
    ----------
    path : Path
        Output file (created or truncated).
    columns : list of str
        Names of the recorded variables (without ``time``).
    flush_every : int
        Rows between two flushes; 1 makes every completed row durable at once.
    """

    def __init__(self, path: Path, columns: list[str], flush_every: int = 200):
        self.path = Path(path)
        self._file = open(self.path, "w", newline="", encoding="utf-8")
        csv.writer(self._file).writerow(["time", *columns])
        self._flush_every = flush_every
        self._format = ",".join(["%r"] * (1 + len(columns)))  # repr of every value, as ",".join(map(repr, row))
        self._lines: list[str] = []  # rows formatted since the last flush
        self._flushed = 0

    @property
    def rows(self) -> int:
        """Rows written so far."""
        return self._flushed + len(self._lines)

    def write(self, row) -> None:
        """Append one row (time first; one value per column)."""
        lines = self._lines
        lines.append(self._format % tuple(row))
        if len(lines) >= self._flush_every:
            self.flush()

    def write_rows(self, rows) -> None:
        """Append rows, each a tuple as :meth:`write` takes it (a master that has a block of rows at once)."""
        lines = self._lines
        lines.extend(map(self._format.__mod__, rows))
        if len(lines) >= self._flush_every:
            self.flush()

    def flush(self) -> None:
        """Write the pending rows and flush the file."""
        if self._lines:
            self._file.write("\n".join(self._lines) + "\n")
            self._flushed += len(self._lines)
            self._lines.clear()
        self._file.flush()

    def close(self) -> None:
        """Flush and close the file."""
        if not self._file.closed:
            self.flush()
            self._file.close()

    def __enter__(self) -> "CsvRecorder":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def read_csv(path: Path) -> dict[str, np.ndarray]:
    """Read a result CSV into a dict of column arrays.

    Raises
    ------
    ValueError
        If the file has no header or a row of the wrong length.
    """
    with open(path, newline="", encoding="utf-8") as f:
        reader = csv.reader(f)
        try:
            header = next(reader)
        except StopIteration:
            raise ValueError(f"{path}: empty result file") from None
        rows = []
        for line_no, row in enumerate(reader, start=2):
            if len(row) != len(header):
                raise ValueError(f"{path}: line {line_no} has {len(row)} values, header has {len(header)}")
            rows.append([float(x) for x in row])
    data = np.array(rows, dtype=float).reshape(-1, len(header))
    return {name: data[:, i] for i, name in enumerate(header)}


def read_result(path: Path, error: type[Exception] = ValueError) -> dict[str, np.ndarray]:
    """:func:`read_csv`, with every reason the file cannot be read raised as ``error("<path>: ...")``.

    Parameters
    ----------
    path : Path
        The result CSV or HIL log.
    error : type of Exception
        The exception raised, with a one-line message naming ``path`` and the fault.
    """
    try:
        return read_csv(path)
    except OSError as exc:
        raise error(f"{path}: cannot read: {exc.strerror}") from None
    except (ValueError, UnicodeDecodeError) as exc:
        raise error(f"{path}: not a result CSV: {exc}") from None


def plot_run(
    csv_path: Path, png_path: Path, phi: str | None, psi: str | None, yref: str | None, voltage: str | None, title: str = ""
) -> Path:
    """Plot phi, yref and psi against time (report Fig. 6.1) and the voltage below.

    Parameters
    ----------
    csv_path, png_path : Path
        Result file to read and image to write.
    phi, psi, yref, voltage : str or None
        Column names; a missing one is left out of the plot.
    title : str
        Figure title.

    Returns
    -------
    Path
        ``png_path``.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = read_csv(csv_path)
    t = data["time"]
    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(9, 6), gridspec_kw={"height_ratios": [2, 1]})
    for column, label, style in ((phi, "y = phi", "-"), (yref, "yref", "--"), (psi, "psi", "-")):
        if column in data:
            ax1.plot(t, data[column], style, label=f"{label} ({column})", linewidth=1.2)
    ax1.set_ylabel("angle [rad]")
    ax1.grid(True, alpha=0.4)
    ax1.legend(loc="upper right")
    if voltage in data:
        ax2.plot(t, data[voltage], color="tab:red", linewidth=0.8, label=voltage)
        ax2.legend(loc="upper right")
    ax2.set_ylabel("voltage [V]")
    ax2.set_xlabel("time [s]")
    ax2.grid(True, alpha=0.4)
    if title:
        ax1.set_title(title)
    fig.tight_layout()
    tmp = Path(png_path).with_suffix(".part.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(png_path)
    return Path(png_path)
