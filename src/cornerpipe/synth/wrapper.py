"""The pin-limited wrapper: a design for a package with fewer pins than its ports, and the
Verilog of the processor or the IP core, inside the wrapper when the target needs it."""

import functools

from amaranth.back import verilog
from amaranth.hdl import Cat, Module, Shape, Signal, Value
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

from ..gateware import FastProcessor
from ..gateware.axi import FastIP
from .runs import TOP

__all__ = ["PinLimitedTop", "verilog_for"]


class PinLimitedTop(wiring.Component):
    """A design for a package with fewer pins than its ports. The ports for whose path
    ``kept(path)`` is true stay ports (its streams' valid and ready, say); its other inputs
    (the runtime settings, the payloads not kept) come from a shift register loaded one bit
    per clock, and its other outputs (the status, the payloads not kept) leave as one parity
    bit, so that no logic of the design can be optimised away. Costs one flip-flop per shifted
    bit and a few LUTs, which the numbers then include."""

    def __init__(self, design, *, kept):
        self.design = design
        self._kept = kept
        ports = {}
        for path, member, _ in design.signature.flatten(design):
            if kept(path):
                ports["__".join(map(str, path))] = In(member.shape) if member.flow == In \
                    else Out(member.shape)
        super().__init__({**ports, "settings_in": In(1), "settings_shift": In(1),
                          "status_parity": Out(1)})

    def elaborate(self, platform):
        m = Module()
        m.submodules.design = design = self.design
        inputs, outputs = [], []
        for path, member, value in design.signature.flatten(design):
            if self._kept(path):
                port = getattr(self, "__".join(map(str, path)))
                m.d.comb += value.eq(port) if member.flow == In else port.eq(value)
            else:
                (inputs if member.flow == In else outputs).append(value)
        settings = Cat(*inputs)
        shift = Signal(len(settings))
        with m.If(self.settings_shift):
            m.d.sync += shift.eq(Cat(self.settings_in, shift[:-1]))
        m.d.comb += [settings.eq(shift), self.status_parity.eq(Cat(*outputs).xor())]
        return m


#: The processor's streams.
_STREAMS = ("i", "o", "keypoints")


def _is_handshake(path):
    """A stream's valid or ready: the processor's ``("i", "valid")``, the IP's
    ``("s_axis_video_tvalid",)`` or ``("s_axi_ctrl_arready",)``."""
    return str(path[-1]).endswith(("valid", "ready"))


def _port_bits(component):
    """Top-level pins: every port bit, and the clock and reset."""
    return sum(Value.cast(value).shape().width
               for _, _, value in component.signature.flatten(component)) + 2


#: Designs whose Verilog a process keeps: the runs of one design (a seed each, and the
#: synthesis that the first of them makes) generate it once, not once a run.
KEPT_DESIGNS = 8


@functools.lru_cache(maxsize=KEPT_DESIGNS)
def verilog_for(config, target, top="processor"):
    """(the Verilog of the processor or of the IP core (``top``), inside PinLimitedTop when the
    package has too few pins for its ports; whether it is in PinLimitedTop).

    The same arguments give the same text, so a process generates it once
    (:data:`KEPT_DESIGNS` at a time)."""
    design = FastProcessor(config) if top == "processor" else FastIP(config)
    pin_limited = target.io_pins is not None and _port_bits(design) > target.io_pins
    if pin_limited and top == "ip":
        design = PinLimitedTop(design, kept=_is_handshake)
    elif pin_limited:
        # With several lanes the streams alone may need more pins than there are.
        stream_bits = sum(Shape.cast(member.shape).width
                          for path, member, _ in design.signature.flatten(design)
                          if path[0] in _STREAMS)
        payloads = stream_bits + 5 > target.io_pins
        design = PinLimitedTop(design, kept=lambda path: len(path) == 2 and path[0] in _STREAMS
                               and (not payloads or _is_handshake(path)))
    return verilog.convert(design, name=TOP), pin_limited
