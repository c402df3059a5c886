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
#: A name at the edges of the rules (one: each is a conversion of the IP): a keyword in
#: capitals, with a dollar sign and a digit.
ACCEPTED = "Begin$1"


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


def lint(folder, *files, top):
    """Verilator's --lint-only of ``files`` in ``folder``: (exit status, its messages)."""
    result = subprocess.run(
        [sys.executable, "-m", "verilator", "--lint-only", "-Wno-fatal", "-Wno-lint",
         "-Wno-style", "--top-module", top, *files],
        cwd=folder, env=dict(os.environ, **verilator_environment()), capture_output=True,
        text=True)
    return result.returncode, result.stderr


@pytest.mark.verilator
def test_the_template_of_an_accepted_name_compiles_in_verilator(tmp_path):
    files = ip_files(ProcessorConfig.create(max_width=16, max_height=16), name=ACCEPTED)
    (tmp_path / "core.v").write_text(files[f"{ACCEPTED}.v"])
    # The template as a user pastes it, in a module of their own.
    template = files[f"{ACCEPTED}_instance.v"]
    (tmp_path / "uses.v").write_text(f"module uses;\n{template}endmodule\n")
    status, messages = lint(tmp_path, "core.v", "uses.v", top="uses")
    assert status == 0 and "%Error" not in messages, messages[-3000:]
    # What the refusal spares: the same template for a reserved word does not compile.
    (tmp_path / "reserved.v").write_text(
        "module reserved;\n" + template.replace(ACCEPTED, "begin") + "endmodule\n")
    status, messages = lint(tmp_path, "reserved.v", top="reserved")
    assert status != 0 and "%Error" in messages
