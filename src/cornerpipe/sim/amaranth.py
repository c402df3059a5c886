"""The stream bench in Amaranth's simulator: beats into a component's ``i``, beats out of its
``o`` (and a processor's ``keypoints``), with random valid gaps and ready stalls.

A producer and a consumer run as separate testbenches that each count their own clock ticks
from the same start, so an accepted input and a delivered output can be compared in cycles.
While the producer leaves a gap it drives random junk on the payload: a component must ignore
the payload whenever ``valid`` is low. Payloads are raw integers packed by their layouts
(:mod:`.codec`), much faster than field-by-field access.
"""

import random
from dataclasses import dataclass, field

from amaranth.sim import Simulator

__all__ = ["RESET", "StreamRun", "run_stream_bench", "run_amaranth"]

#: An item of ``beats`` that asserts the bench's reset signal for one cycle instead of a beat.
RESET = object()


@dataclass
class StreamRun:
    outputs: list = field(default_factory=list)     # raw output payloads, in order
    delivered: list = field(default_factory=list)   # the cycle of each output transfer
    accepted: list = field(default_factory=list)    # the cycle of each input transfer
    resets: list = field(default_factory=list)      # the cycles on which reset was asserted
    final: list = field(default_factory=list)       # the ``observe`` signals at the end
    keypoints: list = field(default_factory=list)   # raw keypoint payloads (a processor's)

    @property
    def cycles(self):
        """From the first input accepted to the last output delivered, both included."""
        if not self.accepted or not self.delivered:
            return 0
        return self.delivered[-1] - self.accepted[0] + 1


def run_stream_bench(dut, beats, *, gaps=0.0, stalls=0.0, seed=0, before=None, idle=200,
                     max_cycles=200_000, ready_follows=False, top=None, reset=None,
                     observe=(), expected=None, expected_frames=1, vcd=None):
    """Stream the raw payloads ``beats`` into ``dut.i`` and collect ``dut.o`` (and, when the
    component has one, its ``keypoints`` stream, stalled like ``o``).

    ``gaps`` / ``stalls`` are the chances per cycle of ``i.valid`` / ``o.ready`` being low.
    ``before(ctx, index)`` runs before beat ``index`` is first offered (to drive side inputs);
    when it returns true the beat is offered a cycle later (the processor takes a frame's size
    from the cycle before its SOF is taken).
    The run ends once all beats are in and either ``expected`` output beats (and, with a
    keypoint list, ``expected_frames`` end-of-frame beats) have arrived, or, with ``expected`` None,
    nothing has arrived for ``idle`` cycles. A run longer than ``max_cycles`` is a hang and
    fails. ``ready_follows`` checks on every cycle that ``i.ready`` equals ``o.ready`` (the
    stall rule of a pipeline stage). ``top`` is what gets simulated (default ``dut``), e.g.
    ``ResetInserter(reset)(dut)``; a ``RESET`` item in ``beats`` then drives ``reset`` high for
    one cycle. The values of the ``observe`` signals at the end go to ``StreamRun.final``.
    ``vcd`` names a waveform file to write.
    """
    run = StreamRun()
    producer_rng, consumer_rng = random.Random(seed), random.Random(seed + 1)
    i_payload, o_payload = dut.i.payload.as_value(), dut.o.payload.as_value()
    junk_bits = len(i_payload)
    state = {"done": False, "finished": False, "frames_listed": 0}

    def hang(cycle):
        return AssertionError(f"no end after {cycle} cycles: {len(run.accepted)} of "
                              f"{len(beats)} beats in, {len(run.outputs)} out")

    async def producer(ctx):
        cycle = index = 0

        async def tick():
            nonlocal cycle
            *_, i_ready, o_ready = await ctx.tick().sample(dut.i.ready, dut.o.ready)
            if ready_follows:
                assert i_ready == o_ready, f"i.ready != o.ready on cycle {cycle}"
            cycle += 1
            if cycle > max_cycles:
                raise hang(cycle)
            return i_ready

        for beat in beats:
            if beat is RESET:
                ctx.set(dut.i.valid, 0)
                ctx.set(reset, 1)
                run.resets.append(cycle)
                await tick()
                ctx.set(reset, 0)
                continue
            if before is not None and before(ctx, index):
                ctx.set(dut.i.valid, 0)
                await tick()
            while producer_rng.random() < gaps:
                ctx.set(dut.i.valid, 0)
                ctx.set(i_payload, producer_rng.getrandbits(junk_bits))
                await tick()
            ctx.set(i_payload, beat)
            ctx.set(dut.i.valid, 1)
            while not await tick():
                if state["finished"]:
                    return
            run.accepted.append(cycle - 1)
            index += 1
        ctx.set(dut.i.valid, 0)
        state["done"] = True
        while not state["finished"]:
            await tick()

    # A processor also has a keypoint list; it is read, and stalled like the output.
    keypoints = getattr(dut, "keypoints", None)
    end_bit = None if keypoints is None else keypoints.payload.shape()["end"].offset

    def complete():
        if expected is None or len(run.outputs) < expected:
            return False
        if keypoints is None:
            return True
        return state["frames_listed"] >= expected_frames

    async def consumer(ctx):
        cycle = quiet = 0
        while not (state["done"] and (complete() if expected is not None else quiet > idle)):
            ready = consumer_rng.random() >= stalls
            ctx.set(dut.o.ready, ready)
            listed = False
            if keypoints is None:
                *_, valid, payload = await ctx.tick().sample(dut.o.valid, o_payload)
            else:
                listening = consumer_rng.random() >= stalls
                ctx.set(keypoints.ready, listening)
                *_, valid, payload, k_offered, keypoint = await ctx.tick().sample(
                    dut.o.valid, o_payload, keypoints.valid, keypoints.payload.as_value())
                listed = k_offered and listening
                if listed:
                    run.keypoints.append(keypoint)
                    state["frames_listed"] += (keypoint >> end_bit) & 1
            if valid and ready:
                run.outputs.append(payload)
                run.delivered.append(cycle)
            quiet = 0 if (valid and ready) or listed else quiet + 1
            cycle += 1
            if cycle > max_cycles:
                raise hang(cycle)
        run.final = [ctx.get(signal) for signal in observe]
        state["finished"] = True

    simulator = Simulator(dut if top is None else top)
    simulator.add_clock(1e-8)
    simulator.add_testbench(producer)
    simulator.add_testbench(consumer)
    if vcd is None:
        simulator.run()
    else:
        with simulator.write_vcd(str(vcd)):
            simulator.run()
    return run


def settings_hook(processor, settings):
    """A ``before`` hook for :func:`run_stream_bench`: ``settings`` maps a beat index to the
    (threshold, width, height) driven on the processor's runtime inputs from a cycle before
    that beat on."""
    def before(ctx, index):
        if index not in settings:
            return False
        for signal, value in zip((processor.threshold, processor.width, processor.height),
                                 settings[index]):
            ctx.set(signal, value)
        return True
    return before


def run_amaranth(processor, beats, settings, *, stalls=0.0, seed=0, expected=None,
                 idle_limit=None, vcd=None, keypoints=None, max_cycles=None):
    """Stream ``beats`` (packed input payloads) through ``processor``, a
    :class:`~cornerpipe.gateware.FastProcessor`.

    ``settings`` maps a beat index to ``(threshold, width, height)``, applied from that beat
    on. ``stalls`` is the chance per cycle of an input gap and, independently, of a stall on
    each output. The run ends when ``expected`` output beats (and the keypoint list's end
    beat) have arrived or, with ``expected`` None, when the input is exhausted and the outputs
    have been idle for ``idle_limit`` cycles. The keypoint-list payloads go to the list
    ``keypoints`` if one is given. Returns (output payloads as ints, cycles from the first
    input to the last output beat, final error count).
    """
    if idle_limit is None:
        idle_limit = (processor.lag + 2) * processor.max_width + processor.latency + 64
    if max_cycles is None:
        # Every beat at the slowest the stalls make it, with room for a frame's drain.
        max_cycles = int((len(beats) + 2 * idle_limit) / (1 - stalls) ** 2 * 4) + 10_000
    run = run_stream_bench(processor, beats, gaps=stalls, stalls=stalls, seed=seed,
                           before=settings_hook(processor, settings), idle=idle_limit,
                           max_cycles=max_cycles, observe=[processor.errors],
                           expected=expected, vcd=vcd)
    if keypoints is not None:
        keypoints.extend(run.keypoints)
    return run.outputs, run.cycles, run.final[0]
