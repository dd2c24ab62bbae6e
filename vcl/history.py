"""Recorded samples of a run, in fixed-size pages indexed by time.

Appending never copies what is recorded, and a window of the record (the look-back, a resumed
page) costs what it returns, not what is recorded: the pages are found by their first times and
rows are picked by a stride, so a request for 2,000 points out of 720,000 rows touches 2,000.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["History", "HistoryFull", "PAGE_ROWS"]

#: Rows per page. A page is allocated whole (``np.empty`` commits memory only as it is written).
PAGE_ROWS = 4096


class HistoryFull(RuntimeError):
    """The history reached its row limit."""


@dataclass
class _Segment:
    """Rows recorded under one set of columns (a re-pairing starts a new segment)."""

    columns: list[str]
    pages: list[np.ndarray] = field(default_factory=list)
    rows: int = 0

    def append(self, block: np.ndarray) -> None:
        done = 0
        while done < len(block):
            fill = self.rows % PAGE_ROWS
            if fill == 0:
                self.pages.append(np.empty((PAGE_ROWS, len(self.columns))))
            take = min(PAGE_ROWS - fill, len(block) - done)
            self.pages[-1][fill : fill + take] = block[done : done + take]
            self.rows += take
            done += take

    def take(self, index: np.ndarray) -> np.ndarray:
        """Rows at ``index`` (sorted), copied."""
        out = np.empty((len(index), len(self.columns)))
        page = index // PAGE_ROWS
        for p in np.unique(page):
            sel = page == p
            out[sel] = self.pages[p][index[sel] % PAGE_ROWS]
        return out

    def search(self, t: float, side: str) -> int:
        """First row whose time is >= t (``side="left"``) or > t (``"right"``)."""
        if self.rows == 0:
            return 0
        last_page = (self.rows - 1) // PAGE_ROWS
        firsts = np.array([pg[0, 0] for pg in self.pages[: last_page + 1]])
        p = max(int(np.searchsorted(firsts, t, side=side)) - 1, 0)
        n = min(PAGE_ROWS, self.rows - p * PAGE_ROWS)
        i = int(np.searchsorted(self.pages[p][:n, 0], t, side=side))
        if i == n and p < last_page:  # past this page: the next page's first row
            return (p + 1) * PAGE_ROWS
        return p * PAGE_ROWS + i


class History:
    """Rows of recorded samples under named columns.

    The columns may change during a run (a new pairing renames the set-point columns); each
    change starts a new segment and `table` joins the segments under the union of the columns,
    leaving NaN (exported as an empty cell) where a column did not exist.
    """

    def __init__(self, columns: list[str], max_rows: int = 720_000) -> None:
        self.max_rows = max_rows
        self._segments: list[_Segment] = [_Segment(list(columns))]
        self.rows = 0

    @property
    def columns(self) -> list[str]:
        return self._segments[-1].columns

    def columns_changed(self, columns: list[str]) -> None:
        if columns == self.columns:
            return
        if self._segments[-1].rows == 0:
            self._segments[-1] = _Segment(list(columns))
        else:
            self._segments.append(_Segment(list(columns)))

    def append(self, block: np.ndarray) -> None:
        if block.size == 0:
            return
        if self.rows + len(block) > self.max_rows:
            raise HistoryFull(
                f"the history is full ({self.max_rows} samples); export it, then press Clear"
            )
        self._segments[-1].append(block)
        self.rows += len(block)

    def snapshot(self) -> History:
        """A copy a worker thread may read while this history goes on growing.

        The pages are shared: rows are only ever written beyond the copy's row count, and a
        new page is a new array, so the copy never sees a row change under it.
        """
        h = History.__new__(History)
        h.max_rows, h.rows = self.max_rows, self.rows
        h._segments = [_Segment(list(s.columns), list(s.pages), s.rows) for s in self._segments]
        return h

    def since(self, start: int) -> list[tuple[list[str], np.ndarray]]:
        """The rows recorded after the first ``start``, as (columns, rows) per segment (what a
        checkpoint appends to the one before)."""
        out, before = [], 0
        for seg in self._segments:
            lo = max(start - before, 0)
            if lo < seg.rows:
                out.append((list(seg.columns), seg.take(np.arange(lo, seg.rows))))
            before += seg.rows
        return out

    def all_columns(self) -> list[str]:
        out: list[str] = []
        for seg in self._segments:
            out += [c for c in seg.columns if c not in out]
        return out

    def table(self) -> tuple[list[str], np.ndarray]:
        """All rows under the union of the columns."""
        return self._gather(0.0, np.inf, None)

    def window(self, t0: float, t1: float, max_points: int = 2000) -> tuple[list[str], np.ndarray]:
        """Rows with ``t0 <= t <= t1``, thinned by a stride to at most ``max_points``.

        Costs O(points returned + pages), whatever the number of rows recorded.
        """
        return self._gather(t0, t1, max(int(max_points), 1))

    def _gather(self, t0: float, t1: float, max_points: int | None
                ) -> tuple[list[str], np.ndarray]:
        cols = self.all_columns()
        spans = []
        for seg in self._segments:
            lo, hi = seg.search(t0, "left"), seg.search(t1, "right")
            if hi > lo:
                spans.append((seg, lo, hi))
        total = sum(hi - lo for _, lo, hi in spans)
        stride = 1 if max_points is None or total <= max_points else -(-total // max_points)
        parts = []
        offset = 0  # the stride runs across segments, as over one table
        for seg, lo, hi in spans:
            start = lo + (-offset) % stride
            index = np.arange(start, hi, stride)
            offset += hi - lo
            if not index.size:
                continue
            data = seg.take(index)
            if seg.columns == cols:
                parts.append(data)
                continue
            full = np.full((len(data), len(cols)), np.nan)
            full[:, [cols.index(c) for c in seg.columns]] = data
            parts.append(full)
        data = np.concatenate(parts) if parts else np.empty((0, len(cols)))
        return cols, data
