import contextlib
import os
import sys

from .cli import ExitStatus, main

status = main()
if status in (ExitStatus.INTERRUPTED, ExitStatus.TERMINATED):
    # Its files finished, an interrupted run ends now: neither the work it left running on
    # other threads nor the interpreter's teardown (a second, with numba and Amaranth loaded)
    # is waited for.
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError):
            stream.flush()
    os._exit(status)
sys.exit(status)
