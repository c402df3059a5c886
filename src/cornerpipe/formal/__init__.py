"""Formal verification with SymbiYosys: the properties, one bench per property set
(:mod:`.properties`), the driver (:mod:`.driver`) that writes, runs and reads one sby task, and
the table of property sets and configurations (:mod:`.checks`) that ``make formal`` runs
(``python -m cornerpipe.formal``); docs/verification.md says what is proven."""

from .checks import CHECKS, Check, run_check
from .driver import FormalResult, run_sby

__all__ = ["CHECKS", "Check", "FormalResult", "run_check", "run_sby"]
