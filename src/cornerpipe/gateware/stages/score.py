"""The corner score trees, chosen at generation time: ``sad`` (Kraft 2008 eq. 1) or
``max-threshold`` (OpenCV's)."""

from amaranth.hdl import Cat, Mux, Signal
from amaranth.lib import stream
from amaranth.lib.wiring import In, Out

from ...spec import SCORE_BITS, SCORES, arcs
from ..layouts import CIRCLE_SIZE, PIXEL_BITS, score_layout, term, terms_layout
from ..pipeline import DATA, Stage, delayed, maximum, minimum, pipelined_tree

__all__ = ["SadScore", "MaxThresholdScore", "arc_minima", "ARC_MINIMA_LATENCY", "SCORE_STAGES",
           "score_stage"]


class _ScoreStage(Stage):
    """Common ports: terms in; score and tags out. A score stage builds its tree in
    :meth:`tree`, which returns the score and the cycles the tree took: the valid flag and
    the tags wait as long beside it."""

    score = None

    def __init__(self, *, arc_length):
        self.arc_length = arc_length
        super().__init__({
            "i": In(stream.Signature(terms_layout)),
            "o": Out(stream.Signature(score_layout(self.score))),
        }, arc_length=arc_length)

    def logic(self, m):
        beat = self.i.payload
        score, latency = self.tree(m, beat)
        m.d.comb += [
            self.o.valid.eq(delayed(m, self.i.valid, latency, "valid")),
            self.o.payload.score.eq(score),
            self.o.payload.tags.eq(delayed(m, beat.tags, latency, "tags")),
        ]


class SadScore(_ScoreStage):
    """``V = max(sum of bright terms, sum of dark terms)``: two 16-input adder trees over the
    thresholder's margins, each masked by its flags into the terms, then the larger sum.

    Latency: 5 cycles (one per adder level, 16 -> 8 -> 4 -> 2 -> 1 sums, the first with the
    masks in front; then the comparison). Stall rule: ``i.ready`` follows ``o.ready``.
    """

    score = "sad"

    @staticmethod
    def latency_for(*, arc_length):
        return 5

    def tree(self, m, beat):
        sums = []
        for polarity in ("bright", "dark"):
            terms = [term(beat, polarity, k) for k in range(CIRCLE_SIZE)]
            # A register after every level: two levels in one cycle become a carry-save
            # tree in LUTs in front of a carry chain, too slow on iCE40.
            total, latency = pipelined_tree(m, terms, lambda a, b: a + b, f"{polarity}_sum")
            sums.append(total)
        best, compare_latency = pipelined_tree(m, sums, maximum, "sad")
        return best[:SCORE_BITS[self.score]], latency + compare_latency


class MaxThresholdScore(_ScoreStage):
    """OpenCV's score: the best arc's smallest margin, minus 1.

    On an all-bright arc every margin I_x - I_p is the thresholder's term plus t, and any arc
    that is not all bright holds a zero term; so for a corner the score is
    ``max over arcs of (min term on the arc) + t - 1``, over both polarities. A pixel is never
    both bright and dark, so an arc is all bright, all dark or neither, and its best term is
    the minimum of its margins where it is all of one polarity, else 0: the minima run over
    the margins once for both polarities, and a mask per arc, whether its flags are all of one
    polarity, clears the others at the end. The arc minima come from minima over 2, 4 and 8
    neighbours (doubling), and an arc of n = 8 + k is the minimum of the two 8-runs starting
    at its first and at its (n - 8)th pixel.

    One comparison per cycle, as the ``sad`` tree has one adder per cycle: a minimum or a
    maximum is a carry chain (the comparison) and a LUT (the choice), and two of them in one
    cycle were the ``opencv`` preset's critical path (97.5 against 146.1 MHz on the iCE40
    HX8K). The last maximum adds t - 1 to both of its inputs beside the comparison, so the
    sum is no third step.

    Latency: 8 cycles (runs of 2, 4 and 8; the 16 masked arc minima; the maximum over the
    arcs, 4 levels, the last with t - 1 added). Stall rule: ``i.ready`` follows ``o.ready``.
    """

    score = "max-threshold"

    @staticmethod
    def latency_for(*, arc_length):
        return ARC_MINIMA_LATENCY + 4     # and a cycle per level of the maximum over 16 arcs

    def tree(self, m, beat):
        minima, latency = self.arc_minima(m, beat)
        half = CIRCLE_SIZE // 2
        # Maxima over each half of the arcs, then the last level by hand (see the docstring).
        (first, tree_latency), (second, _) = (
            pipelined_tree(m, minima[start:start + half], maximum, f"best_arc_{start}")
            for start in (0, half))
        latency += tree_latency
        # t - 1 in 8 bits: the score's low bits, all that is kept, are the same.
        less_one = Signal(PIXEL_BITS)
        m.d.comb += less_one.eq(beat.threshold - 1)
        less_one = delayed(m, less_one, latency, "threshold_less_one", **DATA)
        score = Signal(SCORE_BITS[self.score], **DATA)
        m.d.sync += score.eq(Mux(first > second, first + less_one, second + less_one))
        return score, latency + 1

    def arc_minima(self, m, beat):
        # A method of its own, so that the formal bench of the rest of the tree can put free
        # values in their place (properties/window.py, BestArcBench).
        return arc_minima(m, beat, arc_length=self.arc_length)


#: The cycles :func:`arc_minima` takes: runs of 2, 4 and 8, then the masked arc minima.
ARC_MINIMA_LATENCY = 4


def arc_minima(m, beat, *, arc_length):
    """The first half of :class:`MaxThresholdScore`'s tree, on ``beat`` (a ``terms_layout``
    value): each arc's smallest margin where the arc is all of one polarity, else 0, in the
    order of the arcs' first pixels; and the cycles they took (``ARC_MINIMA_LATENCY``)."""
    size = CIRCLE_SIZE
    # Whether each arc is all of one polarity: a few LUTs deep, so found in the first cycle
    # and then only waiting beside the minima (16 bits, not 16 + 16 flags of each run).
    one_polarity = Signal(size)
    m.d.comb += one_polarity.eq(Cat(
        Cat(beat.bright[k] for k in arc).all() | Cat(beat.dark[k] for k in arc).all()
        for arc in arcs(arc_length)))
    masks = delayed(m, one_polarity, ARC_MINIMA_LATENCY - 1, "one_polarity", **DATA)
    runs = [beat.margin[k] for k in range(size)]   # the minimum margin of each run
    for span in (1, 2, 4):  # runs of 2, 4, 8, a register behind each
        runs = [delayed(m, minimum(runs[k], runs[(k + span) % size]), 1, f"run{2 * span}_{k}",
                        shape=PIXEL_BITS, **DATA) for k in range(size)]
    shift = arc_length - 8
    minima = [delayed(m, minimum(runs[start], runs[(start + shift) % size])
                      & masks[start].replicate(PIXEL_BITS), 1, f"arc_{start}",
                      shape=PIXEL_BITS, **DATA)
              for start in range(size)]
    return minima, ARC_MINIMA_LATENCY


#: The score stage for each score name of the spec.
SCORE_STAGES = {stage.score: stage for stage in (SadScore, MaxThresholdScore)}
assert set(SCORE_STAGES) == set(SCORES)


def score_stage(score):
    """The score stage class for a score name from the spec."""
    if score not in SCORE_STAGES:
        raise ValueError(f"score must be one of {', '.join(SCORE_STAGES)}, not {score!r}")
    return SCORE_STAGES[score]
