"""Formal properties of the gateware, written in Amaranth: one module per property set, each a
bench (an ``Elaboratable``) that drives the design under test from free inputs (``AnySeq``,
``AnyConst`` and the free reset), states what the environment promises with ``Assume`` and
what the design must do with ``Assert``. :mod:`cornerpipe.formal` turns each bench into a
SymbiYosys task and runs it; docs/verification.md says what each one proves.

- :mod:`.streams`: the valid/ready rules on every output stream;
- :mod:`.conservation`: beats, flags, keypoint counts and error counts per frame;
- :mod:`.recovery`: a well-formed frame after any input sequence comes out whole;
- :mod:`.window`: the per-window logic equals a direct reading of the spec;
- :mod:`.axi_lite`: the AXI4-Lite slave's handshakes, responses and register writes.
"""
