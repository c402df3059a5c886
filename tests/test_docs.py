"""The documents run as written: every shell command of README.md and docs/*.md (their ```sh,
```console and ```bash blocks, and the ``$ `` lines of blocks of no language) that runs in
under a minute here is run, in order, in a fresh folder per document, with the venv's
``cornerpipe`` on PATH, and must exit 0; the longer ones
are listed in :data:`NOT_RUN` with the reason, and the list is kept in step with the documents.
Beside them: what the documents say about the project itself (its licence, its benchmarks, the
demo's figures, the runtime-input rule stated once) holds.

The Python blocks are run elsewhere (docs/ip.md's drivers by tests/ip/test_driver_examples.py).
"""

import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path
from types import SimpleNamespace

import pytest

from cornerpipe import demo
from support import SOURCE

PROJECT = SOURCE.parent
DOCUMENTS = [PROJECT / "README.md", *sorted((PROJECT / "docs").glob("*.md"))]
#: The blocks whose commands run: shell blocks, and blocks of no language (whose ``$ `` lines
#: are commands, as a console's).
SHELL = ("sh", "console", "bash", "")

#: The documents' commands that are not run here, and why.
NOT_RUN = {
    "pip install cornerpipe": "installs from PyPI; tests/test_install.py builds the wheel and "
                              "installs it in a fresh venv",
    "pip install 'cornerpipe[all]'": "installs every extra from PyPI",
    "make demo": "creates .venv and installs every extra into it (minutes); the demo's figures "
                 "are checked below, without the Verilator build",
    "make test": "the whole suite (about ten minutes on two cores)",
    "cornerpipe board build --board icebreaker": "place and route of a board design (minutes)",
    "cornerpipe board build --board ulx3s-85f --preset opencv --max-width 640 -o build/ulx3s":
        "place and route of a board design (minutes)",
    "cornerpipe board program --board icebreaker": "needs a board on USB",
    "cornerpipe board run --port /dev/ttyUSB1 --check picture.png --json corners.json "
    "--overlay o.png": "needs a board on USB",
    "cornerpipe board simulate --board icebreaker --max-width 64 --listen 127.0.0.1:5555":
        "a server that runs until stopped, after a Verilator build of the board design; "
        "tests/boards/test_simulated_board.py runs it with the next command",
    "cornerpipe board run --port socket://127.0.0.1:5555 --check picture.png":
        "needs the simulated board of the command before",
    "fusesoc --cores-root ip/ run --target sim --tool verilator cornerpipe:ip:cornerpipe_fast_ip":
        "builds and runs the IP core's Verilog bench (a minute, most of it the C++ compiler); "
        "tests/ip/test_ip_files.py lints the bench with Verilator's timing instead",
    "make formal": "every formal check (many minutes)",
    ".venv/bin/python -m cornerpipe.formal axi_lite streams_processor_lanes1":
        "solver runs of minutes, in the .venv make creates; tests/formal runs them",
    ".venv/bin/pytest -m formal tests/formal": "the formal checks and their mutants (minutes)",
}


def commands(document):
    """The shell commands of ``document``'s shell blocks, in order: a console block's (or a
    block of no language's) lines after ``$ ``, a sh or bash block's lines without their
    comments."""
    found, language = [], None      # None: outside a block
    for line in document.read_text().splitlines():
        if line.startswith("```"):
            language = line[3:].strip() if language is None else None
        elif language in ("console", ""):
            if line.startswith("$ "):
                found.append(line[2:].strip())
        elif language in SHELL and line.strip():
            found.append(re.sub(r"\s+#\s.*$", "", line).strip())
    return found


def runnable(document):
    return [command for command in commands(document) if command not in NOT_RUN]


def test_every_command_not_run_is_in_the_documents():
    """NOT_RUN follows the documents: a command that left them leaves it."""
    everywhere = {command for document in DOCUMENTS for command in commands(document)}
    assert not set(NOT_RUN) - everywhere


def _marks(document):
    """The simulator markers of the tests that run ``document``'s commands."""
    text = " ".join(runnable(document))
    marks = [pytest.mark.verilator] if "simulate" in text or "fusesoc" in text else []
    return marks + ([pytest.mark.amaranth_sim] if "--simulator amaranth" in text else [])


@pytest.mark.parametrize("document", [
    pytest.param(document, id=document.name, marks=_marks(document))
    for document in DOCUMENTS if runnable(document)])
def test_the_commands_run_as_written(document, tmp_path):
    """One shell runs the document's commands in order, in an empty folder: a command may use
    the files an earlier one made, and what it exports."""
    script = "\n".join(["set -eo pipefail", "trap 'echo \"failed: $BASH_COMMAND\" >&2' ERR",
                        *runnable(document)])
    environment = {**os.environ,
                   "PATH": os.pathsep.join([str(Path(sys.executable).parent),
                                            os.environ.get("PATH", "")]),
                   "PYTHONPATH": str(SOURCE)}
    done = subprocess.run(["bash", "-c", script], cwd=tmp_path, env=environment,
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-3000:]


def test_the_benchmarks_the_documents_call_run():
    """A benchmark called with options is called through python, or is executable itself."""
    for document in DOCUMENTS:
        for caller, name in re.findall(r"(\S*)\s*\bbenchmarks/(\w+\.py) --",
                                       document.read_text()):
            script = PROJECT / "benchmarks" / name
            assert script.exists(), (document.name, name)
            if not caller.endswith("python"):
                assert os.access(script, os.X_OK) and script.read_text().startswith("#!"), \
                    f"{document.name} runs benchmarks/{name}, which is not executable"


def test_a_licence_file_says_the_licence_of_pyproject():
    licence = tomllib.loads((PROJECT / "pyproject.toml").read_text())["project"]["license"]
    assert licence == "MIT"
    assert (PROJECT / "LICENSE").read_text().startswith("MIT License\n")


def test_the_documents_name_no_machine_paths():
    for document in DOCUMENTS:
        found = re.findall(r"(?<![\w.~])/(?:root|home|work|tmp|Users)/\S*", document.read_text())
        assert not found, (document.name, found)


def test_the_runtime_input_rule_is_stated_once():
    """docs/spec.md states when a frame takes its threshold and size; the other documents link
    there instead of saying it in words of their own."""
    spec = (PROJECT / "docs" / "spec.md").read_text()
    assert "### Runtime inputs" in spec
    assert ("A frame takes `threshold`, `width` and `height` as they were in the cycle before "
            "its SOF beat\nis accepted") in spec
    for name in ("architecture.md", "ip.md"):
        text = (PROJECT / "docs" / name).read_text()
        assert "(spec.md#runtime-inputs)" in text, name
        assert not re.search(r"(read|sampled|taken) in the cycle an SOF is accepted", text), name


def test_the_demo_names_the_backend_of_every_figure(monkeypatch, tmp_path, capsys):
    """The demo's corner counts and times say which backend made them (the golden model is
    numpy's reference, the CPU backend numba's), and the CPU backend is timed after its first
    call, whose time is given apart. The simulation is stood in for by the golden model's own
    maps, so that no Verilator build runs."""
    calls = []

    def corner_maps(pixels, params, backend):
        calls.append(backend)
        return real_corner_maps(pixels, params, backend=backend)

    def simulate(pixels, params, **options):
        maps = real_corner_maps(pixels, params, backend="reference")
        return SimpleNamespace(maps=maps, corners=maps.corners(), cycles=264730)

    real_corner_maps = demo.corner_maps
    monkeypatch.setattr(demo, "corner_maps", corner_maps)
    monkeypatch.setattr(demo, "simulate", simulate)
    monkeypatch.chdir(tmp_path)
    assert demo.main() == 0
    out = capsys.readouterr().out
    assert calls == ["reference", "cpu", "cpu"]
    rows = dict(re.findall(r"^  (\S.*?\S)  +(\S.*)$", out, re.M))
    for label in ("corners (golden model, numpy)", "corners (CPU backend, numba)",
                  "corners (processor, Verilator)"):
        assert rows[label] == "678", label
    assert re.fullmatch(r"[\d.]+ ms \(after its first call, which loaded or compiled the "
                        r"kernel in [\d.]+ s\)", rows["CPU backend time"])
    readme = (PROJECT / "README.md").read_text()
    for label in rows:
        if label.startswith("corners ("):
            assert label in readme, label
