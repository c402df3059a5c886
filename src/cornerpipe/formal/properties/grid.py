"""The grid's selector (gateware/stages/grid.py) on a free keypoint stream: it never sends more
than ``per_cell`` keypoints of a cell, and never drops a keypoint ranked within its cell's
``per_cell``.

- :class:`GridSelectorBench`: keypoints of any cells, rows of cells in order within a frame
  (columns in any order, as raster order gives them), frames ended by an end beat anywhere,
  stalls on both sides, ``per_cell`` any of 1 to the maximum. A beat's cell is its ``x`` and
  ``y`` (so that a keypoint sent says its cell), and ranks are 2 bits, so that ties are common.
  One keypoint of a frame may be marked: the bench counts the keypoints of its cell that
  outrank it (the earlier ones at least as high, the later ones higher) and asserts, when the
  frame's end beat leaves, that it was sent if fewer than ``per_cell`` did. The keypoints sent
  come in order of cells, by rank within each, at most ``per_cell`` of each, and each beat's
  ``count`` is the keypoints sent before it in its frame.
"""

from amaranth.hdl import Assert, Assume, Elaboratable, Module, Mux, Signal
from amaranth.lib import data

from ...gateware.stages.grid import GridSelector
from .common import free

__all__ = ["GridSelectorBench", "bench_layout"]

RANK_BITS = 2


def bench_layout(*, columns, rows):
    """The bench's keypoint beat: its cell as x and y, a 2-bit score, the mark, and the
    fields the selector recounts or reads the cell from."""
    return data.StructLayout({"x": range(columns), "y": range(rows), "score": RANK_BITS,
                              "mark": 1, "count": 4, "end": 1, "column": range(columns),
                              "row": range(rows)})


class GridSelectorBench(Elaboratable):
    """The selector of ``max_per_cell`` for rows of ``columns`` cells and ``rows`` rows of
    cells; ``dut`` replaces it (a test passes a broken one here)."""

    def __init__(self, *, columns=2, rows=2, max_per_cell=2, dut=None):
        self.columns, self.rows, self.max_per_cell = columns, rows, max_per_cell
        self.dut = dut if dut is not None else GridSelector(
            bench_layout(columns=columns, rows=rows), rank="score", max_per_cell=max_per_cell,
            max_columns=columns)

    def elaborate(self, platform):
        m = Module()
        m.submodules.dut = dut = self.dut
        beat, out = dut.i.payload, dut.o.payload
        per_cell = free(m, range(self.max_per_cell + 1), "per_cell", constant=True)
        m.d.comb += [
            Assume((per_cell >= 1) & (per_cell <= self.max_per_cell)),
            dut.per_cell.eq(per_cell),
            dut.i.valid.eq(free(m, 1, "i_valid")),
            beat.as_value().eq(free(m, len(beat.as_value()), "beat")),
            dut.o.ready.eq(free(m, 1, "o_ready")),
            Assume((beat.column == beat.x) & (beat.row == beat.y) & (beat.x < self.columns)
                   & (beat.y < self.rows)),
        ]
        taken = dut.i.valid & dut.i.ready
        sent = dut.o.valid & dut.o.ready
        frame_done = sent & out.end
        # A beat offered stays offered, unchanged, until taken.
        waiting = Signal()
        held = Signal.like(beat)
        m.d.sync += [waiting.eq(dut.i.valid & ~dut.i.ready), held.eq(beat)]
        with m.If(waiting):
            m.d.comb += [Assume(dut.i.valid), Assume(beat.as_value() == held.as_value())]
        # Rows of cells in order within a frame; a new frame starts from row 0 once the last
        # one's end beat has left (the selector takes no keypoint before).
        row = Signal.like(beat.row)
        with m.If(dut.i.valid & ~beat.end):
            m.d.comb += Assume(beat.row >= row)
        with m.If(taken & ~beat.end):
            m.d.sync += row.eq(beat.row)
        self._sent_in_order(m, dut, per_cell, frame_done)
        self._marked_is_kept(m, dut, per_cell, taken, frame_done)
        with m.If(frame_done):
            m.d.sync += row.eq(0)
        return m

    def _sent_in_order(self, m, dut, per_cell, frame_done):
        """Cells in order, by rank within each, at most ``per_cell`` of each; the counts."""
        out = dut.o.payload
        sent = dut.o.valid & dut.o.ready
        started = Signal()          # a keypoint of this frame has been sent
        last = Signal.like(out)     # the last one
        in_cell = Signal(range(self.max_per_cell + 1))   # sent of its cell
        count = Signal.like(out.count)
        same_cell = started & (out.x == last.x) & (out.y == last.y)
        with m.If(sent & ~out.end):
            m.d.comb += [
                Assert(out.count == count),
                Assert(~started | (out.y > last.y) | ((out.y == last.y) & (out.x >= last.x))),
                Assert(~same_cell | (out.score <= last.score)),
                Assert(Mux(same_cell, in_cell, 0) < per_cell),
            ]
            m.d.sync += [started.eq(1), last.eq(out), count.eq(count + 1),
                         in_cell.eq(Mux(same_cell, in_cell + 1, 1))]
        with m.If(frame_done):
            m.d.comb += Assert(out.count == count)
            m.d.sync += [started.eq(0), count.eq(0)]

    def _marked_is_kept(self, m, dut, per_cell, taken, frame_done):
        """The marked keypoint, of the cell and score the solver picks, is sent unless
        ``per_cell`` keypoints of its cell outrank it."""
        beat, out = dut.i.payload, dut.o.payload
        mark_x = free(m, range(self.columns), "mark_x", constant=True)
        mark_y = free(m, range(self.rows), "mark_y", constant=True)
        mark_score = free(m, RANK_BITS, "mark_score", constant=True)
        marked = Signal()           # the marked keypoint has been taken this frame
        kept = Signal()             # ... and sent
        outranked = Signal(range(self.max_per_cell + 1))   # by so many of its cell (saturated)
        keypoint = taken & ~beat.end
        with m.If(dut.i.valid & beat.mark):
            m.d.comb += Assume(~beat.end & ~marked & (beat.x == mark_x) & (beat.y == mark_y)
                               & (beat.score == mark_score))
        in_cell = (beat.x == mark_x) & (beat.y == mark_y)
        outranks = in_cell & ~beat.mark & Mux(marked, beat.score > mark_score,
                                              beat.score >= mark_score)
        with m.If(keypoint & outranks & (outranked != self.max_per_cell)):
            m.d.sync += outranked.eq(outranked + 1)
        with m.If(keypoint & beat.mark):
            m.d.sync += marked.eq(1)
        with m.If(dut.o.valid & dut.o.ready & ~out.end & out.mark):
            m.d.sync += kept.eq(1)
        with m.If(frame_done):
            m.d.comb += Assert(~marked | kept | (outranked >= per_cell))
            m.d.sync += [marked.eq(0), kept.eq(0), outranked.eq(0)]
