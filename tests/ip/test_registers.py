"""The register map and what is generated from it: the C header, the Python module and the
Markdown table say what the map says, and the map checks itself."""

import re
from pathlib import Path

import pytest

import cornerpipe
from cornerpipe import spec
from cornerpipe.gateware import ProcessorConfig
from cornerpipe.gateware.axi.registers import (
    MAGIC,
    VERSION,
    Field,
    Register,
    c_header,
    config_word,
    markdown_table,
    python_module,
    register_map,
)

CONFIGS = [ProcessorConfig.create(max_width=32, max_height=16),
           ProcessorConfig.create(max_width=640, max_height=480, lanes=4, preset="opencv")]


def expected_constants(registers):
    """{symbol: value} of every constant the generators must give, from the map itself."""
    constants = {"MAGIC": MAGIC, "VERSION": VERSION}
    for register in registers:
        constants[register.name] = register.offset
        constants[f"{register.name}_RESET"] = register.reset
        for field in register.fields:
            constants[f"{register.name}_{field.name.upper()}_SHIFT"] = field.lsb
            constants[f"{register.name}_{field.name.upper()}_MASK"] = field.mask
    return constants


@pytest.mark.parametrize("config", CONFIGS, ids=("small", "opencv-4"))
def test_the_python_module_is_the_map(config):
    registers = register_map(config)
    namespace = {}
    exec(python_module(registers), namespace)
    given = {name: value for name, value in namespace.items() if name.isupper()}
    assert given == expected_constants(registers)


@pytest.mark.parametrize("config", CONFIGS, ids=("small", "opencv-4"))
def test_the_c_header_is_the_map(config):
    registers = register_map(config)
    text = c_header(registers, prefix="FAST")
    defines = {name: int(value, 0) for name, value in
               re.findall(r"^#define FAST_(\w+) (0x[0-9A-F]+|\d+)u$", text, re.M)}
    assert defines == expected_constants(registers)
    assert text.startswith("/*") and "#ifndef FAST_REGS_H" in text


@pytest.mark.parametrize("config", CONFIGS, ids=("small", "opencv-4"))
def test_the_markdown_table_is_the_map(config):
    registers = register_map(config)
    rows = [line.split("|")[1:-1] for line in markdown_table(registers).splitlines()[2:]]
    named = [(int(row[0], 16), row[1].strip(), row[2].strip(), int(row[3], 16))
             for row in rows if row[0].strip()]
    assert named == [(r.offset, r.name, r.access, r.reset) for r in registers]
    assert len(rows) == len(registers) + sum(len(r.fields) for r in registers)


def test_the_docs_give_the_generated_table():
    docs = Path(cornerpipe.__file__).parents[2] / "docs" / "ip.md"
    default = ProcessorConfig.create(max_width=512, max_height=4096)
    assert markdown_table(register_map(default)) in docs.read_text()


def test_the_docs_give_the_code_s_latency_and_cycles():
    """docs/ip.md's worked figures: the lag and latency of both presets at 1 pixel per clock,
    and the cycles of a 640 x 480 frame at 1 and 4 lanes, by the page's formula and by
    ProcessorConfig.cycles_per_frame."""
    docs = (Path(cornerpipe.__file__).parents[2] / "docs" / "ip.md").read_text()
    latency = re.search(r"e\.g\. (\d+) lines, (\d+) beats and (\d+) cycles for\s+`kraft2008` "
                        r"at 1 pixel per clock, (\d+) lines, (\d+) beats and (\d+) cycles for "
                        r"`opencv`", docs)
    cycles = re.search(r"latency cycles: (\d+) for 640 x 480 \(`kraft2008`, 1\s+lane\), "
                       r"(\d+) at 4 lanes", docs)
    assert latency and cycles, "docs/ip.md's worked figures moved"
    figures = []
    for preset in ("kraft2008", "opencv"):
        config = ProcessorConfig.create(max_width=640, max_height=480, preset=preset)
        figures += [config.lag, config.lag_beats, config.latency]
    assert [int(figure) for figure in latency.groups()] == figures
    for lanes, documented in zip((1, 4), cycles.groups()):
        config = ProcessorConfig.create(max_width=640, max_height=480, lanes=lanes)
        by_formula = 640 // lanes * (480 + config.lag) + config.lag_beats + config.latency
        assert int(documented) == by_formula == config.cycles_per_frame(640, 480)


def test_the_map_has_the_issue_s_registers_in_order():
    registers = register_map(CONFIGS[0])
    assert [(r.name, r.offset) for r in registers] == [
        ("ID", 0x00), ("CONFIG", 0x04), ("MAX_WIDTH", 0x08), ("MAX_HEIGHT", 0x0C),
        ("CONTROL", 0x10), ("STATUS", 0x14), ("THRESHOLD", 0x18), ("WIDTH", 0x1C),
        ("HEIGHT", 0x20), ("MAX_KEYPOINTS", 0x24), ("KEYPOINTS_DROPPED", 0x28),
        ("FRAMES", 0x2C), ("LAST_COUNT", 0x30), ("ERRORS", 0x34), ("IRQ_ENABLE", 0x38),
        ("IRQ_STATUS", 0x3C)]
    assert [r.access for r in registers if r.access != "ro"] == ["rw"] * 6 + ["w1c"]


@pytest.mark.parametrize("lanes", [4, 16])
def test_config_describes_the_build(lanes):
    config = ProcessorConfig.create(max_width=640, max_height=480, lanes=lanes,
                                    preset="opencv", arc_length=12)
    registers = {r.name: r for r in register_map(config)}
    word = config_word(config)

    def field(name):
        return (word & registers["CONFIG"].field(name).mask) >> registers["CONFIG"].field(
            name).lsb
    assert (field("lanes"), field("arc_length"), field("nms"), field("keypoints")) == \
        (lanes, 12, 3, 1)
    assert spec.SCORES[field("score")] == "max-threshold"
    assert spec.NMS_TIES[field("nms_ties")] == "suppress"
    assert registers["WIDTH"].reset == 640 and registers["HEIGHT"].reset == 480


@pytest.mark.parametrize("build, message", [
    (lambda: Field("x", 30, 4, ""), "field x must lie within bits 0..31, not at bit 30 "
                                    "with width 4"),
    (lambda: Register("R", 0x02, "rw", (), 0, ""), "register R: offset must be a multiple of "
                                                    "4, not 0x2"),
    (lambda: Register("R", 0x04, "wo", (), 0, ""), "register R: access must be one of ro, rw, "
                                                    "w1c, not 'wo'"),
    (lambda: Register("R", 0x04, "rw", (Field("a", 0, 2, ""), Field("b", 1, 2, "")), 0, ""),
     "register R: its fields overlap"),
    (lambda: Register("R", 0x04, "rw", (Field("a", 0, 2, ""),), 4, ""),
     "register R: reset 0x4 sets bits outside its fields"),
])
def test_the_map_checks_itself(build, message):
    with pytest.raises(ValueError) as error:
        build()
    assert str(error.value) == message


@pytest.mark.parametrize("config", CONFIGS, ids=("1 lane", "4 lanes"))
def test_the_sizes_out_of_reset_are_ones_the_processor_takes(config):
    """The IP's processor leaves out its own size check (ProcessorConfig.sizes_checked): the
    slave refuses a WIDTH or HEIGHT that does not fit, and what the registers hold out of reset
    must fit too."""
    resets = {register.name: register.reset for register in register_map(config)}
    config.check_frame(resets["WIDTH"], resets["HEIGHT"])
