"""The stall rule, written once, the register helpers the stages describe their logic with,
and :class:`PerLane`, which makes a stage of ``lanes`` pixels from a stage of one.

Every stage between the front end and the output queue follows one stall rule: ``i.ready`` is
``o.ready``, and all of its registers load only while ``o.ready`` is high. A stalled pipeline
then holds every beat where it is, nothing is lost or duplicated, and the ready path is a wire
through the stages, not a chain of logic. Pipeline bubbles (``valid`` low) travel like beats
and change no state.

A :class:`Stage` describes its logic as if the pipeline never stalled; :meth:`Stage.elaborate`
applies the rule to all of its registers, and those of its submodules, with Amaranth's
``EnableInserter``. Memory ports are the one exception: the line buffers enable theirs with the
stall themselves (a read enabled only while the pipeline advances is what holds a column in
place), so the enables reach the block RAMs as one gate, not as a mux per enclosing stage.
"""

from amaranth.hdl import EnableInserter, Module, Mux, Signal
from amaranth.lib import data, stream, wiring
from amaranth.lib.wiring import In, Out

__all__ = ["Stage", "PerLane", "delayed", "pipelined_tree", "maximum", "minimum", "times",
           "KEEP", "DATA"]

#: The attributes of a register that synthesis must not merge with an equal one: a copy of a
#: flag made so that each copy drives a part of its fanout. Yosys keeps a flip-flop whose cell
#: has ``keep``; the synthesis script moves it there from the signal (cornerpipe.synth.runs).
KEEP = {"keep": 1}

#: The arguments of a datapath register: one that is read only beside a valid flag (margins,
#: sums, minima), so its value after a reset does not matter and it takes no reset. A reset
#: on every register is one net to the reset input of each flip-flop: at 8 lanes on the ECP5
#: it reached 9164 of them, and routing it around the datapath was what left nextpnr's router
#: unable to finish some placements. The valid flags, tags and control registers keep theirs.
#: ``pipelined_tree``'s registers are all of this kind.
DATA = {"reset_less": True}


class _RegisterEnable(EnableInserter):
    """``EnableInserter`` for the registers only: memory ports keep the enables they are
    given (see the module's docstring). tests/gateware/test_pipeline.py pins what that is for:
    the line buffers' write enable is not gated by the stall."""

    def on_fragment(self, fragment):
        # EnableInserter's own on_fragment also rewrites memory port enables; its base
        # class's gates the registers (the statements of the domain) alone.
        return super(EnableInserter, self).on_fragment(fragment)


class Stage(wiring.Component):
    """A pipeline stage under the stall rule, with ``i`` and ``o`` stream ports.

    A subclass writes its registers as plain ``m.d.sync`` assignments in :meth:`logic`; they
    and those of its submodules load only while ``o.ready`` is high. Its latency, the cycles
    from a beat entering to its result leaving with no stalls, is declared one way: the static
    :meth:`latency_for` of the constructor's parameters, so that a processor's latency is known
    without building its stages. It takes exactly the constructor's keywords, those the
    latency does not depend on too, so that a misspelt one is a TypeError, not a default.
    ``self.latency`` is that figure for this instance (the subclass passes its keywords on to
    this constructor), and tests/gateware/test_stages.py measures it for every stage.
    """

    def __init__(self, signature, **parameters):
        self.latency = self.latency_for(**parameters)
        super().__init__(signature)

    @staticmethod
    def latency_for(**parameters):
        raise NotImplementedError

    def logic(self, m):
        """Add the stage's logic to the module ``m``."""
        raise NotImplementedError

    #: Whether some other enable covers this stage's registers, so that it adds none: set by
    #: :meth:`enclose` for a stage inside another, by :class:`PerLane` for its lanes' own.
    enclosed = False

    def enclose(self, stage):
        """``stage``, a part of this one that stalls with it (its ``o.ready`` is this stage's):
        this stage's enable gates its registers too, so it adds none of its own."""
        stage.enclosed = True
        return stage

    def elaborate(self, platform):
        m = Module()
        self.logic(m)
        m.d.comb += self.i.ready.eq(self.o.ready)
        return m if self.enclosed else _RegisterEnable(self.o.ready)(m)


class PerLane(Stage):
    """``lanes`` copies of the single-pixel ``stage`` (a :class:`Stage` class, built with
    ``parameters``), side by side on one beat.

    The stages that look at one pixel at a time (thresholder, score, contiguity test) need
    nothing from their neighbours, so a beat of ``lanes`` pixels is just ``lanes`` copies fed
    from the lanes of the beat. All copies follow the stall rule on the one ``o.ready``, so
    they stay in step and the first copy's ``valid`` stands for all of them.

    With ``enable_per_lane``, each copy stalls on a register enable of its own, the input
    ``enables`` (one bit a lane, all equal to ``o.ready`` in every cycle: the processor drives
    them from copies of one register), so that the enable of a stage of many registers a
    lane fans out to one lane's registers rather than to all of them across the chip.

    Latency: the stage's. Stall rule: the :class:`Stage`'s.
    """

    def __init__(self, *, stage, lanes, enable_per_lane=False, **parameters):
        self.stages = [stage(**parameters) for _ in range(lanes)]
        self.enable_per_lane = enable_per_lane
        # The copies then gate their own registers, and this stage has none.
        self.enclosed = enable_per_lane
        first = self.stages[0]
        enables = {"enables": In(lanes)} if enable_per_lane else {}
        super().__init__({
            "i": In(stream.Signature(data.ArrayLayout(first.i.payload.shape(), lanes))),
            "o": Out(stream.Signature(data.ArrayLayout(first.o.payload.shape(), lanes))),
            **enables,
        }, stage=stage, lanes=lanes, enable_per_lane=enable_per_lane, **parameters)

    @staticmethod
    def latency_for(*, stage, lanes, enable_per_lane=False, **parameters):
        # The stage's own keywords are checked by its latency_for.
        return stage.latency_for(**parameters)

    def logic(self, m):
        for lane, stage in enumerate(self.stages):
            # With enable_per_lane, not enclosed: the copy's own Stage.elaborate gates its
            # registers by its own o.ready.
            m.submodules[f"lane{lane}"] = stage if self.enable_per_lane else self.enclose(stage)
            m.d.comb += [
                stage.i.valid.eq(self.i.valid),
                stage.i.payload.eq(self.i.payload[lane]),
                stage.o.ready.eq(self.enables[lane] if self.enable_per_lane else self.o.ready),
                self.o.payload[lane].eq(stage.o.payload),
            ]
        m.d.comb += self.o.valid.eq(self.stages[0].o.valid)


def delayed(m, value, cycles, name, shape=None, reset_less=False):
    """``value`` after ``cycles`` clock cycles (of a stage: pipeline advances).

    ``reset_less`` for data that only matters beside a valid flag (see :data:`DATA`)."""
    shape = value.shape() if shape is None else shape
    for stage in range(cycles):
        register = Signal(shape, name=f"{name}_d{stage + 1}", reset_less=reset_less)
        m.d.sync += register.eq(value)
        value = register
    return value


def times(value, constant):
    """``value`` times the non-negative integer ``constant`` as a sum of shifts: no
    multiplier for synthesis to map (a block multiplier's routing costs more than the adds of
    a small constant)."""
    return sum(value << bit for bit in range(constant.bit_length()) if constant >> bit & 1)


def maximum(a, b):
    return Mux(a > b, a, b)


def minimum(a, b):
    return Mux(a < b, a, b)


def pipelined_tree(m, values, combine, name, levels_per_stage=1):
    """Reduce ``values`` with a balanced tree of ``combine``, with a register after every
    ``levels_per_stage`` levels and after the last. Returns (result, latency in cycles)."""
    values = list(values)
    level = latency = 0
    while len(values) > 1:
        paired = [combine(values[k], values[k + 1]) for k in range(0, len(values) - 1, 2)]
        values = paired + values[len(paired) * 2:]
        level += 1
        if level % levels_per_stage == 0 or len(values) == 1:
            registered = []
            for index, value in enumerate(values):
                register = Signal(value.shape(), name=f"{name}_l{level}_{index}", **DATA)
                m.d.sync += register.eq(value)
                registered.append(register)
            values = registered
            latency += 1
    return values[0], latency
