"""What the benches share: values of earlier cycles, and the bench's own sense of time."""

from amaranth.asserts import AnyConst, AnySeq
from amaranth.hdl import Signal

__all__ = ["free", "past", "counting_up_to"]


def free(m, shape, name, *, constant=False):
    """A signal the solver chooses: anew on every cycle, or once for the whole trace
    (``constant``). Each use of an ``AnySeq`` is a value of its own, so a bench that reads one
    value in two places reads it through this signal."""
    signal = Signal(shape, name=name)
    m.d.comb += signal.eq((AnyConst if constant else AnySeq)(shape))
    return signal


def past(m, value, name, cycles=1):
    """``value`` ``cycles`` clock cycles ago (a reset-less register: a reset does not change
    what the last cycle was). Call it outside any ``If``: its register must load every
    cycle."""
    for cycle in range(cycles):
        register = Signal.like(value, name=f"{name}_past{cycle + 1}", reset_less=True)
        m.d.sync += register.eq(value)
        value = register
    return value


def counting_up_to(m, limit, name):
    """A reset-less counter of cycles since the start, that stops at ``limit``: it is 0 in the
    first cycle of a trace, so that the properties that look back can wait for a history."""
    counter = Signal(range(limit + 1), name=name, reset_less=True)
    with m.If(counter != limit):
        m.d.sync += counter.eq(counter + 1)
    return counter
