"""The corner score trees, chosen at generation time: ``sad`` (Kraft 2008 eq. 1) or
``max-threshold`` (OpenCV's)."""

from amaranth.hdl import Signal
from amaranth.lib import stream
from amaranth.lib.wiring import In, Out

from ...spec import SCORE_BITS, SCORES
from ..layouts import CIRCLE_SIZE, PIXEL_BITS, score_layout, term, terms_layout
from ..pipeline import DATA, Stage, delayed, maximum, minimum, pipelined_tree

__all__ = ["SadScore", "MaxThresholdScore", "arc_minima", "SCORE_STAGES", "score_stage"]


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
    the margins once for both polarities, beside the ANDs of each polarity's flags, which mask
    them at the end. The arc minima come from minima over 2, 4 and 8 neighbours (doubling),
    and an arc of n = 8 + k is the minimum of the two 8-runs starting at its first and at its
    (n - 8)th pixel.

    Latency: 5 cycles (runs of 2 and 4; runs of 8 and the 16 masked arc minima; the maximum
    over the arcs, 4 levels in 3 cycles). Stall rule: ``i.ready`` follows ``o.ready``.
    """

    score = "max-threshold"

    @staticmethod
    def latency_for(*, arc_length):
        return 5

    def tree(self, m, beat):
        minima, latency = self.arc_minima(m, beat)
        best, tree_latency = pipelined_tree(m, minima, maximum, "best_arc",
                                            register_after={1, 3})
        threshold = delayed(m, beat.threshold, latency + tree_latency, "threshold",
                            shape=PIXEL_BITS, **DATA)
        score = Signal(SCORE_BITS[self.score])
        m.d.comb += score.eq(best + threshold - 1)
        return score, latency + tree_latency

    def arc_minima(self, m, beat):
        # A method of its own, so that the formal bench of the rest of the tree can put free
        # values in their place (properties/window.py, BestArcBench).
        return arc_minima(m, beat, arc_length=self.arc_length)


def arc_minima(m, beat, *, arc_length):
    """The first half of :class:`MaxThresholdScore`'s tree, on ``beat`` (a ``terms_layout``
    value): each arc's smallest margin where the arc is all of one polarity, else 0, in the
    order of the arcs' first pixels; and the cycles they took."""
    size = CIRCLE_SIZE
    # (the minimum margin, and per polarity whether all flags are set) of each run
    runs = [beat.margin[k] for k in range(size)]
    complete = {"bright": [beat.bright[k] for k in range(size)],
                "dark": [beat.dark[k] for k in range(size)]}
    for span in (1, 2, 4):  # runs of 2, 4, 8
        runs = [minimum(runs[k], runs[(k + span) % size]) for k in range(size)]
        for polarity, flags in complete.items():
            complete[polarity] = [flags[k] & flags[(k + span) % size] for k in range(size)]
        if span == 2:
            runs = [delayed(m, run, 1, f"run4_{k}", **DATA) for k, run in enumerate(runs)]
            for polarity, flags in complete.items():
                complete[polarity] = [delayed(m, flag, 1, f"{polarity}_run4_{k}", shape=1, **DATA)
                                      for k, flag in enumerate(flags)]
    shift = arc_length - 8
    minima = []
    for start in range(size):
        other = (start + shift) % size
        one_polarity = ((complete["bright"][start] & complete["bright"][other])
                        | (complete["dark"][start] & complete["dark"][other]))
        arc_minimum = minimum(runs[start], runs[other]) & one_polarity.replicate(PIXEL_BITS)
        minima.append(delayed(m, arc_minimum, 1, f"arc_{start}", shape=PIXEL_BITS, **DATA))
    return minima, 2  # the two registered steps above


#: The score stage for each score name of the spec.
SCORE_STAGES = {stage.score: stage for stage in (SadScore, MaxThresholdScore)}
assert set(SCORE_STAGES) == set(SCORES)


def score_stage(score):
    """The score stage class for a score name from the spec."""
    if score not in SCORE_STAGES:
        raise ValueError(f"score must be one of {', '.join(SCORE_STAGES)}, not {score!r}")
    return SCORE_STAGES[score]
