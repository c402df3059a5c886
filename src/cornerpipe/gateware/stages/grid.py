"""Keypoints spread over a grid (docs/spec.md, "Keypoints spread over a grid"): the best K
keypoints of each cell, selected in the keypoint stream, a row of cells at a time.

:class:`CellIndex` works out each keypoint's cell (a pipelined division of x and y by the
runtime cell size); :class:`GridSelector` keeps the best ``per_cell`` keypoints of each cell of
the current row of cells in block RAM and sends them when the row of cells ends.
"""

from amaranth.hdl import Cat, Module, Mux, Shape, Signal
from amaranth.lib import data, stream, wiring
from amaranth.lib.memory import Memory
from amaranth.lib.wiring import In, Out

from ..pipeline import DATA, Stage

__all__ = ["cell_layout", "stored_layout", "CellIndex", "GridSelector", "KeypointGrid"]

#: The keypoint beat's fields that the selector works out again instead of keeping.
_RECOUNTED = ("count", "end")


def cell_layout(layout, *, max_width, max_height):
    """A keypoint beat of ``layout`` with its cell's ``column`` and ``row``."""
    return data.StructLayout({**dict(layout.members), "column": range(max_width),
                              "row": range(max_height)})


def stored_layout(layout):
    """What the selector keeps of a keypoint beat of ``layout`` (a keypoint layout, or a
    :func:`cell_layout`): everything but its count, end flag and cell, and whether the slot
    holds a keypoint."""
    return data.StructLayout({"valid": 1, **{name: shape for name, shape in layout.members.items()
                                             if name not in (*_RECOUNTED, "column", "row")}})


def _bits(limit):
    return Shape.cast(range(limit)).width


class CellIndex(Stage):
    """Adds to each keypoint beat its cell: ``column`` = x // ``cell_width`` and ``row`` =
    y // ``cell_height``, by restoring division, one quotient bit of each per cycle.

    ``cell_width`` and ``cell_height`` (at least 1) must hold while any beat is inside.
    Latency: the quotient's bits, those of ``max(max_width, max_height) - 1``. Stall rule: the
    :class:`~..pipeline.Stage`'s.
    """

    def __init__(self, layout, *, max_width, max_height):
        self.max_width, self.max_height = max_width, max_height
        super().__init__({
            "i": In(stream.Signature(layout)),
            "o": Out(stream.Signature(cell_layout(layout, max_width=max_width,
                                                  max_height=max_height))),
            "cell_width": In(range(max_width + 1)),
            "cell_height": In(range(max_height + 1)),
        }, max_width=max_width, max_height=max_height)

    @staticmethod
    def latency_for(*, max_width, max_height):
        return _bits(max(max_width, max_height))

    def logic(self, m):
        valid, beat = self.i.valid, self.i.payload
        quotients = {"x": 0, "y": 0}
        remainders = {"x": beat.x, "y": beat.y}
        divisors = {"x": self.cell_width, "y": self.cell_height}
        for bit in reversed(range(self.latency)):
            stage_valid = Signal(name=f"valid_{bit}")
            stage_beat = Signal.like(beat, name=f"beat_{bit}", **DATA)
            m.d.sync += [stage_valid.eq(valid), stage_beat.eq(beat)]
            valid, beat = stage_valid, stage_beat
            for axis, divisor in divisors.items():
                remainder = remainders[axis]
                step = divisor << bit
                fits = remainder >= step
                quotient = Signal(range(1 << self.latency), name=f"{axis}_quotient_{bit}",
                                  **DATA)
                left = Signal.like(remainder, name=f"{axis}_remainder_{bit}", **DATA)
                m.d.sync += [quotient.eq(quotients[axis] | (fits << bit)),
                             left.eq(Mux(fits, remainder - step, remainder))]
                quotients[axis], remainders[axis] = quotient, left
        m.d.comb += [self.o.valid.eq(valid), self.o.payload.column.eq(quotients["x"]),
                     self.o.payload.row.eq(quotients["y"])]
        for name in self.i.payload.shape().members:
            m.d.comb += getattr(self.o.payload, name).eq(getattr(beat, name))


class GridSelector(wiring.Component):
    """The best ``per_cell`` keypoints of each cell (1 <= ``per_cell`` <= ``max_per_cell``),
    ranked by the beat's field ``rank`` (higher first, of equal ones the first to come), sent
    in order of cells and by rank within each, then the frame's end beat; ``count`` is
    recounted over the keypoints sent.

    ``i`` takes keypoint beats in raster order with their cell (:class:`CellIndex`), ``o``
    gives them in the layout without the cell. ``per_cell`` must hold while any of a frame's
    beats is inside.

    Two banks of memory, one word per cell column (``max_columns`` of them, more than any
    ``column`` of a beat) holding ``max_per_cell`` slots sorted best first: one collects the
    current row of cells while the other sends the previous one (and is cleared as it goes).
    What a bank reads goes into a register before any logic sees it: a block RAM's data
    arrive late in the cycle (4 ns after the clock from an ECP5 DP16KD), and the insertion's
    comparisons or the output's valid behind them were the design's critical path. A keypoint
    goes into its cell's word by a read, and a write two cycles later; the read is transparent
    to a write in its own cycle, and a keypoint of the same cell one cycle behind takes the
    word being written instead of the one it read: one keypoint per cycle. When a keypoint of
    another row of cells (or the frame's end beat) comes, the banks swap in a cycle of their
    own, once the keypoints being put in are written and the previous row is sent; sending a
    row takes two cycles per cell up to the rightmost that holds a keypoint, and one per
    keypoint sent. The input thus waits three cycles per row of cells, and longer only where a
    row of cells ends before the previous one is sent.

    Out of reset the selector clears both banks, ``max_columns`` cycles in which it takes no
    keypoint (a frame's first keypoint comes lines after its first pixel).

    Latency: from a row's end (or the end beat) to its first keypoint, 3 cycles.
    """

    def __init__(self, layout, *, rank, max_per_cell, max_columns):
        if rank not in layout.members:
            raise ValueError(f"rank must be a field of the keypoint beat "
                             f"({', '.join(layout.members)}), not {rank!r}")
        self.rank, self.max_per_cell, self.max_columns = rank, max_per_cell, max_columns
        self.stored = stored_layout(layout)
        members = {name: shape for name, shape in layout.members.items()
                   if name not in ("column", "row")}
        super().__init__({
            "i": In(stream.Signature(layout)),
            "o": Out(stream.Signature(data.StructLayout(members))),
            "per_cell": In(range(max_per_cell + 1)),
        })

    def elaborate(self, platform):
        m = Module()
        slots = data.ArrayLayout(self.stored, self.max_per_cell)
        banks = []
        for index in range(2):
            m.submodules[f"bank{index}"] = memory = Memory(shape=slots, depth=self.max_columns,
                                                           init=[])
            write = memory.write_port()
            read = memory.read_port(transparent_for=(write,))
            held = Signal(slots, name=f"held{index}")   # what the bank read, a cycle later
            m.d.sync += held.eq(read.data)
            banks.append((read, write, held))
        beat, out = self.i.payload, self.o.payload

        collecting = Signal()                 # the bank of the current row of cells
        row = Signal.like(beat.row)
        filled = Signal()                     # the collecting bank holds a keypoint
        rightmost = Signal.like(beat.column)  # the rightmost of its cells that holds one
        # A keypoint taken is read from its cell's word (``reading``: the read is in the
        # bank), then put in and written back (``inserting``: its word is held).
        reading, inserting = Signal(), Signal()
        reading_column, column = Signal.like(beat.column), Signal.like(beat.column)
        reading_keypoint, keypoint = Signal(self.stored), Signal(self.stored)
        # The word written last cycle, which the keypoint being put in takes instead of the
        # word it read when it is of the same cell (``forward``).
        forward = Signal()
        written = Signal(slots)
        # The bank being sent: the cell whose word is held (``fetched``; ``requested``: its
        # read is in the bank), the next slot of it to send, the rightmost cell.
        sending = Signal()
        started = Signal()                    # the row's first read is made
        requested = Signal()
        fetched = Signal()
        cell = Signal.like(beat.column)
        slot = Signal(range(self.max_per_cell + 1))
        last = Signal.like(beat.column)
        count = Signal.like(out.count)
        end = Signal.like(out)                # the end beat, sent after the last row
        end_pending = Signal()

        clearing = Signal(init=1)             # the banks are being cleared out of reset
        take = Signal()
        swap = Signal()
        m.d.comb += [
            take.eq(self.i.valid & ~clearing & ~end_pending & ~beat.end & (beat.row == row)),
            swap.eq(self.i.valid & ~clearing & (beat.end | (beat.row != row)) & ~sending
                    & ~end_pending & ~reading & ~inserting),
            # Ready while no beat is offered, so that a pipeline's bubbles move on into it.
            self.i.ready.eq(~self.i.valid | take | (swap & beat.end)),
        ]
        m.d.sync += [
            reading.eq(take), reading_column.eq(beat.column), reading_keypoint.valid.eq(1),
            inserting.eq(reading), column.eq(reading_column), keypoint.eq(reading_keypoint),
            forward.eq(inserting & (column == reading_column)),
        ]
        for name in self.stored.members:
            if name != "valid":
                m.d.sync += getattr(reading_keypoint, name).eq(getattr(beat, name))
        with m.If(take):
            m.d.sync += filled.eq(1)
            with m.If(~filled | (beat.column > rightmost)):
                m.d.sync += rightmost.eq(beat.column)

        current = Signal(self.stored)
        has = fetched & (slot < self.per_cell) & current.valid
        next_cell = sending & fetched & ~has
        first_read = sending & ~started
        m.d.comb += [
            self.o.valid.eq((sending & has) | (end_pending & ~sending)),
            out.count.eq(count),
            out.end.eq(~sending),
        ]
        for name in self.stored.members:
            if name != "valid":
                m.d.comb += getattr(out, name).eq(Mux(sending, getattr(current, name),
                                                      getattr(end, name)))
        for index, (read, write, held) in enumerate(banks):
            # A bank writes its insertion's word whether it collects or not: the bank being
            # sent clears a cell's word by its valid bits alone, the rest is never read.
            word = Signal(slots, name=f"word{index}")
            inserted = self._inserted(word, keypoint)
            m.d.comb += [word.eq(Mux(forward, written, held)), write.data.eq(inserted)]
            with m.If(collecting == index):
                m.d.comb += [read.addr.eq(beat.column), read.en.eq(take),
                             write.addr.eq(column), write.en.eq(inserting)]
                m.d.sync += written.eq(inserted)
            with m.Else():
                m.d.comb += [read.addr.eq(Mux(next_cell, cell + 1, cell)),
                             read.en.eq(first_read | next_cell),
                             write.addr.eq(cell), write.en.eq(next_cell),
                             *self._invalidated(write), current.eq(held[slot])]

        self._clear_after_reset(m, banks, clearing)

        sent = self.o.valid & self.o.ready
        m.d.sync += [requested.eq(first_read | next_cell),
                     fetched.eq(requested | (fetched & ~next_cell))]
        with m.If(first_read):
            m.d.sync += started.eq(1)
        with m.If(sent & sending):
            m.d.sync += [slot.eq(slot + 1), count.eq(count + 1)]
        with m.If(sent & ~sending):
            m.d.sync += [end_pending.eq(0), count.eq(0), row.eq(0)]
        with m.If(next_cell):
            m.d.sync += [cell.eq(cell + 1), slot.eq(0)]
            with m.If(cell == last):
                m.d.sync += sending.eq(0)
        with m.If(swap):
            m.d.sync += [collecting.eq(~collecting), row.eq(beat.row), filled.eq(0),
                         rightmost.eq(0), sending.eq(filled), last.eq(rightmost), cell.eq(0),
                         slot.eq(0), started.eq(0), requested.eq(0), fetched.eq(0)]
            with m.If(beat.end):
                m.d.sync += end_pending.eq(1)
                for name in self.stored.members:
                    if name != "valid":
                        m.d.sync += getattr(end, name).eq(getattr(beat, name))
        return m

    def _clear_after_reset(self, m, banks, clearing):
        """Both banks cleared out of reset, a word a cycle, while ``clearing``, before a keypoint
        goes in: a reset mid-frame leaves words of the interrupted rows in them, which the next
        frame would send as its own (a memory keeps its contents through a reset). The writes
        come after the banks' others, and win."""
        cleared = Signal(range(self.max_columns))
        with m.If(clearing):
            m.d.sync += cleared.eq(cleared + 1)
            with m.If(cleared == self.max_columns - 1):
                m.d.sync += clearing.eq(0)
            for _, write, _ in banks:
                m.d.comb += [write.addr.eq(cleared), write.en.eq(1), *self._invalidated(write)]

    def _invalidated(self, write):
        """The statements that make ``write``'s word an empty cell: its slots' ``valid`` bits
        cleared. Nothing reads a slot's other fields unless it is valid, and gating every bit
        of the written word cost a LUT per bit."""
        return [write.data[slot].valid.eq(0) for slot in range(self.max_per_cell)]

    def _inserted(self, word, keypoint):
        """``word``'s slots with ``keypoint`` put in after every slot that ranks at least as
        high (the earlier keypoint wins a tie), the lowest slot falling out: the slots that
        hold a keypoint stay a sorted prefix, of the best keypoints of the cell so far."""
        rank = getattr(keypoint, self.rank)
        stays = [old.valid & (getattr(old, self.rank) >= rank) for old in word]
        result = []
        for position in range(self.max_per_cell):
            moved = keypoint if position == 0 else Mux(stays[position - 1], keypoint,
                                                       word[position - 1])
            result.append(Mux(stays[position], word[position], moved))
        return Cat(result)


class KeypointGrid(wiring.Component):
    """The grid on the keypoint list: :class:`CellIndex`, then :class:`GridSelector`, from
    keypoint beats to keypoint beats of the same ``layout``.

    ``cell_width`` (at least ``min_cell_width``), ``cell_height`` (at least 1) and
    ``per_cell`` (1 to ``max_per_cell``) must be the frame's own from its first keypoint at
    ``i`` until ``frame_done``, 1 in the cycle its end beat leaves ``o``: a frame's beats are
    let in only once the previous frame's end beat has left, so that no keypoint of the next
    frame is divided by this one's cell size.

    Throughput: a keypoint per cycle, as the keypoint list gives at most; the input waits a
    cycle per row of cells (:class:`GridSelector`), the division's latency once per frame,
    and longer only where a row of cells ends before the previous one is sent.

    The selector keeps a word per cell column of the widest frame with the narrowest cells,
    ``ceil(max_width / min_cell_width)``: cells of a few pixels would make its memory as deep
    as a line for no tracker's use.
    """

    def __init__(self, layout, *, rank, max_per_cell, max_width, max_height, min_cell_width):
        self._cells = CellIndex(layout, max_width=max_width, max_height=max_height)
        self._selector = GridSelector(self._cells.o.payload.shape(), rank=rank,
                                      max_per_cell=max_per_cell,
                                      max_columns=-(-max_width // min_cell_width))
        super().__init__({
            "i": In(stream.Signature(layout)),
            "o": Out(stream.Signature(layout)),
            "cell_width": In(range(max_width + 1)),
            "cell_height": In(range(max_height + 1)),
            "per_cell": In(range(max_per_cell + 1)),
            "frame_done": Out(1),
        })

    def elaborate(self, platform):
        m = Module()
        m.submodules.cells = cells = self._cells
        m.submodules.selector = selector = self._selector
        holding = Signal()        # the frame's end beat is in, the next frame waits
        m.d.comb += [
            cells.i.valid.eq(self.i.valid & ~holding),
            cells.i.payload.eq(self.i.payload),
            self.i.ready.eq(cells.i.ready & ~holding),
            cells.cell_width.eq(self.cell_width),
            cells.cell_height.eq(self.cell_height),
            selector.per_cell.eq(self.per_cell),
            self.frame_done.eq(self.o.valid & self.o.ready & self.o.payload.end),
        ]
        wiring.connect(m, cells.o, selector.i)
        wiring.connect(m, selector.o, wiring.flipped(self.o))
        with m.If(self.i.valid & self.i.ready & self.i.payload.end):
            m.d.sync += holding.eq(1)
        with m.If(self.frame_done):
            m.d.sync += holding.eq(0)
        return m
