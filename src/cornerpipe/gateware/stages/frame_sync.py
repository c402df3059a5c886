"""The front end: frame checking, padding at the end of a frame, and per-beat tags."""

from amaranth.hdl import C, Cat, Module, Signal
from amaranth.lib import data, stream, wiring
from amaranth.lib.wiring import In, Out

from ...spec import BORDER, RADIUS
from ..geometry import MIN_SIZE, beats_behind, width_fits
from ..layouts import PIXEL_BITS, THRESHOLD_BITS, Tags, beat_layout, input_layout

__all__ = ["FrameSync"]

class FrameSync(wiring.Component):
    """Turns the input pixel stream into the beat stream the pipeline runs on.

    A beat carries ``lanes`` consecutive pixels of a line, so a line is ``width / lanes``
    beats long. The pipeline behind this stage lags ``lag`` lines and ``lag_beats`` beats
    behind: the window waits ``beats_behind(RADIUS, lanes)`` beats for the pixels right of its
    centres, and the NMS as many again for its radius (and a prefilter before the window
    ``prefilter_radius`` lines and ``beats_behind(prefilter_radius, lanes)`` beats more). The
    output beat (x, y) is complete when the beat (x + lag_beats, y + lag) has gone in. After the
    last beat of a frame this stage therefore emits padding beats by itself until the last
    output beat is out (the core drains without waiting for the next frame), and only then
    accepts the next SOF. The content of
    padding beats never matters: every window that touches them is centred on a border pixel,
    which ``tags.interior`` marks as never a corner.

    Three raster positions, counted in beats, step together with each beat: the newest beat,
    the window centre and the output beat. The tags are worked out here, once per lane, so that
    no later stage needs counters or the frame size.

    A malformed frame (a line shorter or longer than ``width``, down to a first line that ends
    on its SOF beat, or an SOF inside a frame) is counted on ``errors``, padded out to its full
    size so that the output stays a well-formed frame, and then input is dropped until the
    next SOF. So is an SOF that arrives while
    ``width``/``height`` are out of range (or ``width`` is not a multiple of ``lanes``), and a
    run of beats outside any frame; with ``sizes_checked``, whoever drives ``width`` and
    ``height`` has checked them (the IP core's register slave refuses a size that does not
    fit), and the stage leaves its check of them out.

    A frame takes ``threshold``, ``width`` and ``height`` as they were in the cycle before its
    SOF is taken, whatever they are in any other cycle (docs/spec.md, "Runtime inputs"; they
    are registered here, so that no path runs from them into the frame's set-up); the first
    SOF after a reset is taken a cycle after it at the earliest.

    Latency: 1 cycle. Stall rule: not a :class:`~..pipeline.Stage`'s, as this stage is where
    beats come from: ``i.ready`` follows ``o.ready`` only while a frame is taken or an SOF
    awaited (it is low while padding), and the registers that follow the runtime inputs while
    waiting load on every cycle (see ``elaborate``).
    """

    @staticmethod
    def latency_for(*, max_width, max_height, lag, lanes=1, prefilter_radius=0,
                    sizes_checked=False):
        return 1

    def __init__(self, *, max_width, max_height, lag, lanes=1, prefilter_radius=0,
                 sizes_checked=False):
        self.max_width = max_width
        self.max_height = max_height
        self.lanes = lanes
        self.lag = lag
        self.sizes_checked = sizes_checked
        # A prefilter before the window puts the window's newest pixels prefilter_radius
        # lines and beats_behind(prefilter_radius) beats behind this stage's, and its centres
        # with them; the border grows by that radius (docs/spec.md, "Prefilter").
        self.border = BORDER + prefilter_radius
        self.centre_lines = RADIUS + prefilter_radius
        self.centre_lag_beats = beats_behind(RADIUS, lanes) + beats_behind(prefilter_radius,
                                                                            lanes)
        self.lag_beats = self.centre_lag_beats + beats_behind(lag - self.centre_lines, lanes)
        self.latency = self.latency_for(max_width=max_width, max_height=max_height, lag=lag,
                                        lanes=lanes, prefilter_radius=prefilter_radius)
        super().__init__({
            "i": In(stream.Signature(input_layout(lanes))),
            "o": Out(stream.Signature(beat_layout(lanes))),
            "threshold": In(THRESHOLD_BITS),
            "width": In(range(max_width + 1)),
            "height": In(range(max_height + 1)),
            "errors": Out(16),
        })

    def elaborate(self, platform):
        m = Module()
        lag, lanes = self.lag, self.lanes
        lane_bits = (lanes - 1).bit_length()

        settings_threshold, width, height, geometry_ok = self._settings(m)
        # Those registers hold the inputs from the first cycle after a reset on: that cycle
        # the stage waits for nothing yet (``settled``, ``waiting`` below).
        settled = Signal()

        # The threshold and what the geometry decides: they follow the inputs until the SOF
        # is taken and hold for the whole frame (see below, "while waiting").
        threshold = Signal.like(self.threshold, reset_less=True)
        beats_per_line = width >> lane_bits
        # The beat and the line before the last ones: a position steps onto its line's last
        # beat from the one, onto the frame's last line from the other (equality tests only).
        beat_before_last = Signal(range(-1, self.max_width // lanes),   # line_beats - 2
                                  reset_less=True)
        line_before_last = Signal(range(-2, self.max_height), reset_less=True)  # height - 2
        # Where the interior ends, worked out with the SOF too, for the tags' equality tests.
        interior_last_row = Signal.like(height, reset_less=True)   # height - border - 1
        # For lane L the interior ends before beat line_beats - stop_k(L), see _Columns.
        column_stops = _Columns(lanes, self.max_width // lanes, self.border)

        y_range = range(-(lag + 2), self.max_height + lag + 2)
        x_range = range(self.max_width // lanes)
        newest = _Position("newest", x_range, y_range)
        # The tags' range tests are flags that the positions update as they step, so that no
        # tag waits for a magnitude comparison (a carry chain) of a position.
        centre = _Position("centre", x_range, y_range, rows=(self.border, interior_last_row),
                           columns=column_stops)
        out = _Position("out", x_range, y_range, rows=(0, None))

        advance = self.o.ready
        beat_out = Signal()        # emit a beat, when the pipeline advances
        pixels_out = Signal(data.ArrayLayout(PIXEL_BITS, lanes))
        tags = Signal(data.ArrayLayout(Tags, lanes))
        quiet = Signal()           # the current run of stray beats has been counted already
        count_error = Signal()

        # The line buffers read each beat at an address they work out from the beat before,
        # so a beat says whether the next one starts a line: after the last beat of a line,
        # and after a frame's last (padding) beat, as the next frame's SOF beat is column 0.
        frame_ends = Signal()
        self._tag(m, tags, newest, centre, out, frame_ends)
        # The state is one-hot in three registers, and every clock enable below is a single
        # gate of registers and ``i.valid``: this stage decides the enables of the counters
        # and of the pipeline's input, and those must not wait for a chain of decoding.
        waiting = Signal()         # for an SOF; other beats are dropped
        in_frame = Signal()        # taking the frame's pixels
        padding = Signal()         # emitting padding beats until the last output position
        sof, eol = self.i.payload.sof, self.i.payload.eol
        accept_sof = waiting & self.i.valid & sof
        frame_beat = in_frame & self.i.valid   # a pixel, or an SOF that ends the frame early
        m.d.comb += [
            self.i.ready.eq(advance & (waiting | in_frame & ~sof)),
            beat_out.eq(accept_sof | frame_beat | padding),
            # The SOF pixels go in with it. A padding beat (including the one an SOF inside
            # a frame produces) carries whatever the input holds: no output depends on it
            # (see the class's docstring), and choosing 0 for it put a gate of i.valid and
            # the state in front of every pixel bit, the critical path of all three seeds at
            # 16 lanes on the ECP5 (5 ns of routing to 128 multiplexers: 138 to 153 MHz).
            pixels_out.eq(self.i.payload.pixels),
        ]

        with m.If(advance):
            # Under the If of ``advance``, so that the positions' next values are chosen by the
            # state alone: ``advance``, wired to half the design, only enables them. (A step
            # never comes while waiting, when the positions are set up, below.)
            with m.If(frame_beat | padding):
                for position in (newest, centre, out):
                    position.step(m, beat_before_last, line_before_last)
            with m.If(accept_sof):
                # The SOF pixel's own window and output position lie before the frame, so its
                # tags are constant; the positions after it are set up from the width being
                # sampled now. A frame whose geometry is out of range is counted and dropped;
                # its SOF beat goes in, but none of its output positions is ever emitted.
                # An EOL on the SOF beat ends a first line of one beat, always a short line (a
                # line is at least three beats, see min_width): like any other it is counted,
                # the frame padded out from the beat after it and the rest dropped. The EOL
                # goes only into the data of the state registers, not into their enables,
                # which decide those of the whole stage.
                # The SOF beat is column 0 of a line of at least three beats; of a frame whose
                # geometry is out of range it is the only beat, and the next SOF follows it.
                fault = ~geometry_ok | eol
                m.d.comb += [tags.eq(Cat([Tags.const({})] * lanes)), count_error.eq(fault)]
                m.d.comb += [tags[lane].line_end.eq(~geometry_ok) for lane in range(lanes)]
                m.d.sync += [
                    waiting.eq(~geometry_ok), in_frame.eq(geometry_ok & ~eol),
                    padding.eq(geometry_ok & eol), quiet.eq(fault),
                ]
            with m.Elif(waiting & self.i.valid & ~quiet):
                m.d.comb += count_error.eq(1)      # the first of a run of stray beats
                m.d.sync += quiet.eq(1)
            with m.If(frame_beat):
                line_mismatch = ~sof & (eol != newest.line_end)
                with m.If(sof | line_mismatch | newest.line_end & newest.last_line):
                    # An SOF inside the frame stays waiting for the next frame; a short or
                    # long line drops the rest of its frame. Either way this frame is padded
                    # out, so that the output stays a well-formed frame.
                    m.d.comb += count_error.eq(sof | line_mismatch)
                    m.d.sync += [in_frame.eq(0), padding.eq(1), quiet.eq(line_mismatch)]
            with m.If(padding & out.line_end & out.last_line):
                m.d.comb += frame_ends.eq(1)
                m.d.sync += [padding.eq(0), waiting.eq(1)]
        # After a reset the stage starts waiting a cycle later, once the size registers hold
        # the inputs.
        m.d.sync += settled.eq(1)
        with m.If(~settled):
            m.d.sync += waiting.eq(1)

        self._hold_for_the_frame(m, waiting, settings_threshold, threshold, height,
                                 beats_per_line, interior_last_row, beat_before_last,
                                 line_before_last, column_stops, (newest, centre, out))
        self._output(m, count_error, advance, beat_out, pixels_out, threshold, tags)
        return m

    def _settings(self, m):
        """The runtime inputs a cycle late, and whether their frame size fits."""
        # The runtime inputs as they were a cycle ago, and whether the size fits: registers,
        # so that no path runs from the inputs (in the IP core, its registers) through the
        # size check and the set-up below. Everything the SOF decides comes from them, so a
        # frame takes the settings of the cycle before its SOF is taken, never half of another.
        settings_threshold = Signal.like(self.threshold, reset_less=True)
        width = Signal.like(self.width, reset_less=True)
        height = Signal.like(self.height, reset_less=True)
        m.d.sync += [settings_threshold.eq(self.threshold), width.eq(self.width),
                     height.eq(self.height)]
        if self.sizes_checked:
            return settings_threshold, width, height, C(1)
        geometry_ok = Signal(reset_less=True)
        # The height's two tests are height_fits()'s, written into one chain of ANDs with the
        # width's (yosys maps another grouping of the same gates differently).
        m.d.sync += geometry_ok.eq(
            width_fits(self.width, lanes=self.lanes, max_width=self.max_width)
            & (self.height >= MIN_SIZE) & (self.height <= self.max_height))
        return settings_threshold, width, height, geometry_ok

    def _tag(self, m, tags, newest, centre, out, frame_ends):
        """The tags of each lane of the beat going out, from the positions' flags."""
        lanes = self.lanes
        for lane in range(lanes):
            m.d.comb += [
                tags[lane].line_end.eq(newest.line_end | frame_ends),
                tags[lane].interior.eq(centre.inside_rows & centre.inside_columns[lane]),
                tags[lane].emit.eq(out.inside_rows),
            ]
        m.d.comb += [
            tags[0].sof.eq((out.x == 0) & (out.y == 0)),
            tags[lanes - 1].eol.eq(out.line_end),
            tags[lanes - 1].eof.eq(out.line_end & out.last_line),
        ]

    def _hold_for_the_frame(self, m, waiting, settings_threshold, threshold, height,
                            beats_per_line, interior_last_row, beat_before_last,
                            line_before_last, column_stops, positions):
        """What a frame's settings decide, set up while waiting and held for the frame."""
        lag = self.lag
        newest, centre, out = positions
        # What the frame's threshold and geometry decide follows the inputs while waiting for
        # an SOF, and is held from the SOF on: enabled by a register, not by a decoded SOF
        # (nothing reads these while waiting; they need no reset).
        with m.If(waiting):
            m.d.sync += [
                threshold.eq(settings_threshold),
                interior_last_row.eq(height - (self.border + 1)),
                beat_before_last.eq(beats_per_line - 2),
                line_before_last.eq(height - 2),
            ]
            column_stops.start(m, beats_per_line)
            # So do the positions' starting points: the enable of every position register is
            # then this register or a step, not a decoded SOF as well.
            newest.start(m, 0, 0, beats_per_line, height)
            centre.start(m, self.centre_lag_beats, self.centre_lines, beats_per_line, height)
            out.start(m, self.lag_beats, lag, beats_per_line, height)

    def _output(self, m, count_error, advance, beat_out, pixels_out, threshold, tags):
        """The error count and the output beat's registers."""
        # The count lags a cycle behind the error, off the enables' critical path.
        error_seen = Signal()
        m.d.sync += error_seen.eq(count_error)
        with m.If(error_seen):
            m.d.sync += self.errors.eq(self.errors + 1)

        with m.If(advance):
            m.d.sync += [
                self.o.valid.eq(beat_out),
                self.o.payload.pixels.eq(pixels_out),
                self.o.payload.threshold.eq(threshold),
                self.o.payload.tags.eq(tags),
            ]


class _Columns:
    """Where the interior's columns end, per lane, in beats of a line.

    Lane L's pixel in beat x is x * lanes + L. It lies in the interior, border <= pixel <
    width - border, for first(L) <= x < line_beats - stop(L), where first(L) =
    ceil((border - L) / lanes) and stop(L) = floor((border + L) / lanes) (the width is a
    multiple of lanes). The last beats before each distinct stop are registers set with the
    SOF, so that the column flags need equality tests only.
    """

    def __init__(self, lanes, max_beats, border):
        self.lanes = lanes
        self.first = [max(0, -(-(border - lane) // lanes)) for lane in range(lanes)]
        self.stop = [(border + lane) // lanes for lane in range(lanes)]
        # The beat a lane's flag falls after; a stop of 0 is the line's end itself.
        self.last_beat = {stop: Signal(range(max_beats), name=f"interior_last_beat_{stop}",
                                       reset_less=True)
                          for stop in set(self.stop) if stop}

    def start(self, m, line_beats):
        m.d.sync += [last.eq(line_beats - (stop + 1)) for stop, last in self.last_beat.items()]


class _Position:
    """A raster position that steps along the frame, with its two end tests kept in registers
    so that the control logic, which decides every clock enable, does not wait for them."""

    def __init__(self, name, x_range, y_range, rows=None, columns=None):
        self.x = Signal(x_range, name=f"{name}_x")
        self.y = Signal(y_range, name=f"{name}_y")
        self.line_end = Signal(name=f"{name}_line_end")      # x == width - 1
        self.last_line = Signal(name=f"{name}_last_line")    # y == height - 1
        # rows = (first, last): ``inside_rows`` is high while first <= y <= last, where last
        # is a register, or None for the frame's last line. columns: a _Columns, whose range
        # ``inside_columns`` follows per lane. Both start low: they are set at the start of
        # a line, so the first line they matter on is the one after a start.
        self.rows = rows
        self.columns = columns
        self.inside_rows = Signal(name=f"{name}_inside_rows")
        lanes = columns.lanes if columns else 0
        self.inside_columns = Signal(lanes, name=f"{name}_inside_columns")

    def start(self, m, beats_behind, lines_behind, width, height):
        """Set up the position of the beat after the SOF beat, for a position ``lines_behind``
        lines and ``beats_behind`` beats behind the newest one (in a line of ``width``
        beats)."""
        # The newest beat is at (1, 0) now: this position is at x = 1 - beats_behind, on the
        # line before if that is negative.
        # The end tests are worked out, not computed: x == width - 1 is a constant when x
        # counts back from the line's end (a frame that is not too narrow has x >= 0), and
        # with x and y constants each is an equality of width or height with a constant, not
        # a subtraction and then a comparison, on the path from the frame size.
        if beats_behind >= 2:
            x, y = width - (beats_behind - 1), -(lines_behind + 1)
            line_end = C(beats_behind == 2, 1)
        else:
            x, y = 1 - beats_behind, -lines_behind
            line_end = width == x + 1
        m.d.sync += [self.x.eq(x), self.y.eq(y),
                     self.line_end.eq(line_end), self.last_line.eq(height == y + 1),
                     self.inside_rows.eq(0), self.inside_columns.eq(0)]

    def step(self, m, beat_before_last, line_before_last):
        # The flags are written on every step as set/clear logic, not under Ifs of their own:
        # Yosys would turn those Ifs into the flip-flops' enables, a chain of gates in front of
        # every enable of the position; this way all its registers load on one enable.
        def kept(flag, set_when, clear_when):
            """flag after a step: set, then cleared (a clear wins)."""
            return (flag | set_when) & ~clear_when

        with m.If(self.line_end):
            m.d.sync += [self.x.eq(0), self.y.eq(self.y + 1), self.line_end.eq(0),
                         self.last_line.eq(self.y == line_before_last)]
            if self.rows is not None:
                # The row after y is inside from first on, and no longer after last.
                first, last = self.rows
                m.d.sync += self.inside_rows.eq(kept(
                    self.inside_rows, self.y == first - 1,
                    self.last_line if last is None else self.y == last))
            if self.columns is not None:
                m.d.sync += self.inside_columns.eq(Cat(
                    first == 0 for first in self.columns.first))
        with m.Else():
            m.d.sync += [self.x.eq(self.x + 1), self.line_end.eq(self.x == beat_before_last)]
            if self.columns is not None:
                # Beat x + 1 is inside from first on, and no longer after the last beat. Both
                # can hold at once only for a lane with no interior pixels: it stays outside.
                columns = self.columns
                for lane in range(columns.lanes):
                    first, stop = columns.first[lane], columns.stop[lane]
                    # first 0: the flag was set at the line's start; stop 0: it stays up to
                    # the line's end.
                    m.d.sync += self.inside_columns[lane].eq(kept(
                        self.inside_columns[lane], self.x == first - 1 if first else C(0, 1),
                        self.x == columns.last_beat[stop] if stop else C(0, 1)))
