"""The FAST processor in Amaranth HDL: one component per pipeline stage (in :mod:`.stages`),
the stall rule they share (:mod:`.pipeline`), the stream pieces between them (:mod:`.streams`)
and the payloads they pass (:mod:`.layouts`), assembled in :mod:`.processor`."""

from .processor import TOP_NAME, FastProcessor, ProcessorConfig

__all__ = ["FastProcessor", "ProcessorConfig", "TOP_NAME"]
