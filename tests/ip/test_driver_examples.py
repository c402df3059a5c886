"""docs/ip.md's driver sequences against the core: the C ``fast_start``, compiled with the
system C compiler against a stub that holds the registers, and the Python ``start``, run with
a read32/write32 on a dict; every write each made (or would have made) goes to the core's
register slave in Amaranth's simulator. A driver must refuse exactly the sizes the core
refuses, and every write of a start it makes must answer OKAY."""

import importlib.util
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from test_axi_lite import CONFIG, simulate, write

import cornerpipe
from cornerpipe.gateware import ProcessorConfig
from cornerpipe.gateware.axi import IP_NAME
from cornerpipe.gateware.axi.core import register_checks
from cornerpipe.gateware.axi.lite import OKAY
from cornerpipe.gateware.axi.registers import most_keypoints, register_map
from cornerpipe.ip import register_files

DOCS = Path(cornerpipe.__file__).parents[2] / "docs" / "ip.md"
#: What fast_start and start write, in the order they write it.
WRITTEN = ("THRESHOLD", "WIDTH", "HEIGHT", "MAX_KEYPOINTS", "IRQ_STATUS", "IRQ_ENABLE",
           "CONTROL")
#: The registers of a case's values (width, height, threshold, max_keypoints).
ASKED = ("WIDTH", "HEIGHT", "THRESHOLD", "MAX_KEYPOINTS")
#: The stub's mark of a register not written.
UNWRITTEN = 0xDEADBEEF

STUB = r"""
#include <stdio.h>

static uint32_t core[64];

int main(void)
{
    unsigned width, height, threshold, max_keypoints;
    static const unsigned written[] = {%(written)s};
    core[CORNERPIPE_FAST_IP_ID / 4] = CORNERPIPE_FAST_IP_ID_RESET;
    core[CORNERPIPE_FAST_IP_CONFIG / 4] = CORNERPIPE_FAST_IP_CONFIG_RESET;
    core[CORNERPIPE_FAST_IP_MAX_WIDTH / 4] = CORNERPIPE_FAST_IP_MAX_WIDTH_RESET;
    core[CORNERPIPE_FAST_IP_MAX_HEIGHT / 4] = CORNERPIPE_FAST_IP_MAX_HEIGHT_RESET;
    while (scanf("%%u %%u %%u %%u", &width, &height, &threshold, &max_keypoints) == 4) {
        unsigned index;
        int result;
        for (index = 0; index < sizeof written / sizeof written[0]; index++)
            core[written[index] / 4] = 0x%(unwritten)Xu;
        result = fast_start((uintptr_t)core, width, height, threshold, max_keypoints);
        printf("%%d", result);
        for (index = 0; index < sizeof written / sizeof written[0]; index++)
            printf(" %%u", core[written[index] / 4]);
        printf("\n");
    }
    return 0;
}
"""


def _block(language, after):
    """The first ``language`` code block of docs/ip.md after the text ``after``."""
    text = DOCS.read_text()
    return re.search(rf"```{language}\n(.*?)```", text[text.index(after):], re.S).group(1)


def _config(lanes):
    # The slave of test_axi_lite (CONFIG's map: 32 x 16) with this build's checks.
    return ProcessorConfig.create(max_width=CONFIG.max_width, max_height=CONFIG.max_height,
                                  lanes=lanes)


def _cases(config):
    """(width, height, threshold, max_keypoints): a good start, and each value stepped
    around every rule the core checks."""
    good = (config.max_width, config.max_height, 20, 0)
    most = most_keypoints(config)
    widths = sorted({*range(3 * config.lanes + 9), config.max_width - 1,
                     config.max_width + 1, config.max_width + config.lanes})
    cases = [good]
    cases += [(width, *good[1:]) for width in widths]
    cases += [(good[0], height, *good[2:]) for height in (0, 6, 7, 8, config.max_height + 1)]
    cases += [(*good[:2], threshold, 0) for threshold in (0, 255, 256)]
    cases += [(*good[:3], keypoints) for keypoints in (1, most, most + 1)]
    return cases


def _core_answers(config, writes):
    """BRESP of each (register name, value) write, made in turn to the core's slave."""
    offsets = {register.name: register.offset for register in register_map(config)}
    answers = []

    async def testbench(ctx, dut):
        for name, value in writes:
            answers.append(await write(ctx, dut, offsets[name], value))
    simulate(testbench, checks=register_checks(config))
    return answers


def _check_driver(config, started):
    """``started[case]`` is the writes the driver made for ``case``, or None if it refused:
    it refuses exactly what the core refuses, and the core takes all it writes."""
    cases = list(started)
    asked = [(name, value) for case in cases for name, value in zip(ASKED, case)]
    made = [write for case in cases for write in started[case] or ()]
    answers = iter(_core_answers(config, asked))
    refused = {case: max(next(answers) for _ in ASKED) != OKAY for case in cases}
    assert refused[cases[0]] is False, "the good start must be taken"
    for case in cases:
        assert (started[case] is None) == refused[case], \
            f"{case}: the driver {'refused' if started[case] is None else 'took'} it"
    assert [name for name, _ in started[cases[0]]] == list(WRITTEN)
    assert _core_answers(config, made) == [OKAY] * len(made)


@pytest.mark.skipif(shutil.which("cc") is None, reason="needs a C compiler")
@pytest.mark.parametrize("lanes", [1, 4])
def test_the_c_fast_start_refuses_what_the_core_refuses(lanes, tmp_path):
    config = _config(lanes)
    header = f"{IP_NAME}_regs.h"
    (tmp_path / header).write_text(register_files(config)[header])
    offsets = ", ".join(f"CORNERPIPE_FAST_IP_{name}" for name in WRITTEN)
    source = tmp_path / "driver.c"
    source.write_text(_block("c", "## Driver sequences")
                      + STUB % {"written": offsets, "unwritten": UNWRITTEN})
    program = tmp_path / "driver"
    subprocess.run(["cc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-o", str(program),
                    str(source)], check=True, cwd=tmp_path)
    cases = _cases(config)
    output = subprocess.run([str(program)], input="".join(f"{' '.join(map(str, case))}\n"
                                                          for case in cases),
                            capture_output=True, text=True, check=True).stdout.splitlines()
    started = {}
    for case, line in zip(cases, output, strict=True):
        result, *values = map(int, line.split())
        assert result in (0, -2), (case, result)
        if result:
            assert values == [UNWRITTEN] * len(WRITTEN), f"{case}: refused, yet wrote"
        started[case] = None if result else list(zip(WRITTEN, values))
    _check_driver(config, started)


@pytest.mark.parametrize("lanes", [1, 4])
def test_the_python_start_refuses_what_the_core_refuses(lanes, tmp_path, monkeypatch):
    config = _config(lanes)
    files = register_files(config)
    module = tmp_path / f"{IP_NAME}_regs.py"
    module.write_text(files[module.name])
    spec = importlib.util.spec_from_file_location(module.stem, module)
    regs = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(regs)
    monkeypatch.setitem(sys.modules, module.stem, regs)
    driver = {}
    exec(_block("python", "Python, with the generated module"), driver)
    names = {register.offset: register.name for register in register_map(config)}
    values = {register.offset: register.reset for register in register_map(config)}
    started = {}
    for case in _cases(config):
        writes = []

        def write32(offset, value, writes=writes):
            writes.append((names[offset], value))
        try:
            driver["start"](values.__getitem__, write32, *case)
        except ValueError:
            assert not writes, f"{case}: refused, yet wrote"
            started[case] = None
        else:
            started[case] = writes
    _check_driver(config, started)
