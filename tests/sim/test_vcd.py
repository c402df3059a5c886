"""The waveforms both simulators write: a clock whose period, in the file's own timescale, is
the simulated clock's (10 ns), and the reset traced beside it."""

import re

import pytest

from cornerpipe import simulate
from cornerpipe.sim.amaranth import CLOCK_PERIOD
from pictures import picture

UNITS = {"s": 1, "ms": 1e-3, "us": 1e-6, "ns": 1e-9, "ps": 1e-12, "fs": 1e-15}


def waveform(text):
    """(the timescale in seconds, {signal name: id code} of the top scope's signals, the times
    at which each id code changes)."""
    number, unit = re.search(r"\$timescale\s+(\d+)\s*(\w+)\s+\$end", text).groups()
    header, body = text.split("$enddefinitions", 1)
    top = header.split("$scope", 3)[1 if "module TOP" in header else 2]
    codes = {name: code for code, name in re.findall(r"\$var \w+ \d+ (\S+) (\S+)", top)}
    changes, now = {}, None
    for line in body.splitlines():
        if line.startswith("#"):
            now = int(line[1:])
        elif line and now is not None:
            code = line[1:] if line[0] in "01xz" else line.split()[-1]
            changes.setdefault(code, []).append(now)
    return int(number) * UNITS[unit], codes, changes


@pytest.mark.parametrize("simulator", [
    pytest.param("verilator", marks=pytest.mark.verilator), "amaranth"])
def test_the_clock_is_the_simulated_one_and_the_reset_is_traced(simulator, tmp_path):
    # The picture of test_simulate_cli's waveform test: the same traced build.
    vcd = tmp_path / "wave.vcd"
    simulate(picture(12, 9, seed=4), 35, simulator=simulator, vcd=vcd)
    unit, codes, changes = waveform(vcd.read_text())
    assert {"clk", "rst"} <= set(codes), codes
    toggles = changes[codes["clk"]]
    edges = toggles[1::2] if simulator == "verilator" else toggles[::2]
    periods = [(later - earlier) * unit for earlier, later in zip(edges, edges[1:])]
    assert periods == [pytest.approx(CLOCK_PERIOD)] * len(periods) and CLOCK_PERIOD == 10e-9
    assert len(edges) > 12 * 9
