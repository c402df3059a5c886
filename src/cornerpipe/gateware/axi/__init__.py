"""The processor as an IP core: AXI4-Stream video and keypoint streams, AXI4-Lite registers
(:mod:`.registers`, the one register map; :mod:`.lite`, the slave), the keypoint cap
(:mod:`.cap`), the end beat's wait for the dense stream (:mod:`.frame_end`) and the wrapper
(:mod:`.core`)."""

from .core import IP_NAME, AxiTop, FastIP
from .registers import register_map

__all__ = ["FastIP", "AxiTop", "IP_NAME", "register_map"]
