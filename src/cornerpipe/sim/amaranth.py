"""The stream bench in Amaranth's simulator: a :class:`StreamSource` drives beats into a
component's ``i``, a :class:`StreamSink` takes them from its ``o`` (and another from a
processor's ``keypoints``), and :func:`run_bench` runs the pieces a test composes into one
:class:`~cornerpipe.sim.StreamRun`. Like cocotbext-axi's ``AxiStreamSource`` and
``AxiStreamSink``, the source leaves gaps and the sink stalls where their pause generators say
(:func:`pauses` gives random ones).

The pieces run as separate async testbenches that each count their own clock ticks from the
same start, so an accepted input and a delivered output can be compared in cycles. While the
source leaves a gap it drives random junk on the payload: a component must ignore the payload
whenever ``valid`` is low. Payloads are raw integers packed by their layouts (:mod:`.codec`),
much faster than field-by-field access.
"""

import itertools
import random

from amaranth.hdl import Value
from amaranth.sim import Simulator

from . import StreamRun

#: The runtime inputs a frame's settings give, in order (``edge`` only with ORB features).
RUNTIME_INPUTS = ("threshold", "width", "height", "edge")

__all__ = ["CLOCK_PERIOD", "RESET", "StreamSource", "StreamSink", "pauses", "stall_rule",
           "run_bench", "settings_hook", "run_amaranth"]

#: The simulated clock's period in seconds, what the waveforms (VCD) show; Verilator's
#: traced builds show the same (cornerpipe.sim.verilator.TRACE_TIMESCALE).
CLOCK_PERIOD = 10e-9

#: An item of a source's beats that asserts its reset signal for one cycle instead of a beat.
RESET = object()


def pauses(chance, seed):
    """A pause generator: true on each cycle with probability ``chance``, drawn from ``seed``."""
    rng = random.Random(seed)
    while True:
        yield rng.random() < chance


class StreamSource:
    """Drives the raw payloads ``beats`` into ``stream`` (a component's ``i``).

    Before each beat is offered, the source leaves a gap for every true value that ``pause``
    (a pause generator, default none) gives; a beat once offered stays until it is taken.
    ``before(ctx, index)`` runs before beat ``index`` is first offered (to drive side inputs);
    when it returns true the beat is offered a cycle later (the processor takes a frame's size
    from the cycle before its SOF is taken). A :data:`RESET` item drives ``reset`` high for one
    cycle. The junk on the payload during gaps is drawn from ``seed``. ``accepted`` and
    ``resets`` collect the cycles of the transfers and of the resets.
    """

    def __init__(self, stream, beats, *, pause=None, before=None, reset=None, seed=0):
        self.stream, self.beats, self.before, self.reset = stream, beats, before, reset
        self.pause = itertools.repeat(False) if pause is None else iter(pause)
        self.junk = random.Random(seed)
        self.accepted, self.resets = [], []
        self.done = False

    async def testbench(self, ctx):
        stream, payload = self.stream, Value.cast(self.stream.payload)
        cycle = index = 0

        async def tick():
            nonlocal cycle
            *_, ready = await ctx.tick().sample(stream.ready)
            cycle += 1
            return ready

        for beat in self.beats:
            if beat is RESET:
                ctx.set(stream.valid, 0)
                ctx.set(self.reset, 1)
                self.resets.append(cycle)
                await tick()
                ctx.set(self.reset, 0)
                continue
            if self.before is not None and self.before(ctx, index):
                ctx.set(stream.valid, 0)
                await tick()
            while next(self.pause):
                ctx.set(stream.valid, 0)
                ctx.set(payload, self.junk.getrandbits(len(payload)))
                await tick()
            ctx.set(payload, beat)
            ctx.set(stream.valid, 1)
            while not await tick():
                pass
            self.accepted.append(cycle - 1)
            index += 1
        ctx.set(stream.valid, 0)
        self.done = True


class StreamSink:
    """Takes raw payloads from ``stream`` (a component's ``o``, or a processor's
    ``keypoints``), with ``ready`` low on the cycles that ``pause`` gives true.

    The sink is done once its ``after`` source (if any) is done and then ``count`` beats have
    arrived (with ``last``, a bit offset in the payload: ``count`` beats with that bit set, the
    ends of frames), or, with ``count`` None, nothing has arrived for ``idle`` cycles, on it or
    on the other sinks of its :func:`run_bench` (a sparse keypoint list must not stop being
    read while the dense output still flows). ``payloads`` and ``delivered`` collect the beats
    and the cycles they arrived on.
    """

    def __init__(self, stream, *, pause=None, after=None, count=None, last=None, idle=200):
        self.stream, self.after, self.count, self.last, self.idle = \
            stream, after, count, last, idle
        self.pause = itertools.repeat(False) if pause is None else iter(pause)
        self.payloads, self.delivered = [], []
        self.ends = 0
        self.done = False
        self.peers = [self]   # the sinks whose arrivals keep an idle-ended sink going

    def _complete(self, cycle):
        if self.after is not None and not self.after.done:
            return False
        if self.count is None:
            latest = max((peer.delivered[-1] for peer in self.peers if peer.delivered),
                         default=-1)
            return cycle - 1 - latest > self.idle
        return (len(self.payloads) if self.last is None else self.ends) >= self.count

    async def testbench(self, ctx):
        stream, payload = self.stream, Value.cast(self.stream.payload)
        cycle = 0
        while not self._complete(cycle):
            ready = not next(self.pause)
            ctx.set(stream.ready, ready)
            *_, valid, word = await ctx.tick().sample(stream.valid, payload)
            if valid and ready:
                self.payloads.append(word)
                self.delivered.append(cycle)
                if self.last is not None:
                    self.ends += (word >> self.last) & 1
            cycle += 1
        self.done = True


def stall_rule(dut):
    """A check for :func:`run_bench`: on every cycle ``i.ready`` equals ``o.ready`` (the stall
    rule of a pipeline stage)."""
    async def testbench(ctx):
        cycle = 0
        async for *_, i_ready, o_ready in ctx.tick().sample(dut.i.ready, dut.o.ready):
            assert i_ready == o_ready, f"i.ready != o.ready on cycle {cycle}"
            cycle += 1
    return testbench


def run_bench(dut, source, sink, *, keypoints=None, errors=None, checks=(), top=None,
              max_cycles=200_000, vcd=None):
    """Simulate ``top`` (default ``dut``, e.g. ``ResetInserter(reset)(dut)``) with ``source``
    and ``sink``, and the ``keypoints`` sink if given, until the sinks are done.

    ``checks`` are testbenches that run beside them (e.g. :func:`stall_rule`); ``errors`` is a
    signal whose value at the end is the run's ``errors``. A run longer than ``max_cycles`` is
    a hang and fails. ``vcd`` names a waveform file to write.
    """
    if keypoints is None and hasattr(dut, "keypoints"):
        # An unread keypoint list fills its queue and holds the whole processor back.
        raise ValueError("keypoints must be a StreamSink for the dut's keypoint list, not None")
    sinks = [sink] if keypoints is None else [sink, keypoints]
    for each in sinks:
        each.peers = sinks
    final = {}

    async def watchdog(ctx):
        for _ in range(max_cycles):
            await ctx.tick()
        raise AssertionError(f"no end after {max_cycles} cycles: {len(source.accepted)} of "
                             f"{len(source.beats)} beats in, {len(sink.payloads)} out")

    async def finish(ctx):
        while not all(each.done for each in sinks):
            await ctx.tick()
        if errors is not None:
            final["errors"] = ctx.get(errors)

    simulator = Simulator(dut if top is None else top)
    simulator.add_clock(CLOCK_PERIOD)
    for testbench in (source.testbench, *(each.testbench for each in sinks), finish):
        simulator.add_testbench(testbench)
    for testbench in (watchdog, *checks):
        simulator.add_testbench(testbench, background=True)
    if vcd is None:
        simulator.run()
    else:
        with simulator.write_vcd(str(vcd)):
            simulator.run()
    accepted, delivered = source.accepted, sink.delivered
    return StreamRun(
        outputs=sink.payloads, keypoints=[] if keypoints is None else keypoints.payloads,
        errors=final.get("errors"), accepted=accepted, delivered=delivered,
        resets=source.resets, simulator="amaranth",
        cycles=delivered[-1] - accepted[0] + 1 if accepted and delivered else 0)


def settings_hook(processor, settings):
    """A ``before`` hook for :class:`StreamSource`: ``settings`` maps a beat index to the
    (threshold, width, height) driven on the processor's runtime inputs from a cycle before
    that beat on, and for a processor with ORB features its ``edge`` too, if given."""
    def before(ctx, index):
        if index not in settings:
            return False
        for name, value in zip(RUNTIME_INPUTS, settings[index]):
            ctx.set(getattr(processor, name), value)
        return True
    return before


def run_amaranth(processor, beats, settings, *, stalls=0.0, seed=0, expected=None,
                 idle_limit=None, vcd=None, max_cycles=None):
    """Stream ``beats`` (packed input payloads) through ``processor``, a
    :class:`~cornerpipe.gateware.FastProcessor`.

    ``settings`` maps a beat index to ``(threshold, width, height)``, applied from that beat
    on. ``stalls`` is the chance per cycle of an input gap and, independently, of a stall on
    each output. The run ends when ``expected`` output beats (and the keypoint list's end
    beat) have arrived or, with ``expected`` None, when the input is exhausted and the outputs
    have been idle for ``idle_limit`` cycles. Returns the :class:`~cornerpipe.sim.StreamRun`:
    the output and keypoint-list payloads, the cycles from the first input to the last output
    beat, and the final error count.
    """
    if idle_limit is None:
        # Two lines more than the frame's lag, in beats (each simulated cycle of a wide
        # processor is dear), and the pipeline's latency: far beyond any quiet stretch of a
        # processor that still has beats to give.
        idle_limit = ((processor.lag + 2) * processor.max_width // processor.lanes
                      + processor.latency + 64)
    if max_cycles is None:
        # Every beat at the slowest the stalls make it, with room for a frame's drain.
        max_cycles = int((len(beats) + 2 * idle_limit) / (1 - stalls) ** 2 * 4) + 10_000
    source = StreamSource(processor.i, beats, pause=pauses(stalls, seed), seed=seed,
                          before=settings_hook(processor, settings))
    sink = StreamSink(processor.o, pause=pauses(stalls, seed + 1), after=source,
                      count=expected, idle=idle_limit)
    listing = None
    if hasattr(processor, "keypoints"):
        listing = StreamSink(processor.keypoints, pause=pauses(stalls, seed + 2), after=source,
                             count=None if expected is None else 1, idle=idle_limit,
                             last=processor.keypoints.payload.shape()["end"].offset)
    return run_bench(processor, source, sink, keypoints=listing, errors=processor.errors,
                     max_cycles=max_cycles, vcd=vcd)
