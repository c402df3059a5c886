"""``--name``: every reserved word of Verilog-2005 and SystemVerilog is refused in one line by
``cornerpipe verilog`` and ``cornerpipe ip`` (and by :func:`cornerpipe.ip.ip_files`), and the
instantiation template of a name that is taken compiles in Verilator."""

import os
import subprocess
import sys

import pytest

from cornerpipe.gateware import ProcessorConfig
from cornerpipe.ip import RESERVED_WORDS, ip_files
from cornerpipe.sim.verilator import verilator_environment
from cornerpipe.spec import ParameterError
from support import only_error, run

EVERY_WORD = sorted(set().union(*RESERVED_WORDS.values()))
#: Names at the edges of the rules (two, since each is a conversion of the IP): a keyword in
#: capitals; a leading underscore, a dollar sign and a keyword inside.
ACCEPTED = ("Begin", "_module$7")


def test_the_lists_are_the_standards_annexes():
    # IEEE 1800-2017 Table B.1 lists 248 words, the 124 of IEEE 1364-2005 among them.
    assert len(EVERY_WORD) == 248 and len(RESERVED_WORDS["Verilog-2005"]) == 124
    assert {"begin", "uwire", "logic", "interface", "nettype", "unique0"} <= set(EVERY_WORD)


@pytest.mark.parametrize("command", ["verilog", "ip"])
def test_every_reserved_word_is_refused_in_one_line(command, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for word in EVERY_WORD:
        language = "Verilog-2005" if word in RESERVED_WORDS["Verilog-2005"] else "SystemVerilog"
        status, _, err = run(capsys, command, "--max-width", "16", "--name", word, "-o", "out")
        assert status == 2 and only_error(err) == (
            f"--name must be an identifier that Verilog-2005 and SystemVerilog do not reserve, "
            f"not {word!r} (a {language} keyword)"), (word, err)
    assert not list(tmp_path.iterdir())


def test_the_library_refuses_them_too():
    config = ProcessorConfig.create(max_width=16, max_height=16)
    with pytest.raises(ParameterError, match=r"^name must be an identifier .* not 'wire'"):
        ip_files(config, name="wire")


@pytest.mark.verilator
def test_the_templates_of_accepted_names_compile_in_verilator(tmp_path):
    config = ProcessorConfig.create(max_width=16, max_height=16)
    sources, instances = [], []
    for name in ACCEPTED:
        files = ip_files(config, name=name)
        (tmp_path / f"{name}.v").write_text(files[f"{name}.v"])
        sources.append(f"{name}.v")
        instances.append(files[f"{name}_instance.v"])
    # Each template, as a user pastes it, in a module of its own.
    (tmp_path / "templates.v").write_text("".join(
        f"module uses_{index};\n{text}endmodule\n" for index, text in enumerate(instances))
        + "module templates;\n" + "".join(f"uses_{index} uses_{index}_0 ();\n"
                                          for index in range(len(instances))) + "endmodule\n")
    result = subprocess.run(
        [sys.executable, "-m", "verilator", "--lint-only", "-Wno-fatal", "-Wno-lint",
         "-Wno-style", "--top-module", "templates", *sources, "templates.v"],
        cwd=tmp_path, env=dict(os.environ, **verilator_environment()), capture_output=True,
        text=True)
    assert result.returncode == 0, result.stderr[-3000:]
    assert "%Error" not in result.stderr
