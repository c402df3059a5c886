"""The corner score and the contiguity test side by side."""

from amaranth.hdl import Module
from amaranth.lib import stream, wiring
from amaranth.lib.wiring import In, Out

from .layouts import nms_input_layout, terms_layout
from .pipeline import delayed
from .score import score_tree
from .segment_test import SegmentTest

__all__ = ["Candidate"]


class Candidate(wiring.Component):
    """Forks each beat of terms into the score tree and the contiguity test, and joins their
    results into a candidate for the NMS: the corner flag, and the score where it is set
    (non-corners leave with score 0, which is what the NMS must see for them).

    The paper runs the contiguity test after the score; here the two run at once, so the 32
    flags need not be delayed along the score tree, only the single corner flag. Both follow
    the stall rule on the one ``o.ready``, so they stay in step.

    Latency: the score tree's (``SadScore`` and ``MaxThresholdScore`` 5 cycles). Stall rule:
    ``i.ready`` follows ``o.ready``.
    """

    def __init__(self, *, score, arc_length):
        self.score_stage = score_tree(score, arc_length=arc_length)
        self.segment_test = SegmentTest(arc_length=arc_length)
        self.latency = self.score_stage.latency
        assert self.latency > self.segment_test.latency
        super().__init__({
            "i": In(stream.Signature(terms_layout)),
            "o": Out(stream.Signature(nms_input_layout(score))),
        })

    def elaborate(self, platform):
        m = Module()
        m.submodules.score = scorer = self.score_stage
        m.submodules.segment_test = segment = self.segment_test
        advance = self.o.ready
        beat = self.i.payload
        m.d.comb += [
            self.i.ready.eq(advance),
            scorer.i.valid.eq(self.i.valid),
            scorer.i.payload.eq(beat),
            scorer.o.ready.eq(advance),
            segment.i.valid.eq(self.i.valid),
            segment.i.payload.bright.eq(beat.is_bright),
            segment.i.payload.dark.eq(beat.is_dark),
            segment.i.payload.interior.eq(beat.tags.interior),
            segment.o.ready.eq(advance),
        ]
        corner = delayed(m, segment.o.payload.corner, 1,
                         self.latency - segment.latency, advance, "corner")
        score = scorer.o.payload.score
        m.d.comb += [
            self.o.valid.eq(scorer.o.valid),
            self.o.payload.candidate.corner.eq(corner),
            self.o.payload.candidate.score.eq(score & corner.replicate(len(score))),
            self.o.payload.tags.eq(scorer.o.payload.tags),
        ]
        return m
