"""The streaming FAST processor: all stages in a chain (Kraft 2008 fig. 2)."""

from dataclasses import dataclass

from amaranth.hdl import Cat, Module, Signal
from amaranth.lib import stream, wiring
from amaranth.lib.fifo import SyncFIFOBuffered
from amaranth.lib.wiring import In, Out

from .. import spec
from .geometry import GRID_MIN_CELL_WIDTH, MIN_SIZE, beats_behind, min_width
from .layouts import (
    LANES,
    THRESHOLD_BITS,
    dense_layout,
    input_layout,
    keypoint_layout,
    queued_layout,
)
from .pipeline import KEEP, PerLane
from .stages.candidate import Candidate
from .stages.frame_sync import FrameSync
from .stages.grid import KeypointGrid
from .stages.harris import HarrisSums
from .stages.keypoints import KeypointList
from .stages.line_memory import DP16KD_MAX_DEPTH, in_dp16kd_blocks
from .stages.nms import NonMaxSuppression
from .stages.orb_features import OrbFeatures
from .stages.prefilter import Prefilter
from .stages.thresholder import Thresholder
from .stages.window import Window

__all__ = ["FastProcessor", "ProcessorConfig", "MAX_WIDTH_LIMIT", "MAX_HEIGHT_LIMIT",
           "TOP_NAME", "GRID_MAX_PER_CELL_LIMIT"]

#: The Verilog module name the processor is generated under unless told otherwise.
TOP_NAME = "cornerpipe_fast"

#: Output queue depth: the pipeline stalls as a whole when it is nearly full. Six beats: the
#: enable is decided two cycles ahead with room for three (_enable_copies), so a stall comes
#: once a queue holds four, where the decision a cycle ahead with 4 beats stalled at three.
#: (With 5, a queue read on every cycle never stalls the pipeline either, but the keypoint
#: list's waits for clustered corners cost more: 132341 cycles for the 8-lane 1024 x 1024
#: frame of cornerpipe.synth.frame_image, against 131959 with 6 and 132148 before.)
OUTPUT_QUEUE_DEPTH = 6
#: The widest line the line buffers may be generated for: the deepest an ECP5 DP16KD block
#: holds, and far more block RAM per line buffer than the iCE40 parts have. A bound checked
#: before anything is elaborated, so that a mistyped width cannot take all memory.
MAX_WIDTH_LIMIT = DP16KD_MAX_DEPTH
#: The tallest frame: the height costs only counter bits, but the bound keeps them sane.
MAX_HEIGHT_LIMIT = 1 << 16
#: The most keypoints per cell a grid may be generated for: each is a slot of every word of
#: the grid's two memories.
GRID_MAX_PER_CELL_LIMIT = 16
#: Frames whose grid settings are kept: the one in the grid and the next; a third frame's SOF
#: waits until the first frame's end beat has left the grid.
GRID_FRAMES = 2
#: Frames whose settings the ORB unit keeps (an SOF waits for room), as the grid.
ORB_FRAMES = 2


def _check_size(name, value, least, most, why=""):
    value = spec.check_integer(name, value, least=least,
                               expected=f"an integer of at least {least}{why}")
    if value > most:
        raise spec.ParameterError(name, f"must be at most {most}, not {value}")
    return value


@dataclass(frozen=True)
class ProcessorConfig:
    """Everything fixed when a processor is generated. Cheap to make: a Verilator build is
    looked up by it without elaborating any gateware.

    :meth:`create` is the one place where the processor's parameters are checked; the CLI,
    :func:`cornerpipe.simulate` and :func:`cornerpipe.synth.synthesize` call it (and
    :meth:`check_frame` for a frame's size) and at most reword its messages.
    """
    max_width: int
    max_height: int
    options: spec.DetectorOptions
    lanes: int = 1
    #: A register behind the window's block RAM reads too (the NMS's always have one): a
    #: cycle more in the window, for FPGAs whose block RAMs deliver their data late (ECP5).
    #: See LineBuffers.
    registered_rams: bool = False
    #: The keypoint-list output. Without it the processor has the paper's interface, the dense
    #: stream only, and saves the list's counters and the frame-end flag it needs.
    keypoints: bool = True
    #: The line buffers in ECP5 DP16KD blocks instantiated with their output register, which
    #: is then the register of ``registered_rams``. For ECP5 synthesis; simulators need a model
    #: of the primitive (the Verilator builds include one).
    ecp5_block_rams: bool = False
    #: The grid on the keypoint list (gateware/stages/grid.py), keeping at most this many
    #: keypoints per cell (the runtime ``per_cell`` up to it); 0, no grid.
    grid_max_per_cell: int = 0
    #: The Harris sums of each keypoint on the keypoint list (stages.harris.HarrisSums, beside
    #: the window, with line buffers of its own): needs the keypoint list and an NMS.
    harris: bool = False
    #: The runtime ``width`` and ``height`` always fit, checked by whoever drives them (the IP
    #: core's register slave refuses a WIDTH or HEIGHT that does not): FrameSync leaves its
    #: size check out, and never counts a frame for its size.
    sizes_checked: bool = False
    #: ORB features on the keypoint list (stages.orb_features.OrbFeatures: each keypoint
    #: inside the runtime ``edge`` with its orientation bin and descriptor): needs ``harris``.
    orb: bool = False

    @classmethod
    def create(cls, *, max_width=512, max_height=4096, options=None,
               preset=spec.DEFAULT_PRESET, arc_length=None, score=None, nms=None, nms_ties=None,
               prefilter=None, lanes=1, registered_rams=False, keypoints=True,
               ecp5_block_rams=False, grid_max_per_cell=0, harris=False, sizes_checked=False,
               orb=False):
        """The checked configuration. ``options`` (a :class:`~cornerpipe.spec.DetectorOptions`,
        checked when it was made) gives the detector options at once, instead of ``preset``
        and its overrides."""
        lanes = spec.check_integer("lanes", lanes, choices=LANES)
        least = min_width(lanes)
        _check_size("max_width", max_width, least, MAX_WIDTH_LIMIT,
                    f" (three beats at lanes {lanes})" if least > MIN_SIZE else "")
        _check_size("max_height", max_height, MIN_SIZE, MAX_HEIGHT_LIMIT)
        if max_width % lanes:
            raise spec.ParameterError("max_width", f"must be a multiple of {{lanes}} ({lanes}), "
                                                   f"not {max_width}", mentions=("lanes",))
        options = spec.resolve_options(preset if options is None else options,
                                       arc_length=arc_length, score=score, nms=nms,
                                       nms_ties=nms_ties, prefilter=prefilter)
        for name, value in (("registered_rams", registered_rams), ("keypoints", keypoints),
                            ("ecp5_block_rams", ecp5_block_rams), ("harris", harris),
                            ("sizes_checked", sizes_checked), ("orb", orb)):
            if not isinstance(value, bool):
                raise ValueError(f"{name} must be True or False, not {value!r}")
        if ecp5_block_rams and not registered_rams:
            raise ValueError("ecp5_block_rams needs registered_rams: the DP16KD output "
                             "register is the register behind each read")
        grid_max_per_cell = spec.check_integer("grid_max_per_cell", grid_max_per_cell, least=0,
                                               most=GRID_MAX_PER_CELL_LIMIT)
        if grid_max_per_cell and not keypoints:
            raise ValueError("grid_max_per_cell needs keypoints=True: the grid selects from the "
                             "keypoint list")
        if harris and not (keypoints and options.nms):
            raise spec.ParameterError("harris", "needs the keypoint list and an NMS of 3 or 5 "
                                                "(the 9 x 9 neighbourhood must have arrived by "
                                                "the time a pixel leaves the NMS)")
        if orb and not harris:
            raise spec.ParameterError("orb", "needs harris=True (a feature's response is its "
                                             "Harris response)")
        if orb and grid_max_per_cell:
            raise spec.ParameterError("orb", "cannot be combined with a grid yet")
        return cls(max_width, max_height, options, lanes, registered_rams, keypoints,
                   ecp5_block_rams, grid_max_per_cell, harris, sizes_checked, orb)

    def check_frame(self, width, height):
        """Reject a frame size this processor does not take (it would count the frame as
        malformed): a width that is not a multiple of ``lanes`` or is below
        ``min_width(lanes)``, and a width or height above ``max_width`` / ``max_height``: a
        :class:`~cornerpipe.spec.ParameterError` that names the settings it breaks."""
        least = min_width(self.lanes)
        if width % self.lanes or width < least:
            raise spec.ParameterError(None, f"the frame width {width} must be a multiple of "
                                            f"{{lanes}} ({self.lanes}) and at least {least}",
                                      mentions=("lanes",))
        if width > self.max_width:
            raise spec.ParameterError(None, f"the frame is {width} pixels wide, more than "
                                            f"{{max_width}} {self.max_width}",
                                      mentions=("max_width",))
        if not MIN_SIZE <= height <= self.max_height:
            raise spec.ParameterError(None, f"the frame is {height} pixels high; it must be at "
                                            f"least {MIN_SIZE} and at most {{max_height}} "
                                            f"{self.max_height}", mentions=("max_height",))

    @property
    def prefilter_radius(self):
        return spec.prefilter_radius(self.options.prefilter)

    @property
    def dp16kd_blocks(self):
        """Whether the line buffers are DP16KD instances, which only a simulator with a model of
        the primitive runs (every line buffer holds max_width / lanes words)."""
        return in_dp16kd_blocks(self.max_width // self.lanes, self.ecp5_block_rams)

    @property
    def route_registers(self):
        """Whether the pipeline has the registers that give a route a cycle of its own: the
        thresholder's subtractions (and a copy of the bounds for each half of the circle),
        and the NMS's register in the fabric behind its block RAMs. They were the critical
        paths of the processors of several lanes, and of one lane on the ECP5 (whose
        ``registered_rams`` is on); a processor of one lane without ``registered_rams`` (the
        iCE40's) gains nothing from them and pays their flip-flops, and its thresholder then
        takes the bounds complemented (docs/architecture.md, "The route registers", has the
        figures)."""
        return self.lanes > 1 or self.registered_rams

    @property
    def lane_enables(self):
        """The per-lane stages' enables (the thresholder's and the candidate stage's): one a
        lane with the max-threshold score at several lanes, whose pipeline placement spreads
        wider (its arc minima hold more than twice the flip-flops a lane of the SAD score's;
        docs/architecture.md, "Output queue and the stall rule", has the figures); else one
        a stage (the keyword left out, so that the other processors' Verilog is as it
        was)."""
        return {"enable_per_lane": True} \
            if self.lanes > 1 and self.options.score == "max-threshold" else {}

    @property
    def lag(self):
        """Lines between an input beat and the output beat that leaves with it."""
        return spec.RADIUS + self.prefilter_radius + self.options.nms_radius

    @property
    def lag_beats(self):
        """Beats (on top of ``lag`` lines) between an input beat and the output beat that leaves
        with it: the prefilter's, the window's and the NMS's reach to the right, each rounded
        up to beats."""
        return (beats_behind(self.prefilter_radius, self.lanes)
                + beats_behind(spec.RADIUS, self.lanes)
                + beats_behind(self.options.nms_radius, self.lanes))

    def cycles_per_frame(self, width, height):
        """Clock cycles from the first input beat to the last output beat of a ``width`` x
        ``height`` frame with no stalls. Exact without the keypoint list; with it, beats with
        corners close behind one another hold the stream back a few cycles per keypoint."""
        line = width // self.lanes
        return line * height + self.lag * line + self.lag_beats + self.latency

    def stages(self):
        """The pipeline in order: {name: (stage class, its parameters)}, from which
        FastProcessor builds it and its latency is summed."""
        options, lanes = self.options, self.lanes
        route = dict(route_registers=self.route_registers)
        rams = dict(registered_rams=self.registered_rams, ecp5_block_rams=self.ecp5_block_rams)
        # Without a prefilter, the stages and their parameters are those from before there
        # were prefilters: the same Verilog.
        front = {"framesync": (FrameSync, dict(
            max_width=self.max_width, max_height=self.max_height, lag=self.lag, lanes=lanes))}
        if self.sizes_checked:
            front["framesync"][1]["sizes_checked"] = True
        if options.prefilter is not None:
            front["framesync"][1]["prefilter_radius"] = self.prefilter_radius
            front["prefilter"] = (Prefilter, dict(name=options.prefilter,
                                                  max_width=self.max_width, lanes=lanes, **rams))
        return {
            **front,
            "window": (Window, dict(max_width=self.max_width, lanes=lanes, **rams, **route)),
            "thresholder": (PerLane, dict(stage=Thresholder, lanes=lanes, **route,
                                          **self.lane_enables)),
            "candidate": (PerLane, dict(stage=Candidate, lanes=lanes, score=options.score,
                                        arc_length=options.arc_length,
                                        **self.lane_enables)),
            "nms": (NonMaxSuppression, dict(size=options.nms, ties=options.nms_ties,
                                            score=options.score, max_width=self.max_width,
                                            lanes=lanes, ecp5_block_rams=self.ecp5_block_rams,
                                            **route)),
        }

    def harris_sums(self):
        """The Harris unit beside the pipeline (``harris``): (its class, its parameters). It
        takes the beats the window takes and delivers each output pixel's sums with that
        pixel's beat out of the NMS."""
        behind_front = list(self.stages().values())[1:]
        return HarrisSums, dict(
            latency=sum(stage.latency_for(**parameters) for stage, parameters in behind_front),
            lag=self.lag, lag_beats=self.lag_beats, max_width=self.max_width,
            max_height=self.max_height, lanes=self.lanes,
            registered_rams=self.registered_rams, ecp5_block_rams=self.ecp5_block_rams)

    def keypoint_layout(self):
        """The payload of the ``keypoints`` output: the keypoint list's beat, with ``orb``
        its features too (:func:`.layouts.keypoint_layout`)."""
        return keypoint_layout(self.options.score, max_width=self.max_width,
                               max_height=self.max_height, harris=self.harris, orb=self.orb)

    def orb_features(self):
        """The ORB unit on the keypoint list (``orb``): (its class, its parameters)."""
        listed = keypoint_layout(self.options.score, max_width=self.max_width,
                                 max_height=self.max_height, harris=self.harris)
        return OrbFeatures, dict(keypoint_shape=listed, lag=self.lag, lag_beats=self.lag_beats,
                                 max_width=self.max_width, max_height=self.max_height,
                                 lanes=self.lanes, frames=ORB_FRAMES)

    @property
    def latency(self):
        """Clock cycles from a pixel entering to its beat leaving with no stalls, on top of
        the ``lag`` lines and pixels: the stages' latencies and 2 for the output queue."""
        return sum(stage.latency_for(**parameters)
                   for stage, parameters in self.stages().values()) + 2


def _enable_copies(m, levels, count):
    """``count`` registers, each 1 two cycles after the output queues' ``levels`` left room
    for three more beats in each: the pipeline's enable, one copy per stage.

    The decision is a register beside the queues, at the end of the pipeline; each stage's
    copy is a register of it, which placement puts beside the stage, so the enable has a
    cycle to cross the chip and another to fan out across its stage. Decided from the queues
    one cycle ahead, each copy sat between the queues and its stage: at 8 lanes on the ECP5
    the copy of the front end (FrameSync) was 2.7 to 2.9 ns of routing from its sinks, and
    with the gates behind it the critical path (192.4 MHz on seeds 1 and 2). And before a
    copy per stage, one register driving every stage's enable was (7.9 ns of routing to the
    window's thousands of flip-flops). The copies are equal, so the synthesis script keeps
    them apart (pipeline.KEEP). Two cycles ahead, a queue may take two more beats before a
    stall arrives, hence the room for three."""
    decided = Signal(init=1, name="advance")
    m.d.sync += decided.eq(
        Cat(level <= OUTPUT_QUEUE_DEPTH - 3 for level in levels).all())
    copies = []
    for index in range(count):
        copy = Signal(init=1, name=f"advance_{index}", attrs=KEEP)
        m.d.sync += copy.eq(decided)
        copies.append(copy)
    return copies


class FastProcessor(wiring.Component):
    """FAST corner detection on a pixel stream, ``lanes`` pixels per clock.

    Parameters (generation time): ``max_width`` (line buffer depth), ``max_height``,
    ``lanes`` (1, 2, 4, 8 or 16 pixels per beat) and the detection options of
    :func:`cornerpipe.spec.resolve_options` (a preset, overridden by any explicit
    ``arc_length``, ``score``, ``nms``, ``nms_ties``, and a ``prefilter``, a stage of its own
    before the window); or a :class:`ProcessorConfig`.

    Ports: ``i``, a stream of beats of ``lanes`` consecutive pixels in raster order with
    ``sof`` on the first beat and ``eol`` on the last beat of each line; ``o``, one beat per
    input beat in the same order, per lane: ``corner`` (after NMS), ``candidate`` (the segment
    test before NMS), ``score``, ``sof`` and ``eol``; ``keypoints``, one beat per corner that
    survives NMS (x, y, score, count) and an end beat per frame. Each output has a queue of
    its own: a stall on either holds the other back once its queue is full (a few beats), and
    the input too.
    ``threshold``, ``width`` (a multiple of ``lanes``) and ``height`` are runtime inputs: a
    frame takes them as they were in the cycle before its SOF is taken, whatever they are in
    any other cycle (docs/spec.md, "Runtime inputs"). ``errors`` counts malformed frames.
    With ``grid_max_per_cell``, ``cell_width`` (at least :data:`.geometry.GRID_MIN_CELL_WIDTH`),
    ``cell_height`` and ``per_cell`` are taken the same way, and ``keypoints`` gives the best
    ``per_cell`` keypoints of each cell (:mod:`.stages.grid`).
    """

    def __init__(self, config=None, **parameters):
        if config is None:
            config = ProcessorConfig.create(**parameters)
        elif parameters:
            raise TypeError("give either a ProcessorConfig or keyword parameters, not both")
        self.config = config
        self.max_width = config.max_width
        self.max_height = config.max_height
        self.options = config.options
        self.lanes = config.lanes
        self.lag = config.lag
        self.latency = config.latency
        score = self.options.score
        listing = {"keypoints": Out(stream.Signature(config.keypoint_layout()))} \
            if config.keypoints else {}
        features = {"edge": In(range(max(self.max_width, self.max_height) + 1)),
                    "features_dropped": Out(16)} if config.orb else {}
        grid = {"cell_width": In(range(self.max_width + 1)),
                "cell_height": In(range(self.max_height + 1)),
                "per_cell": In(range(config.grid_max_per_cell + 1))} \
            if config.grid_max_per_cell else {}
        super().__init__({
            "i": In(stream.Signature(input_layout(self.lanes))),
            "o": Out(stream.Signature(dense_layout(score, self.lanes))),
            **listing,
            "threshold": In(THRESHOLD_BITS),
            "width": In(range(self.max_width + 1)),
            "height": In(range(self.max_height + 1)),
            "errors": Out(16),
            **grid,
            **features,
        })

    def elaborate(self, platform):
        m = Module()
        stages = {name: stage(**parameters)
                  for name, (stage, parameters) in self.config.stages().items()}
        for name, stage in stages.items():
            m.submodules[name] = stage
        stages = list(stages.values())
        front, nms = stages[0], stages[-1]
        if self.config.harris:
            stage, parameters = self.config.harris_sums()
            m.submodules.harris = harris = stage(**parameters)
            # Beside the window, on the front end's beats; the frame's height is latched with
            # each SOF the front end takes, as there.
            m.d.comb += [harris.i.valid.eq(front.o.valid), harris.i.payload.eq(front.o.payload),
                         harris.height.eq(self.height),
                         harris.start.eq(front.i.valid & front.i.ready & front.i.payload.sof)]
            stages.append(harris)

        wiring.connect(m, wiring.flipped(self.i), front.i)
        m.d.comb += [
            front.threshold.eq(self.threshold),
            front.width.eq(self.width),
            front.height.eq(self.height),
            self.errors.eq(front.errors),
        ]
        # Beats whose output pixel lies outside the frame (the lag at the start of a frame)
        # are dropped here; all others go to the output queues: one for the dense stream and,
        # with the keypoint list, one in front of the list. The whole pipeline advances on one
        # registered enable, decided two cycles ahead from the queues' levels: with room for
        # three more beats in each it may advance, whatever their readers do meanwhile (see
        # _enable_copies and OUTPUT_QUEUE_DEPTH). The external readies thus reach only the
        # queues, and no logic sits before the enables' wide fanout. A queue per reader,
        # rather than one queue forked to both, keeps each queue's read enable a gate or two
        # from registers: through a fork, the list's ready, the fork's handshake and the
        # queue's read enable were the critical path at 8 lanes on the ECP5 (5.0 ns).
        score, lanes = self.options.score, self.lanes
        m.submodules.output_queue = queue = SyncFIFOBuffered(
            width=dense_layout(score, lanes).size, depth=OUTPUT_QUEUE_DEPTH)
        queues = [queue]
        if self.config.keypoints:
            m.submodules.keypoint_queue = keypoint_queue = SyncFIFOBuffered(
                width=queued_layout(score, lanes, self.config.harris).size,
                depth=OUTPUT_QUEUE_DEPTH)
            queues.append(keypoint_queue)
        # Each stage stalls on its own copy of the enable (they are equal on every cycle), so
        # the ready between two stages is not a wire any more; valid and payload are. A
        # stage whose lanes stall apart (PerLane's enable_per_lane) takes a copy a lane.
        lane_enables = [len(stage.enables) if hasattr(stage, "enables") else 0
                        for stage in stages]
        copies = _enable_copies(m, [each.w_level for each in queues],
                                len(stages) + sum(lane_enables) + self.config.orb)
        if self.config.orb:
            # The ORB unit's rings take the front end's beats as the pipeline moves on.
            features_advance = copies.pop()
        # The stages' copies first, so that a processor without lanes of their own has the
        # names it had; then the lanes'.
        advance, lane_copies = copies[:len(stages)], iter(copies[len(stages):])
        for stage, enable, count in zip(stages, advance, lane_enables):
            m.d.comb += stage.o.ready.eq(enable)
            if count:
                m.d.comb += stage.enables.eq(Cat(next(lane_copies) for _ in range(count)))
        chain = stages[:-1] if self.config.harris else stages
        for upstream, downstream in zip(chain, chain[1:]):
            m.d.comb += [downstream.i.valid.eq(upstream.o.valid),
                         downstream.i.payload.eq(upstream.o.payload)]
        pixels = Signal(dense_layout(score, lanes))
        for lane in range(lanes):
            m.d.comb += pixels[lane].eq(nms.o.payload[lane].pixel)
        emit = nms.o.payload[0].emit & advance[-1]      # emit: valid and inside
        m.d.comb += [
            queue.w_data.eq(pixels),
            queue.w_en.eq(emit),
            self.o.valid.eq(queue.r_rdy),
            self.o.payload.eq(queue.r_data),
            queue.r_en.eq(self.o.ready),
        ]
        if not self.config.keypoints:
            return m

        # The keypoint list reads its own copy of each beat, with whether it ends its frame
        # and whether any of its lanes is a corner. A stall of either reader holds the other
        # back once that one's queue is full, and the pipeline and the input with it.
        m.submodules.keypoint_list = keypoints = KeypointList(
            score=score, lanes=lanes, max_width=self.max_width, max_height=self.max_height,
            harris=self.config.harris)
        queued = Signal(queued_layout(score, lanes, self.config.harris))
        m.d.comb += [
            queued.pixels.eq(pixels),
            queued.eof.eq(nms.o.payload[lanes - 1].eof),
            queued.any_corner.eq(Cat(out.pixel.corner for out in nms.o.payload) != 0),
            *([queued.harris.eq(harris.o.payload)] if self.config.harris else []),
            keypoint_queue.w_data.eq(queued),
            keypoint_queue.w_en.eq(emit),
            keypoints.i.valid.eq(keypoint_queue.r_rdy),
            keypoints.i.payload.eq(keypoint_queue.r_data),
            keypoint_queue.r_en.eq(keypoints.i.ready),
        ]
        if self.config.orb:
            self._orb(m, keypoints.o, front, features_advance)
            return m
        if not self.config.grid_max_per_cell:
            wiring.connect(m, keypoints.o, wiring.flipped(self.keypoints))
            return m
        self._grid(m, keypoints.o, front.i)
        return m

    def _orb(self, m, listed, front, advance):
        """The ORB unit between the keypoint list and the ``keypoints`` output, on the front
        end's beats, with each frame's size and ``edge`` as they were in the cycle before its
        SOF is taken, queued until the frame's end beat has left the unit. An SOF waits while
        that queue is full."""
        stage, parameters = self.config.orb_features()
        m.submodules.orb = features = stage(**parameters)
        waits = self.i.payload.sof & ~features.room
        m.d.comb += [
            features.beats.eq(front.o.payload), features.beats_valid.eq(front.o.valid),
            features.advance.eq(advance),
            front.i.valid.eq(self.i.valid & ~waits),
            self.i.ready.eq(front.i.ready & ~waits),
            features.start.eq(front.i.valid & front.i.ready & self.i.payload.sof),
            features.width.eq(self.width), features.height.eq(self.height),
            features.edge.eq(self.edge), self.features_dropped.eq(features.dropped),
        ]
        wiring.connect(m, listed, features.i)
        wiring.connect(m, features.o, wiring.flipped(self.keypoints))

    def _grid(self, m, listed, front):
        """The grid between the keypoint list and the ``keypoints`` output, and its settings:
        as they were in the cycle before each SOF is taken, queued until the frame's end beat
        has left the grid. An SOF waits while the queue is full."""
        config = self.config
        m.submodules.grid = grid = KeypointGrid(
            listed.payload.shape(), rank="score", max_per_cell=config.grid_max_per_cell,
            max_width=self.max_width, max_height=self.max_height,
            min_cell_width=GRID_MIN_CELL_WIDTH)
        settings = Cat(self.cell_width, self.cell_height, self.per_cell)
        m.submodules.grid_settings = queue = SyncFIFOBuffered(width=len(settings),
                                                               depth=GRID_FRAMES)
        before = Signal.like(settings)
        m.d.sync += before.eq(settings)
        # The handshake into the front end, connected in elaborate, redriven here (the later
        # assignment wins): only with a grid does the input's ready depend on its SOF flag.
        # The rank is the score until the keypoint beat carries another response.
        waits = self.i.payload.sof & ~queue.w_rdy
        m.d.comb += [
            front.valid.eq(self.i.valid & ~waits),
            self.i.ready.eq(front.ready & ~waits),
            queue.w_en.eq(front.valid & front.ready & self.i.payload.sof),
            queue.w_data.eq(before),
            Cat(grid.cell_width, grid.cell_height, grid.per_cell).eq(queue.r_data),
            queue.r_en.eq(grid.frame_done),
        ]
        wiring.connect(m, listed, grid.i)
        wiring.connect(m, grid.o, wiring.flipped(self.keypoints))
