"""Result files written in chunks while a run goes: CSV (full precision, as
:meth:`RunResult.to_csv`) and Parquet (through pyarrow, the ``parquet`` extra).

A writer takes the column names, then 2-D float64 blocks of rows (``write``), then ``close``. The
CSV text of a row depends only on its values, so a run streamed in chunks gives the same bytes as
the same rows written at the end.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Protocol, Sequence, TextIO

import numpy as np

from .errors import HerError

__all__ = ["ResultWriter", "CsvWriter", "ParquetWriter", "open_writer", "write_csv_rows"]

_LINES = 256  # rows formatted per write: the text of a block stays small


class ResultWriter(Protocol):
    """What the master streams recorded rows to."""

    path: Path

    def write(self, rows: np.ndarray) -> None:
        """Append rows.

        Parameters
        ----------
        rows : numpy.ndarray
            n x columns, float64, in the column order given at opening.
        """

    def close(self) -> None:
        """Flush and close the file; idempotent."""


def write_csv_rows(fh: TextIO, rows: Sequence[Sequence[float]]) -> None:
    """One CSV line per row, every value as ``repr`` of a Python float (full precision, nan, inf).

    Parameters
    ----------
    writer : csv.writer
        The CSV writer.
    rows : sequence of sequences of float
        The rows.
    """
    for i in range(0, len(rows), _LINES):
        fh.write("".join([",".join(map(repr, row)) + "\r\n" for row in rows[i : i + _LINES]]))


def _os_error(path: Path, exc: OSError) -> HerError:
    return HerError(f"cannot write results to {str(path)!r}: {exc.strerror or exc}")


class CsvWriter:
    """CSV results: a ``time, ...`` header, then one line per row (:func:`write_csv_rows`).

    Parameters
    ----------
    path : path
        The file (created or truncated).
    columns : sequence of str
        The header.
    """

    def __init__(self, path: str | Path, columns: Sequence[str]) -> None:
        self.path = Path(path)
        try:
            self._fh = self.path.open("w", newline="", encoding="utf-8")
            csv.writer(self._fh).writerow(columns)
        except OSError as exc:
            raise _os_error(self.path, exc) from None

    def write(self, rows: np.ndarray) -> None:
        """Append rows (see :meth:`ResultWriter.write`); an OSError becomes a HerError.

        Parameters
        ----------
        rows : numpy.ndarray
            n x columns, float64.

        Raises
        ------
        HerError
            The file cannot be written.
        """
        try:
            for i in range(0, len(rows), _LINES):  # tolist() of a block, not of the whole chunk
                write_csv_rows(self._fh, rows[i : i + _LINES].tolist())
        except OSError as exc:
            raise _os_error(self.path, exc) from None

    def close(self) -> None:
        """Close the file; idempotent; an OSError becomes a HerError.

        Raises
        ------
        HerError
            The file cannot be flushed.
        """
        if not self._fh.closed:
            try:
                self._fh.close()
            except OSError as exc:
                raise _os_error(self.path, exc) from None


class ParquetWriter:
    """Parquet results: one float64 column per signal, one row group per chunk (needs pyarrow).

    Parameters
    ----------
    path : path
        The file (created or truncated).
    columns : sequence of str
        The column names.
    """

    def __init__(self, path: str | Path, columns: Sequence[str]) -> None:
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:
            raise HerError(
                "Parquet results need pyarrow: pip install 'her-cosim[parquet]'"
            ) from None
        self.path = Path(path)
        self._pa = pa
        self._columns = list(columns)
        self._schema = pa.schema([(c, pa.float64()) for c in self._columns])
        try:
            self._writer = pq.ParquetWriter(str(self.path), self._schema)
        except OSError as exc:
            raise _os_error(self.path, exc) from None
        self._closed = False

    def write(self, rows: np.ndarray) -> None:
        """Append rows as one row group (see :meth:`ResultWriter.write`).

        Parameters
        ----------
        rows : numpy.ndarray
            n x columns, float64.

        Raises
        ------
        HerError
            The file cannot be written.
        """
        arrays = [
            self._pa.array(np.ascontiguousarray(rows[:, i])) for i in range(len(self._columns))
        ]
        try:
            self._writer.write_table(self._pa.Table.from_arrays(arrays, schema=self._schema))
        except OSError as exc:
            raise _os_error(self.path, exc) from None

    def close(self) -> None:
        """Finish the Parquet file; idempotent."""
        if not self._closed:
            self._closed = True
            self._writer.close()


def open_writer(path: str | Path, columns: Sequence[str]) -> ResultWriter:
    """A streaming writer chosen by the file's suffix.

    Parameters
    ----------
    path : str or Path
        ``.parquet``: :class:`ParquetWriter`; anything else: :class:`CsvWriter`.
    columns : sequence of str
        Column names, ``time`` first.

    Returns
    -------
    ResultWriter
        The open writer.
    """
    path = Path(path)
    if path.suffix.lower() == ".parquet":
        return ParquetWriter(path, columns)
    return CsvWriter(path, columns)
