"""The FAST processor in Amaranth HDL: one component per pipeline stage (in :mod:`.stages`),
the stall rule they share and the per-lane copies of a stage (:mod:`.pipeline`), the frame
contract (:mod:`.geometry`) and the payloads they pass (:mod:`.layouts`), assembled in
:mod:`.processor`."""

from .processor import TOP_NAME, FastProcessor, ProcessorConfig

__all__ = ["FastProcessor", "ProcessorConfig", "TOP_NAME"]
