"""Property set 4: the per-window logic for every input.

The bench feeds the thresholder and the candidate stage (segment test and score, joined) free
pixels, threshold and interior flag on every cycle, and compares what leaves each stage with a
direct, combinational reading of docs/spec.md, delayed by the stage's latency. It uses nothing
of the gateware's arithmetic: the bright/dark rule on integers, the 16 arcs as indices
modulo 16, the scores as plain sums, minima and maxima. A proof covers all 17 pixel values
(the centre and the 16 circle pixels), every threshold and both interior values.

The max-threshold score is checked in two halves, as the whole did not close: its arc minima
arc by arc (:class:`ArcMinimaBench`), then the maximum over the arcs from free arc minima
(:class:`BestArcBench`); there the spec adds t once to the best arc's smallest term (the
margins' common offset), where the solver does not find that shift through the minima.
"""

from amaranth.hdl import Assert, Assume, C, Cat, Elaboratable, Module, Mux, ResetSignal, Signal

from ...gateware.layouts import (
    BOUND_COPIES,
    CIRCLE_SIZE,
    PIXEL_BITS,
    complemented,
    term,
    terms_layout,
)
from ...gateware.pipeline import delayed
from ...gateware.stages.candidate import Candidate
from ...gateware.stages.score import ARC_MINIMA_LATENCY, MaxThresholdScore, arc_minima
from ...gateware.stages.thresholder import Thresholder
from .common import counting_up_to, free

__all__ = ["SpecWindow", "SpecTerms", "ThresholderBench", "CandidateBench", "ArcMinimaBench",
           "FreeArcMinima", "BestArcBench"]


def _integer(value):
    """An unsigned value as a signed one two bits wider, so that differences do not wrap."""
    return Cat(value, C(0, 2)).as_signed()


def _reduce(values, combine):
    """``values`` combined pairwise, as a balanced tree: addition, minimum and maximum do not
    depend on the order, and a balanced tree keeps the solver's formulas shallow."""
    values = list(values)
    while len(values) > 1:
        values = [combine(values[k], values[k + 1]) if k + 1 < len(values) else values[k]
                  for k in range(0, len(values), 2)]
    return values[0]


def _maximum(values):
    return _reduce(values, lambda a, b: Mux(a > b, a, b))


def _minimum(values):
    return _reduce(values, lambda a, b: Mux(a < b, a, b))


def _sum(values):
    return _reduce(values, lambda a, b: a + b)


class SpecWindow:
    """docs/spec.md for one window: centre ``p``, the 16 circle pixels ``x`` (in the spec's
    circle order), threshold ``t``, arc length ``n``."""

    def __init__(self, centre, circle, threshold, arc_length):
        p, t = _integer(centre), _integer(threshold)
        xs = [_integer(pixel) for pixel in circle]
        # I_x > I_p + t is bright, I_x < I_p - t dark, on integers.
        upper, lower = p + t, p - t
        self.bright = [x > upper for x in xs]
        self.dark = [x < lower for x in xs]
        # The terms: I_x - I_p - t = I_x - (I_p + t) where bright, I_p - I_x - t =
        # (I_p - t) - I_x where dark, else 0.
        self.bright_terms = [Mux(flag, x - upper, 0) for flag, x in zip(self.bright, xs)]
        self.dark_terms = [Mux(flag, lower - x, 0) for flag, x in zip(self.dark, xs)]
        arcs = [[(start + k) % CIRCLE_SIZE for k in range(arc_length)]
                for start in range(CIRCLE_SIZE)]

        def complete(flags, arc):
            return Cat(flags[k] for k in arc).all()

        # A corner: some arc of n contiguous pixels all bright, or all dark.
        self.segment = Cat(complete(flags, arc)
                           for flags in (self.bright, self.dark) for arc in arcs).any()
        # sad: the larger of the sums of all bright and all dark terms.
        self.sad = _maximum([_sum(self.bright_terms), _sum(self.dark_terms)])
        # max-threshold: over the complete arcs of either polarity, the smallest margin
        # (I_x - I_p bright, I_p - I_x dark) on the arc; the best of those, minus 1.
        candidates = []
        for flags, sign in ((self.bright, 1), (self.dark, -1)):
            for arc in arcs:
                margins = [(xs[k] - p) if sign > 0 else (p - xs[k]) for k in arc]
                candidates.append(Mux(complete(flags, arc), _minimum(margins), 0))
        self.max_threshold = _maximum(candidates) - 1

    def score(self, name):
        return {"sad": self.sad, "max-threshold": self.max_threshold}[name]


def _bounds(m, window, centre, threshold, route_registers=True):
    """What the window presents beside the pixels: I_p + t and I_p - t, in each copy, and
    without ``route_registers`` :func:`~cornerpipe.gateware.layouts.complemented`."""
    upper, lower = centre + threshold, _integer(centre) - _integer(threshold)
    if not route_registers:
        upper, lower = complemented(upper), complemented(lower)
    m.d.comb += [
        *(window.upper[k].eq(upper) for k in range(BOUND_COPIES)),
        *(window.lower[k].eq(lower) for k in range(BOUND_COPIES)),
    ]


class ThresholderBench(Elaboratable):
    """The thresholder against :class:`SpecWindow`: for free pixels and threshold on every
    cycle, its flags and terms (margins masked by the flags) are the spec's, the stage's
    latency later. ``route_registers`` is the stage's (its form of two cycles or of one, with
    the bounds as the window presents them to it); ``thresholder`` replaces the stage under
    test (a test passes a broken one here, of the form ``route_registers`` names)."""

    def __init__(self, *, route_registers=True, thresholder=None):
        self.thresholder = thresholder or Thresholder(route_registers=route_registers)
        self.route_registers = route_registers

    def elaborate(self, platform):
        m = Module()
        m.submodules.thresholder = thresholder = self.thresholder
        # The pipeline's reset is no part of the per-window logic.
        m.d.comb += Assume(~ResetSignal())
        centre = free(m, PIXEL_BITS, "centre")
        threshold = free(m, PIXEL_BITS, "threshold")
        circle = [free(m, PIXEL_BITS, f"circle{k}") for k in range(CIRCLE_SIZE)]
        window = thresholder.i.payload
        m.d.comb += [
            thresholder.i.valid.eq(1),
            thresholder.o.ready.eq(1),
            window.centre.eq(centre),
            window.threshold.eq(threshold),
            *(window.circle[k].eq(pixel) for k, pixel in enumerate(circle)),
        ]
        _bounds(m, window, centre, threshold, self.route_registers)
        # The arc length plays no part here.
        spec = SpecWindow(centre, circle, threshold, arc_length=9)
        latency = thresholder.latency
        age = counting_up_to(m, latency, "age")
        # The references wait as long as the stage (outside any If: they load every cycle).
        terms = thresholder.o.payload
        checks = []
        for polarity, got, flags, references in (
                ("bright", terms.bright, spec.bright, spec.bright_terms),
                ("dark", terms.dark, spec.dark, spec.dark_terms)):
            for k in range(CIRCLE_SIZE):
                checks += [
                    got[k] == delayed(m, flags[k], latency, f"{polarity}{k}", shape=1),
                    term(terms, polarity, k) == delayed(m, references[k], latency,
                                                        f"{polarity}_term{k}"),
                ]
        with m.If(age >= latency):
            m.d.comb += [Assert(thresholder.o.valid), *(Assert(check) for check in checks)]
        return m


class SpecTerms:
    """docs/spec.md for one window, read from what the thresholder gives: the bright and dark
    flags, and the terms (I_x - I_p - t where bright, I_p - I_x - t where dark, else 0).
    :class:`ThresholderBench` proves the thresholder's flags and terms the spec's, so this
    reading composes with it into the spec on pixels."""

    def __init__(self, bright, dark, bright_terms, dark_terms, threshold, arc_length):
        arcs = [[(start + k) % CIRCLE_SIZE for k in range(arc_length)]
                for start in range(CIRCLE_SIZE)]

        def complete(flags, arc):
            return Cat(flags[k] for k in arc).all()

        self.segment = Cat(complete(flags, arc)
                           for flags in (bright, dark) for arc in arcs).any()
        self.sad = _maximum([_sum(bright_terms), _sum(dark_terms)])
        # An arc's best term: its smallest, where the arc is complete in a polarity (the better
        # of the two), else 0. On a bright pixel I_x - I_p is its term + t, on a dark one
        # I_p - I_x is: t is common to every margin, so the best arc's smallest margin is the
        # best arc's smallest term plus t, added once here (the solver does not find that
        # shift through the minima and maxima itself, see ArcMinimaBench).
        self.arc_best = [
            _maximum([Mux(complete(flags, arc), _minimum([terms[k] for k in arc]), 0)
                      for flags, terms in ((bright, bright_terms), (dark, dark_terms))])
            for arc in arcs]
        self.max_threshold = self.best_arc_score(self.arc_best, threshold)

    @staticmethod
    def best_arc_score(arc_best, threshold):
        """max-threshold from the arcs' best terms: the best arc's margin, minus 1."""
        return _integer(_maximum(arc_best)) + _integer(threshold) - 1

    def score(self, name):
        return {"sad": self.sad, "max-threshold": self.max_threshold}[name]


def _thresholded(m):
    """Free flags, margins and threshold on every cycle, as the thresholder gives them
    (ThresholderBench): a pixel is never bright and dark at once, and a flagged pixel's term is
    I_x - I_p - t >= 1 with I_x - I_p <= 255. Returns (bright, dark, margins, threshold)."""
    bright = free(m, CIRCLE_SIZE, "bright")
    dark = free(m, CIRCLE_SIZE, "dark")
    margins = [free(m, PIXEL_BITS, f"margin{k}") for k in range(CIRCLE_SIZE)]
    threshold = free(m, PIXEL_BITS, "threshold")
    for k, margin in enumerate(margins):
        with m.If(bright[k] | dark[k]):
            m.d.comb += Assume((margin != 0) & (_integer(margin) + _integer(threshold) <= 255))
    m.d.comb += Assume((bright & dark) == 0)
    return bright, dark, margins, threshold


class CandidateBench(Elaboratable):
    """The candidate stage (segment test and score, joined) against :class:`SpecTerms`, for
    score ``score`` and arc length ``arc_length``: for free flags (never bright and dark at
    once, and a flagged term in 1 .. 255 - t, as the thresholder gives them), margins,
    threshold and interior flag on every
    cycle, the candidate flag and the score (0 unless a candidate) leave as the spec has them.
    ``candidate`` replaces the stage under test (a test passes a broken one here)."""

    def __init__(self, *, score, arc_length, candidate=None):
        self.score = score
        self.arc_length = arc_length
        self.candidate = candidate or Candidate(score=score, arc_length=arc_length)

    def elaborate(self, platform):
        m = Module()
        m.submodules.candidate = candidate = self.candidate
        m.d.comb += Assume(~ResetSignal())
        beat = candidate.i.payload
        bright, dark, margins, threshold = _thresholded(m)
        interior = free(m, 1, "interior")
        m.d.comb += [
            candidate.i.valid.eq(1),
            candidate.o.ready.eq(1),
            beat.bright.eq(bright),
            beat.dark.eq(dark),
            *(beat.margin[k].eq(margin) for k, margin in enumerate(margins)),
            beat.threshold.eq(threshold),
            beat.tags.interior.eq(interior),
        ]
        bright_terms = [Mux(bright[k], margins[k], 0) for k in range(CIRCLE_SIZE)]
        dark_terms = [Mux(dark[k], margins[k], 0) for k in range(CIRCLE_SIZE)]
        spec = SpecTerms(bright, dark, bright_terms, dark_terms, threshold, self.arc_length)
        latency = candidate.latency
        age = counting_up_to(m, latency, "age")
        expected_candidate = delayed(m, spec.segment & interior, latency, "candidate", shape=1)
        score = Signal(spec.score(self.score).shape())
        m.d.comb += score.eq(spec.score(self.score))
        expected_score = delayed(m, score, latency, "score")
        result = candidate.o.payload.pixel
        with m.If(age >= latency):
            m.d.comb += [
                Assert(candidate.o.valid),
                Assert(result.candidate == expected_candidate),
                Assert(result.score == Mux(expected_candidate, expected_score, 0)),
            ]
        return m


def _terms(bright, dark, margins):
    """The thresholder's terms from its flags and margins: (bright terms, dark terms)."""
    return ([Mux(bright[k], margins[k], 0) for k in range(CIRCLE_SIZE)],
            [Mux(dark[k], margins[k], 0) for k in range(CIRCLE_SIZE)])


class ArcMinimaBench(Elaboratable):
    """The max-threshold score's arc minima (:func:`~..stages.score.arc_minima`, the first
    half of its tree) against :class:`SpecTerms`, arc by arc: for free flags, margins and
    threshold as the thresholder gives them, each arc's minimum is the spec's best term of
    that arc (its smallest where complete, else 0). ``minima`` replaces that function (a
    test passes a broken one here).

    The whole score against the spec did not close (the solver ran for more than 400 s), nor
    did all 16 arcs at once in 120 s; one arc takes a second. So the arc starting at pixel s
    is asserted only in cycle latency + s: each step of the bounded check asks about one arc,
    and the depth latency + 16 reaches them all. The arc minima are a feed-forward pipeline
    of ``latency`` cycles, always enabled, on inputs free in every cycle: what leaves it in a
    cycle depends on the inputs of one earlier cycle only, so each step covers every input.
    """

    def __init__(self, *, arc_length, minima=arc_minima):
        self.arc_length = arc_length
        self.minima = minima

    def elaborate(self, platform):
        m = Module()
        m.d.comb += Assume(~ResetSignal())
        bright, dark, margins, threshold = _thresholded(m)
        beat = Signal(terms_layout)
        m.d.comb += [
            beat.bright.eq(bright),
            beat.dark.eq(dark),
            *(beat.margin[k].eq(margin) for k, margin in enumerate(margins)),
            beat.threshold.eq(threshold),
        ]
        # The stage's own code for its arc minima, on this bench's beat (the stage as a whole
        # is BestArcBench's).
        minima, latency = self.minima(m, beat, arc_length=self.arc_length)
        spec = SpecTerms(bright, dark, *_terms(bright, dark, margins), threshold,
                         self.arc_length)
        step = counting_up_to(m, latency + CIRCLE_SIZE, "step")
        for start, minimum in enumerate(minima):
            best = Signal(PIXEL_BITS, name=f"arc_best{start}")
            m.d.comb += best.eq(spec.arc_best[start])
            expected = delayed(m, best, latency, f"arc_best{start}")
            with m.If(step == latency + start):
                m.d.comb += Assert(minimum == expected)
        return m


class FreeArcMinima(MaxThresholdScore):
    """MaxThresholdScore whose arc minima are ``minima``, values a bench chooses: the
    minima of the beat that came in ``ARC_MINIMA_LATENCY`` cycles before (the arc minima's
    own latency), so that the rest of the tree runs as in the stage."""

    def __init__(self, *, arc_length):
        self.minima = [Signal(PIXEL_BITS, name=f"arc_minimum{k}") for k in range(CIRCLE_SIZE)]
        super().__init__(arc_length=arc_length)

    def arc_minima(self, m, beat):
        return ([delayed(m, minimum, ARC_MINIMA_LATENCY, f"free_arc{k}")
                 for k, minimum in enumerate(self.minima)], ARC_MINIMA_LATENCY)


class BestArcBench(Elaboratable):
    """The rest of the max-threshold score's tree, from the arc minima on, against the spec's
    last step (:class:`SpecTerms`: the best arc's margin, minus 1): for free arc minima as
    :class:`ArcMinimaBench` proves them (0 where the arc is not complete, else 1 .. 255 - t)
    and some arc complete, the score is the largest of the arcs' minimum plus t (0 where not
    complete), minus 1. With ArcMinimaBench this is the whole score, arc by arc and then over
    the arcs. ``score`` replaces the stage (a test passes a broken one here)."""

    def __init__(self, *, arc_length, score=None):
        self.score = score if score is not None else FreeArcMinima(arc_length=arc_length)

    def elaborate(self, platform):
        m = Module()
        m.submodules.score = score = self.score
        m.d.comb += Assume(~ResetSignal())
        threshold = free(m, PIXEL_BITS, "threshold")
        complete = free(m, CIRCLE_SIZE, "complete")
        t = _integer(threshold)
        for k, minimum in enumerate(score.minima):
            m.d.comb += minimum.eq(free(m, PIXEL_BITS, f"minimum{k}"))
            with m.If(complete[k]):
                m.d.comb += Assume((minimum != 0) & (_integer(minimum) + t <= 255))
            with m.Else():
                m.d.comb += Assume(minimum == 0)
        m.d.comb += [
            score.i.valid.eq(1),
            score.o.ready.eq(1),
            score.i.payload.threshold.eq(threshold),
        ]
        best = Signal(range(-1, 256))
        m.d.comb += best.eq(SpecTerms.best_arc_score(score.minima, threshold))
        latency = score.latency
        age = counting_up_to(m, latency, "age")
        expected = delayed(m, best, latency, "best")
        corner = delayed(m, complete != 0, latency, "corner", shape=1)
        with m.If((age >= latency) & corner):
            m.d.comb += [Assert(score.o.valid), Assert(score.o.payload.score == expected)]
        return m
