"""The ``cornerpipe board`` commands' one-line errors (exit 2, the option as typed)."""

import pytest

from support import ERROR, only_error, run


@pytest.mark.parametrize("argv, message", [
    (["build", "--board", "nexys"], "argument --board: invalid choice: 'nexys' (choose from "
                                    "'icebreaker', 'ulx3s-85f', 'tangnano9k')"),
    (["simulate", "--board", "icebreaker", "--listen", "5555"],
     "argument --listen: expected HOST:PORT such as 127.0.0.1:5555, not '5555'"),
    (["build", "--board", "icebreaker", "--max-width", "3"],
     "--max-width must be an integer of at least 7, not 3"),
    (["build", "--board", "icebreaker", "--preset", "harris"],
     "--preset must be one of kraft2008, opencv, not 'harris'"),
    (["run", "--port", "/dev/cornerpipe-no-such-port"],
     "--port /dev/cornerpipe-no-such-port: cannot open /dev/cornerpipe-no-such-port: "),
    (["run", "--port", "socket://127.0.0.1:1", "-t", "300"],
     "-t must be an integer in 0..255, not 300"),
])
def test_bad_board_arguments_give_one_line(capsys, argv, message):
    status, _, lines = run(capsys, "board", *argv)
    assert status == 2
    assert len(lines) == 1 and lines[0].startswith(ERROR + message), lines


def test_program_without_a_bitstream_says_what_to_run(capsys, tmp_path):
    status, _, err = run(capsys, "board", "program", "--board", "ulx3s-85f", "-o", tmp_path)
    assert status == 2
    assert err == [
        f"{ERROR}no bitstream at {tmp_path}/top.bit: run cornerpipe board build --board "
        f"ulx3s-85f -o {tmp_path} first"]


def test_program_prints_the_command_when_no_programmer_is_installed(capsys, tmp_path,
                                                                     monkeypatch):
    """The board is not programmed: the command to run, and exit 2 (a tool to install)."""
    (tmp_path / "top.bin").write_bytes(b"\0")
    monkeypatch.setenv("PATH", str(tmp_path))
    status, out, err = run(capsys, "board", "program", "--board", "icebreaker", "-o", tmp_path)
    assert status == 2
    assert out.splitlines() == [
        "iceprog is not installed; to program the iCEBreaker (iCE40 UP5K, SG48), run:",
        f"iceprog {tmp_path}/top.bin"]
    assert only_error(err) == "iceprog is not installed: the icebreaker was not programmed"


@pytest.mark.parametrize("programmer, status, message", [
    ("exit 0", 0, None),
    ("exit 3", 1, "iceprog failed (exit 3): the icebreaker was not programmed"),
    ("kill -9 $$", 1, "iceprog failed (killed by signal 9): the icebreaker was not programmed"),
])
def test_program_exits_non_zero_when_the_programmer_fails(programmer, status, message, capsys,
                                                          tmp_path, monkeypatch):
    (tmp_path / "top.bin").write_bytes(b"\0")
    tools = tmp_path / "bin"
    tools.mkdir()
    (tools / "iceprog").write_text(f"#!/bin/sh\n{programmer}\n")
    (tools / "iceprog").chmod(0o755)
    monkeypatch.setenv("PATH", f"{tools}:/usr/bin:/bin")
    code, _, err = run(capsys, "board", "program", "--board", "icebreaker", "-o", tmp_path)
    assert code == status
    assert (message is None and err == []) or only_error(err) == message


def test_the_simulated_board_is_the_boards_build_by_default(capsys, monkeypatch):
    """``board simulate`` and ``board build`` make the same processor without --max-width:
    the board's (the simulator and the build stopped where they would start)."""
    import cornerpipe.boards.build
    import cornerpipe.boards.simulate
    from cornerpipe.boards.tops import BOARDS
    made = {}

    class Made(Exception):
        pass

    def stop(action):
        def record(board, config, *args, **kwargs):
            made[action] = config
            raise Made
        return record
    monkeypatch.setattr(cornerpipe.boards.build, "build_bitstream", stop("build"))
    monkeypatch.setattr(cornerpipe.boards.simulate, "start_simulation", stop("simulate"))
    for action in ("build", "simulate"):
        with pytest.raises(Made):
            run(capsys, "board", action, "--board", "icebreaker")
    assert made["build"] == made["simulate"]
    assert made["simulate"].max_width == BOARDS["icebreaker"].max_width == 320
