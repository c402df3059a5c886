"""docs/spec.md's runtime-input rule, driven as written on a bare FastProcessor: a frame takes
``threshold``, ``width`` and ``height`` as they were in the cycle before its SOF beat is
accepted, and their values in every other cycle do not matter.

The driver here puts each frame's settings on the inputs in that one cycle only, and junk (any
value the ports hold, sizes out of range included) in every other cycle: from the cycle the
previous frame's SOF is accepted, the earliest the rule allows a change, until the cycle before
this frame's SOF. Several small frames of different sizes and thresholds back to back must all
come out bit-exact. The same frames with their settings on the inputs only in the cycle the
SOF is accepted (what docs/architecture.md said before: "read in the cycle an SOF is
accepted") must not, so the rule pinned here is the one the processor keeps.
"""

import random

import numpy as np
import pytest
from amaranth.hdl import Value

from cornerpipe.gateware import FastProcessor
from cornerpipe.sim import HardwareError
from cornerpipe.sim.amaranth import StreamSink, pauses, run_bench
from cornerpipe.sim.codec import frame_beats
from oracles import check_frame
from pictures import pattern

pytestmark = pytest.mark.amaranth_sim

MAX_WIDTH, MAX_HEIGHT = 24, 16
CONFIG = dict(preset="kraft2008")
#: (kind, width, height, threshold): back to back, each size and threshold unlike the last
#: (the noise frames' corners depend on the threshold, the squares' on the size), down to the
#: smallest width at 1 lane.
FRAMES = [("noise", 16, 12, 20), ("squares", 24, 14, 45), ("noise", 16, 12, 60),
          ("squares", 20, 16, 10), ("noise", 8, 7, 10)]


class DocumentedDriver:
    """A source for :func:`~cornerpipe.sim.amaranth.run_bench` that drives ``frames`` [(image,
    threshold)] into ``processor`` with each frame's settings on the runtime inputs in one
    cycle only: the cycle before its SOF is accepted (``right_cycle="before"``, the rule) or
    the cycle it is accepted (``"with"``). Every other cycle carries junk settings drawn from
    ``seed``, and pixels have random gaps between them.

    Before an SOF the driver waits, with ``valid`` low, for a cycle in which the processor is
    ready, and offers the SOF in the next; ``prompt`` records, per frame, whether the SOF was
    accepted in the cycle it was offered (so that the settings were where ``right_cycle``
    says).
    """

    def __init__(self, processor, frames, *, right_cycle, seed):
        self.processor, self.right_cycle = processor, right_cycle
        self.frames = [(frame_beats(image), (threshold, image.shape[1], image.shape[0]))
                       for image, threshold in frames]
        self.beats = [beat for beats, _ in self.frames for beat in beats]
        self.rng = random.Random(seed)
        self.gaps = pauses(0.2, seed)
        self.accepted, self.resets, self.prompt = [], [], []
        self.done = False

    def _drive(self, ctx, settings=None):
        """Put ``settings`` on the runtime inputs, or junk with None."""
        processor = self.processor
        ports = (processor.threshold, processor.width, processor.height)
        if settings is None:
            settings = (self.rng.randrange(256), self.rng.randrange(MAX_WIDTH + 1),
                        self.rng.randrange(MAX_HEIGHT + 1))
        for port, value in zip(ports, settings):
            ctx.set(port, value)

    async def testbench(self, ctx):
        stream, cycle = self.processor.i, 0
        payload = Value.cast(stream.payload)

        async def tick():
            nonlocal cycle
            *_, ready = await ctx.tick().sample(stream.ready)
            cycle += 1
            return ready

        for beats, settings in self.frames:
            ctx.set(stream.valid, 0)
            self._drive(ctx)
            while not ctx.get(stream.ready):
                await tick()
                self._drive(ctx)
            # This cycle the processor is ready: the SOF goes in the next.
            if self.right_cycle == "before":
                self._drive(ctx, settings)
            await tick()
            self._drive(ctx, settings if self.right_cycle == "with" else None)
            ctx.set(payload, beats[0])
            ctx.set(stream.valid, 1)
            self.prompt.append(await tick())
            if not self.prompt[-1]:
                while not await tick():
                    self._drive(ctx)
            self.accepted.append(cycle - 1)
            for beat in beats[1:]:
                self._drive(ctx)
                while next(self.gaps):
                    ctx.set(stream.valid, 0)
                    await tick()
                    self._drive(ctx)
                ctx.set(payload, beat)
                ctx.set(stream.valid, 1)
                while not await tick():
                    self._drive(ctx)
                self.accepted.append(cycle - 1)
        ctx.set(stream.valid, 0)
        self.done = True


def frames():
    rng = np.random.default_rng(29)
    return [(pattern(kind, width, height, rng), threshold)
            for kind, width, height, threshold in FRAMES]


def drive(right_cycle):
    """All FRAMES through a 1-lane processor: (the run, the driver, the frames)."""
    processor = FastProcessor(max_width=MAX_WIDTH, max_height=MAX_HEIGHT, keypoints=False,
                              **CONFIG)
    images = frames()
    driver = DocumentedDriver(processor, images, right_cycle=right_cycle, seed=3)
    idle = (processor.lag + 2) * MAX_WIDTH + processor.latency + 64
    sink = StreamSink(processor.o, after=driver, idle=idle)
    run = run_bench(processor, driver, sink, errors=processor.errors)
    return run, driver, images


def frames_right(outputs, images):
    """How many frames come out bit-exact where they belong in ``outputs``."""
    right, start = 0, 0
    for image, threshold in images:
        try:
            check_frame(outputs[start:start + image.size], image, threshold, CONFIG)
            right += 1
        except (AssertionError, HardwareError):
            pass
        start += image.size
    return right


def test_settings_in_the_cycle_before_the_sof_only():
    run, driver, images = drive("before")
    assert all(driver.prompt), "an SOF waited after it was offered"
    assert run.errors == 0
    assert len(run.outputs) == sum(image.size for image, _ in images)
    start = 0
    for image, threshold in images:
        model = check_frame(run.outputs[start:start + image.size], image, threshold, CONFIG)
        assert model.candidate.any()
        start += image.size


def test_settings_in_the_cycle_of_the_sof_only_are_not_taken():
    run, driver, images = drive("with")
    assert frames_right(run.outputs, images) == 0
