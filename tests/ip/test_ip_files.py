"""``cornerpipe ip``: the file set it writes agrees with the register map and the module's
ports, FuseSoC lints the core with Verilator, and bad options are one-line errors."""

import os
import re
import shutil
import subprocess
import sys

import pytest
import yaml

from cornerpipe.cli import main
from cornerpipe.gateware import ProcessorConfig
from cornerpipe.gateware.axi import IP_NAME
from cornerpipe.gateware.axi.registers import c_header, markdown_table, register_map
from cornerpipe.ip import ip_files, register_files
from cornerpipe.sim.verilator import verilator_environment
from cornerpipe.spec import ParameterError
from cornerpipe.tools import executable
from support import only_error, run

OPTIONS = ["--max-width", "32", "--max-height", "16", "--lanes", "2", "--preset", "opencv",
           "--clock-mhz", "150"]
CONFIG = ProcessorConfig.create(max_width=32, max_height=16, lanes=2, preset="opencv")
FILES = {f"{IP_NAME}{suffix}" for suffix in (".v", ".vlt", ".core", "_regs.h", "_regs.py",
                                             "_regs.md", "_instance.v", ".sdc", ".xdc",
                                             "_tb.v")}


@pytest.fixture(scope="module")
def ip_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("ip")
    assert main(["ip", *OPTIONS, "-o", str(folder)]) == 0
    return folder


def test_the_file_set_is_written(ip_dir):
    assert {path.name for path in ip_dir.iterdir()} == FILES
    registers = register_map(CONFIG)
    assert (ip_dir / f"{IP_NAME}_regs.h").read_text() == c_header(registers,
                                                                prefix=IP_NAME.upper())
    assert (ip_dir / f"{IP_NAME}_regs.md").read_text() == markdown_table(registers)
    # What the driver tests read without a netlist is what the core ships.
    shipped = register_files(CONFIG)
    assert set(shipped) == {f"{IP_NAME}_regs.{kind}" for kind in ("h", "py", "md")}
    for name, text in shipped.items():
        assert (ip_dir / name).read_text() == text, name
    with pytest.raises(ValueError, match="keypoints=True"):
        register_files(ProcessorConfig.create(max_width=32, max_height=16, keypoints=False))


def test_the_ports_carry_the_axi_names(ip_dir):
    verilog = (ip_dir / f"{IP_NAME}.v").read_text()
    header = verilog[verilog.index(f"module {IP_NAME}("):]
    header = header[:header.index(");")]
    ports = set(re.findall(r"\w+", header)[2:])
    axis = {f"{prefix}_{name}" for prefix, names in (
        ("s_axis_video", "tdata tuser tlast tvalid tready"),
        ("m_axis_dense", "tdata tuser tlast tvalid tready"),
        ("m_axis_keypoints", "tdata tlast tvalid tready")) for name in names.split()}
    channels = {"aw": "addr prot valid ready", "w": "data strb valid ready",
                "b": "resp valid ready", "ar": "addr prot valid ready",
                "r": "data resp valid ready"}
    lite = {f"s_axi_ctrl_{channel}{name}" for channel, names in channels.items()
            for name in names.split(" ")}
    assert ports == axis | lite | {"aclk", "aresetn", "irq"}
    assert re.search(r"input \[15:0\] s_axis_video_tdata;", verilog)      # 2 lanes
    assert re.search(r"output \[31:0\] m_axis_dense_tdata;", verilog)
    # The instantiation template connects every port once.
    template = (ip_dir / f"{IP_NAME}_instance.v").read_text()
    assert set(re.findall(r"^\s+\.(\w+)\(\1\),?$", template, re.M)) == ports


def test_the_core_file_names_the_files_and_a_lint_target(ip_dir):
    core = yaml.safe_load((ip_dir / f"{IP_NAME}.core").read_text())
    files = [next(iter(entry)) for entry in core["filesets"]["rtl"]["files"]]
    assert files == [f"{IP_NAME}.v", f"{IP_NAME}.vlt"]
    assert core["targets"]["lint"]["tools"]["verilator"]["mode"] == "lint-only"
    assert core["targets"]["lint"]["toplevel"] == IP_NAME


def test_the_constraints_clock_aclk_at_the_frequency_given(ip_dir):
    for suffix in (".sdc", ".xdc"):
        lines = [line for line in (ip_dir / f"{IP_NAME}{suffix}").read_text().splitlines()
                 if line and not line.startswith("#")]
        assert lines == ["create_clock -name aclk -period 6.667 [get_ports aclk]"], suffix
    core = yaml.safe_load((ip_dir / f"{IP_NAME}.core").read_text())
    assert core["filesets"]["constraints"]["files"] == [
        {f"{IP_NAME}.sdc": {"file_type": "SDC"}}, {f"{IP_NAME}.xdc": {"file_type": "xdc"}}]
    assert core["targets"]["default"]["filesets"] == ["rtl", "constraints"]


@pytest.mark.parametrize("clock_mhz", [0, -5.0, float("inf"), True, "100"])
def test_the_library_checks_the_clock(clock_mhz):
    with pytest.raises(ParameterError, match=r"^clock_mhz must be a positive number, not "):
        ip_files(CONFIG, clock_mhz=clock_mhz)


def test_the_core_has_a_sim_target_with_its_bench(ip_dir):
    core = yaml.safe_load((ip_dir / f"{IP_NAME}.core").read_text())
    sim = core["targets"]["sim"]
    assert sim["toplevel"] == f"{IP_NAME}_tb" and sim["filesets"] == ["rtl", "bench"]
    assert sim["tools"]["verilator"]["mode"] == "binary"
    assert core["filesets"]["bench"]["files"] == [
        {f"{IP_NAME}_tb.v": {"file_type": "verilogSource"}}]
    bench = (ip_dir / f"{IP_NAME}_tb.v").read_text()
    assert re.search(rf"^module {IP_NAME}_tb;$", bench, re.M)
    assert "always #(3.3333) aclk = ~aclk;" in bench                 # 150 MHz
    # It connects every port of the core, and checks ID and THRESHOLD by the register map.
    verilog = (ip_dir / f"{IP_NAME}.v").read_text()
    header = verilog[verilog.index(f"module {IP_NAME}("):]
    ports = set(re.findall(r"\w+", header[:header.index(");")])[2:])
    assert set(re.findall(r"^\s+\.(\w+)\(\1\),?$", bench, re.M)) == ports
    registers = {register.name: register for register in register_map(CONFIG)}
    assert f"axi_read(8'h{registers['ID'].offset:02x}, value);" in bench
    assert f"if (value !== 32'h{registers['ID'].reset:08x})" in bench
    assert f"axi_write(8'h{registers['THRESHOLD'].offset:02x}, 32'd42);" in bench


@pytest.mark.verilator
def test_verilator_takes_the_bench(ip_dir, tmp_path):
    """The bench and the core lint clean of errors with Verilator's timing (what the sim
    target builds with); building and running it (fusesoc run --target sim) takes a minute,
    so the suite stops at the lint."""
    result = subprocess.run(
        [sys.executable, "-m", "verilator", "--lint-only", "--timing", "-Wno-fatal",
         "--top-module", f"{IP_NAME}_tb", f"{IP_NAME}.vlt", f"{IP_NAME}.v", f"{IP_NAME}_tb.v"],
        cwd=ip_dir, env=dict(os.environ, **verilator_environment()), capture_output=True,
        text=True)
    assert result.returncode == 0, result.stderr[-3000:]
    warnings = re.findall(r"%Warning-(\w+): " + re.escape(f"{IP_NAME}_tb.v"), result.stderr)
    assert warnings == [], result.stderr[-3000:]


def fusesoc_lint(cores, build):
    """Run the core's ``lint`` target with FuseSoC: (exit status, its output)."""
    environment = dict(os.environ, **verilator_environment())
    result = subprocess.run(
        [executable("fusesoc"), "--cores-root", str(cores), "run", "--build-root", str(build),
         "--target", "lint", "--tool", "verilator", f"cornerpipe:ip:{IP_NAME}"],
        cwd=build.parent, env=environment, capture_output=True, text=True)
    return result.returncode, result.stdout + result.stderr


@pytest.mark.verilator
def test_fusesoc_lints_the_core_with_verilator(ip_dir, tmp_path):
    status, output = fusesoc_lint(ip_dir, tmp_path / "build")
    assert status == 0, output[-3000:]
    settings = next((tmp_path / "build").rglob("config.mk")).read_text()
    assert "-Wall" in settings
    # Without its waivers the same run fails: the lint does look at the Verilog.
    bare = tmp_path / "bare"
    shutil.copytree(ip_dir, bare, ignore=shutil.ignore_patterns("build"))
    (bare / f"{IP_NAME}.vlt").write_text("`verilator_config\n")
    status, output = fusesoc_lint(bare, tmp_path / "bare-build")
    assert status != 0 and "%Warning-WIDTHEXPAND" in output


@pytest.mark.parametrize("arguments, message", [
    ([], "the following arguments are required: -o/--output"),
    (["--max-width", "33", "--lanes", "2", "-o", "x"],
     "--max-width must be a multiple of --lanes (2), not 33"),
    (["--max-width", "4", "-o", "x"], "--max-width must be an integer of at least 7, not 4"),
    (["--nms", "4", "-o", "x"], "--nms must be one of 0, 3, 5, not 4"),
    (["--name", "9x", "-o", "x"], "--name must be a Verilog identifier (a letter or _, then "
                                  "letters, digits, _ or $), not '9x'"),
    (["--clock-mhz", "0", "-o", "x"], "argument --clock-mhz: expected a positive number, not '0'"),
])
def test_bad_options_are_one_line_errors(arguments, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    status, _, err = run(capsys, "ip", *arguments)
    assert status == 2 and only_error(err) == message
    assert not (tmp_path / "x").exists()
