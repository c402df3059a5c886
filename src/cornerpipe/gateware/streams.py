"""A small stream piece the processor is assembled from: a single-pixel stage per lane."""

from amaranth.lib import data, stream
from amaranth.lib.wiring import In, Out

from .pipeline import Stage

__all__ = ["PerLane"]


class PerLane(Stage):
    """``lanes`` copies of the single-pixel ``stage`` (a :class:`~.pipeline.Stage` class, built
    with ``parameters``), side by side on one beat.

    The stages that look at one pixel at a time (thresholder, score, contiguity test) need
    nothing from their neighbours, so a beat of ``lanes`` pixels is just ``lanes`` copies fed
    from the lanes of the beat. All copies follow the stall rule on the one ``o.ready``, so
    they stay in step and the first copy's ``valid`` stands for all of them.

    Latency: the stage's. Stall rule: the :class:`~.pipeline.Stage`'s.
    """

    def __init__(self, stage, *, lanes, **parameters):
        self.stages = [stage(**parameters) for _ in range(lanes)]
        first = self.stages[0]
        super().__init__({
            "i": In(stream.Signature(data.ArrayLayout(first.i.payload.shape(), lanes))),
            "o": Out(stream.Signature(data.ArrayLayout(first.o.payload.shape(), lanes))),
        }, stage=stage, **parameters)

    @staticmethod
    def latency_for(*, stage, lanes=1, **parameters):
        return stage.latency_for(**parameters)

    def logic(self, m):
        for lane, stage in enumerate(self.stages):
            m.submodules[f"lane{lane}"] = self.enclose(stage)
            m.d.comb += [
                stage.i.valid.eq(self.i.valid),
                stage.i.payload.eq(self.i.payload[lane]),
                stage.o.ready.eq(self.o.ready),
                self.o.payload[lane].eq(stage.o.payload),
            ]
        m.d.comb += self.o.valid.eq(self.stages[0].o.valid)
