"""Non-maximum suppression over a 3 x 3 or 5 x 5 window, fed by its own score line buffers."""

from amaranth.hdl import Cat, Signal
from amaranth.lib import data, stream
from amaranth.lib.wiring import In, Out

from ..geometry import beats_behind, pixel_age
from ..layouts import Tags, candidate_layout, nms_input_layout, nms_output_layout
from ..pipeline import DATA, Stage, delayed, maximum, pipelined_tree
from .line_buffers import LineBuffers

__all__ = ["NonMaxSuppression"]


def _line_buffers(*, size, max_width, lanes, ecp5_block_rams):
    """The keywords of the NMS's line buffers (and so of their latency), for ``size`` 3 or 5."""
    return dict(count=size - 1, depth=max_width // lanes,
                rest_shape=data.ArrayLayout(Tags, lanes), registered=True, ecp5=ecp5_block_rams)


class NonMaxSuppression(Stage):
    """Makes a candidate (a pixel that passed the segment test) a corner only if its score
    beats every other score in the ``size`` x ``size`` window centred on it
    (``ties="keep"``: ``>=``, ``"suppress"``: ``>``). ``size`` 0 makes every candidate a
    corner. Works on beats of ``lanes`` pixels.

    Non-candidates arrive with score 0, and no interior pixel's window reaches outside the frame,
    so the window needs no edge handling. Instead of keeping all ``size`` x ``size`` scores,
    each incoming column is reduced to its maximum (and, for ties suppressed, the maximum
    without the centre line), and only those travel along the shift register: ``V_p`` then
    meets a single maximum of its neighbours.

    The centres are ``size // 2`` lines and ``beats_behind(size // 2, lanes)`` beats behind
    the newest beat.

    The line buffers' reads always have a register behind them: the column maxima start with
    comparisons, which would otherwise wait for the block RAM (``ecp5_block_rams``: in ECP5
    DP16KD blocks, see :class:`LineBuffers`). With ``route_registers``
    (:meth:`ProcessorConfig.route_registers
    <cornerpipe.gateware.ProcessorConfig.route_registers>`) a second one, in the fabric,
    takes the route from the block RAMs out of the comparisons' cycle: with 8 lanes on the
    ECP5-85k that route (2.5 ns) and the first comparison were the critical path (185.0 MHz,
    seed 2).

    Latency: 1 cycle for size 0; 7 cycles for 3 x 3 and 8 cycles for 5 x 5 (line buffers 2,
    column maxima 2 or 3, shift register, the comparisons with the centre, the outcome), a
    cycle more with ``route_registers``.
    Stall rule: the :class:`~..pipeline.Stage`'s.
    """

    @staticmethod
    def latency_for(*, size, ties, score, max_width, lanes=1, ecp5_block_rams=False,
                    route_registers=True):
        if size == 0:
            return 1
        return {3: 5, 5: 6}[size] + route_registers + LineBuffers.latency_for(**_line_buffers(
            size=size, max_width=max_width, lanes=lanes, ecp5_block_rams=ecp5_block_rams))

    def __init__(self, *, size, ties, score, max_width, lanes=1, ecp5_block_rams=False,
                 route_registers=True):
        self.size = size
        self.route_registers = route_registers
        self.ties = ties
        self.max_width = max_width
        self.lanes = lanes
        self.ecp5_block_rams = ecp5_block_rams
        self._score = score
        super().__init__({
            "i": In(stream.Signature(data.ArrayLayout(nms_input_layout(score), lanes))),
            "o": Out(stream.Signature(data.ArrayLayout(nms_output_layout(score), lanes))),
        }, size=size, ties=ties, score=score, max_width=max_width, lanes=lanes,
            ecp5_block_rams=ecp5_block_rams, route_registers=route_registers)

    def logic(self, m):
        if self.size == 0:
            candidates = [beat.pixel for beat in self.i.payload]
            tags = [beat.tags for beat in self.i.payload]
            corners = [candidate.candidate for candidate in candidates]
            valid = self.i.valid
        else:
            corners, candidates, tags, valid = self._suppress(m)
        m.d.sync += self.o.valid.eq(valid)
        for lane, out in enumerate(self.o.payload):
            m.d.sync += [
                # With the beat's valid in it: the output queue's write enable is then this
                # register and the pipeline's advance, one gate.
                out.emit.eq(valid & tags[lane].emit),
                out.eof.eq(tags[lane].eof),
                out.pixel.corner.eq(corners[lane]),
                out.pixel.candidate.eq(candidates[lane].candidate),
                out.pixel.score.eq(candidates[lane].score),
                out.pixel.sof.eq(tags[lane].sof),
                out.pixel.eol.eq(tags[lane].eol),
            ]

    def _suppress(self, m):
        size, half, lanes = self.size, self.size // 2, self.lanes
        candidate = candidate_layout(self._score)
        lane_tags = data.ArrayLayout(Tags, lanes)
        m.submodules.line_buffers = lines = self.enclose(LineBuffers(
            data.ArrayLayout(candidate, lanes), **_line_buffers(
                size=size, max_width=self.max_width, lanes=lanes,
                ecp5_block_rams=self.ecp5_block_rams)))
        m.d.comb += [
            lines.i.valid.eq(self.i.valid),
            lines.i.payload.line_end.eq(self.i.payload[0].tags.line_end),
            lines.o.ready.eq(self.o.ready),
        ]
        for lane in range(lanes):
            m.d.comb += [
                lines.i.payload.value[lane].eq(self.i.payload[lane].pixel),
                lines.i.payload.rest[lane].eq(self.i.payload[lane].tags),
            ]
        # The fabric's register behind the block RAMs' (see the class's docstring).
        fabric = int(self.route_registers)
        column = delayed(m, lines.o.payload.column, fabric, "column_read", **DATA)
        read_valid = delayed(m, lines.o.valid, fabric, "read_valid")
        read_tags = delayed(m, lines.o.payload.rest, fabric, "read_tags", shape=lane_tags)

        # Column maxima, per lane. With ties kept, p survives when V_p >= the maximum of the
        # whole window, p included, so one maximum per column is all that travels. With ties
        # suppressed, p must beat every *other* pixel, so each column also carries its
        # maximum without the centre line.
        keep = self.ties == "keep"
        rows = range(size) if keep else [age for age in range(size) if age != half]
        column_max, without_centre, centre = [], [], []
        for lane in range(lanes):
            lane_max, column_latency = pipelined_tree(
                m, [column[age][lane].score for age in rows], maximum, f"column_max_{lane}")
            if not keep:
                centre_score = delayed(m, column[half][lane].score, column_latency,
                                       f"centre_score_{lane}", shape=lane_max.shape(), **DATA)
                without_centre.append(delayed(m, lane_max, 1, f"column_max_other_{lane}", **DATA))
                lane_max = delayed(m, maximum(lane_max, centre_score), 1,
                                   f"column_max_all_{lane}", shape=lane_max.shape(), **DATA)
                column_latency += 1
            column_max.append(lane_max)
            centre.append(delayed(m, column[half][lane], column_latency, f"centre_{lane}",
                                  shape=candidate, **DATA))
        valid = delayed(m, read_valid, column_latency, "column_valid")
        tags = delayed(m, read_tags, column_latency, "column_tags", shape=lane_tags)

        # The shift registers, ``lanes`` columns per beat: ``maxima[age]`` is the column
        # ``age`` pixels behind the newest one of the beat. The centres and (ties suppressed)
        # the centre-less maxima are needed only up to the oldest centre.
        lag_beats = beats_behind(half, lanes)
        centre_ages = [pixel_age(lanes, lag_beats, lane, 0) for lane in range(lanes)]
        chains = [("column_max", column_max, max(centre_ages) + half),
                  ("centre", centre, max(centre_ages))]
        if not keep:
            chains.append(("other_max", without_centre, max(centre_ages)))
        shifted = {}
        with m.If(valid):
            for name, newest, oldest in chains:
                chain = [Signal.like(newest[0], name=f"{name}_p{age}")
                         for age in range(oldest + 1)]
                for age, register in enumerate(chain):
                    source = newest[lanes - 1 - age] if age < lanes else chain[age - lanes]
                    m.d.sync += register.eq(source)
                shifted[name] = chain
        valid = delayed(m, valid, 1, "window_valid")
        tags = delayed(m, tags, 1, "window_tags", shape=lane_tags)

        # The centre meets the column maxima of its window all at once, one comparison each,
        # rather than their maximum: no tree of maxima, and no copies of the centre waiting
        # beside one. Only the outcomes are registered.
        corners, centres, window_latency = [], [], 1
        for lane, age in enumerate(centre_ages):
            neighbours = [shifted["column_max"][age - dx] for dx in range(-half, half + 1)
                          if keep or dx != 0]
            if not keep:
                neighbours.append(shifted["other_max"][age])
            lane_centre = delayed(m, shifted["centre"][age], window_latency,
                                  f"window_centre_{lane}", shape=candidate, **DATA)
            score = shifted["centre"][age].score
            beats = delayed(m, Cat(score >= neighbour if keep else score > neighbour
                                   for neighbour in neighbours),
                            window_latency, f"beats_{lane}", shape=len(neighbours), **DATA)
            corners.append(lane_centre.candidate & beats.all())
            centres.append(lane_centre)
        valid = delayed(m, valid, window_latency, "neighbours_valid")
        tags = delayed(m, tags, window_latency, "neighbours_tags", shape=lane_tags)
        return corners, centres, list(tags), valid
