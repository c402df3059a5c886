"""The corner score and the contiguity test side by side."""

from amaranth.lib import stream
from amaranth.lib.wiring import In, Out

from ..layouts import nms_input_layout, terms_layout
from ..pipeline import Stage, delayed
from .score import score_stage
from .segment_test import SegmentTest

__all__ = ["Candidate"]


class Candidate(Stage):
    """Forks each beat of terms into the score tree and the contiguity test, and joins their
    results into a pixel for the NMS: the candidate flag, and the score where it is set
    (non-candidates leave with score 0, which is what the NMS must see for them).

    The paper runs the contiguity test after the score; here the two run at once, so the 32
    flags need not be delayed along the score tree, only the single candidate flag. Both follow
    the stall rule on the one ``o.ready``, so they stay in step.

    Latency: the score tree's (``SadScore`` 5 cycles, ``MaxThresholdScore`` 8). Stall rule:
    the :class:`~..pipeline.Stage`'s.
    """

    def __init__(self, *, score, arc_length):
        self.score_stage = score_stage(score)(arc_length=arc_length)
        self.segment_test = SegmentTest(arc_length=arc_length)
        assert self.score_stage.latency > self.segment_test.latency
        super().__init__({
            "i": In(stream.Signature(terms_layout)),
            "o": Out(stream.Signature(nms_input_layout(score))),
        }, score=score, arc_length=arc_length)

    @staticmethod
    def latency_for(*, score, arc_length):
        return score_stage(score).latency_for(arc_length=arc_length)

    def logic(self, m):
        m.submodules.score = scorer = self.enclose(self.score_stage)
        m.submodules.segment_test = segment = self.enclose(self.segment_test)
        beat = self.i.payload
        m.d.comb += [
            scorer.i.valid.eq(self.i.valid),
            scorer.i.payload.eq(beat),
            scorer.o.ready.eq(self.o.ready),
            segment.i.valid.eq(self.i.valid),
            segment.i.payload.bright.eq(beat.bright),
            segment.i.payload.dark.eq(beat.dark),
            segment.i.payload.interior.eq(beat.tags.interior),
            segment.o.ready.eq(self.o.ready),
        ]
        candidate = delayed(m, segment.o.payload.candidate, self.latency - segment.latency,
                            "candidate", shape=1)
        score = scorer.o.payload.score
        m.d.comb += [
            self.o.valid.eq(scorer.o.valid),
            self.o.payload.pixel.candidate.eq(candidate),
            self.o.payload.pixel.score.eq(score & candidate.replicate(len(score))),
            self.o.payload.tags.eq(scorer.o.payload.tags),
        ]
