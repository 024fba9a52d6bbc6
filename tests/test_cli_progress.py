"""Progress on stderr: one line rewritten in place and erased on a terminal, whole lines in a pipe.

A terminal is a ``StringIO`` that says it is one; :func:`screen` plays what was written to it the
way a terminal does (carriage return, erase-line), so a test reads what a user would see last.
"""

import io
import re
import sys

import pytest

import telemanip.loop.progress as progress_module
from telemanip.cli import main
from telemanip.cli.output import progress_printer

PROGRESS = re.compile(r"t = +\d+\.\d\d / \d+\.\d\d s simulated \( *\d+ %\)")


class FakeTerminal(io.StringIO):
    """A stream that says it is a terminal; what was written to it is its value."""

    def isatty(self) -> bool:
        return True


def screen(text: str) -> list[str]:
    """The rows a terminal shows after ``text``: ``\\r`` to column 0, ``ESC [2K`` blanks the row."""
    rows, column, i = [""], 0, 0
    while i < len(text):
        if text.startswith("\x1b[2K", i):
            rows[-1], i = "", i + 4  # erase the whole row; the cursor stays where it is
            continue
        char = text[i]
        if char == "\r":
            column = 0
        elif char == "\n":
            rows, column = [*rows, ""], 0
        else:
            row = rows[-1].ljust(column)
            rows[-1], column = row[:column] + char + row[column + 1 :], column + 1
        i += 1
    rows = [row.rstrip() for row in rows]
    while rows and not rows[-1]:
        rows.pop()
    return rows


def test_screen_plays_carriage_return_and_erase_line_as_a_terminal_does():
    assert screen("abc\rX") == ["Xbc"]
    assert screen("abc\x1b[2K") == []
    assert screen("one\ntwo\r\x1b[2Kthree\n") == ["one", "three"]


def test_on_a_terminal_progress_is_one_line_rewritten_in_place_and_erased_when_done():
    terminal = FakeTerminal()
    printer = progress_printer(False, terminal)
    printer("t =   0.10 / 1.00 s simulated ( 10 %)")
    printer("t =   0.50 / 1.00 s simulated ( 50 %)")
    assert "\n" not in terminal.getvalue()  # never a new row
    assert screen(terminal.getvalue()) == ["t =   0.50 / 1.00 s simulated ( 50 %)"]
    printer.done()
    assert terminal.getvalue().endswith("\r\x1b[2K") and screen(terminal.getvalue()) == []
    written = terminal.getvalue()
    printer.done()  # nothing shown: nothing to erase
    assert terminal.getvalue() == written
    printer("x" * 500)  # cut to the width (80 columns here), or a wrapped row would survive the erase
    assert screen(terminal.getvalue()) == ["x" * 79]


def test_in_a_pipe_progress_stays_whole_lines_and_done_writes_nothing():
    pipe = io.StringIO()
    printer = progress_printer(False, pipe)
    printer("first")
    printer("second")
    printer.done()
    assert pipe.getvalue() == "first\nsecond\n"


def test_quiet_prints_nothing_and_gives_the_studies_no_callable():
    terminal = FakeTerminal()
    with progress_printer(True, terminal) as say:
        assert say is None
    printer = progress_printer(True, terminal)
    printer("never")
    printer.done()
    assert terminal.getvalue() == ""


def test_an_error_inside_the_block_erases_the_line_before_its_message():
    terminal = FakeTerminal()
    with pytest.raises(RuntimeError), progress_printer(False, terminal) as say:
        say("t =   0.10 / 1.00 s simulated ( 10 %)")
        raise RuntimeError("stop")
    terminal.write("telemanip: error: stop\n")
    assert screen(terminal.getvalue()) == ["telemanip: error: stop"]


@pytest.fixture
def every_chance(monkeypatch):
    """A progress line at every chance, not every 2 s of wall time."""
    monkeypatch.setattr(progress_module, "PROGRESS_EVERY_S", 0.0)


def test_run_on_a_terminal_leaves_its_table_alone_on_the_screen(every_chance, monkeypatch, capsys):
    """``run --json -`` puts its table on stderr too: the screen shows the table's rows and no progress row."""
    terminal = FakeTerminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    assert main(["run", "--duration", "0.3", "--json", "-"]) == 0
    assert PROGRESS.search(terminal.getvalue())  # progress was shown while it ran
    rows = screen(terminal.getvalue())
    assert rows[0].startswith("controller afsmc_ctc, scenario circle") and rows[-1].endswith("x real time")
    assert not any(PROGRESS.search(row) for row in rows)
    assert capsys.readouterr().out.lstrip().startswith("{")  # the JSON on stdout


def test_run_replay_and_sweep_on_a_terminal_end_with_no_progress_line_on_stderr(
    every_chance, monkeypatch, tmp_path, capsys
):
    log = tmp_path / "run.mcap"
    sweep = ["sweep", "--laws", "pd_ctc", "--uncertainty", "0", "--robots", "1", "--seeds", "1"]
    sweep += ["--duration", "0.1", "--workers", "1", "--out", str(tmp_path / "sweep")]
    for argv, result in (
        (["run", "--duration", "0.3", "--log", str(log)], "tip error"),
        (["replay", str(log)], "largest joint difference"),
        (sweep, "1 trials run"),
    ):
        terminal = FakeTerminal()
        monkeypatch.setattr(sys, "stderr", terminal)
        assert main(argv) == 0, argv
        assert terminal.getvalue() and "\n" not in terminal.getvalue(), argv  # shown, on one row
        assert screen(terminal.getvalue()) == [], argv
        assert result in capsys.readouterr().out


def test_run_replay_and_sweep_in_a_pipe_write_whole_progress_lines(every_chance, tmp_path, capsys):
    """Off a terminal (a pipe, CI, a log file) every progress line stays, a line each, no control characters."""
    log = tmp_path / "run.mcap"
    sweep = ["sweep", "--laws", "pd_ctc", "--uncertainty", "0", "--robots", "1", "--seeds", "1"]
    sweep += ["--duration", "0.1", "--workers", "1", "--out", str(tmp_path / "sweep")]
    for argv, line in (
        (["run", "--duration", "0.3", "--log", str(log)], PROGRESS),
        (["replay", str(log)], re.compile(rf"replay: reading|{PROGRESS.pattern}")),
        (sweep, re.compile(r"\[[#-]{30}\] +\d+/1 trials")),
    ):
        assert main(argv) == 0, argv
        err = capsys.readouterr().err
        assert err.endswith("\n") and "\r" not in err and "\x1b" not in err, argv
        assert all(line.search(row) for row in err.splitlines()), (argv, err)


def test_on_a_real_pseudo_terminal_nobody_sized_the_line_is_cut_to_80_columns_not_to_nothing():
    """``script`` and CI runners give a pty of 0 columns: the line must still show (79 characters of it)."""
    import os

    controller, terminal_fd = os.openpty()
    try:
        with open(terminal_fd, "w", closefd=False) as terminal:
            assert terminal.isatty() and os.get_terminal_size(terminal_fd).columns == 0
            printer = progress_printer(False, terminal)
            printer("t =   0.10 / 1.00 s simulated ( 10 %)" + "x" * 100)
            printer.done()
        shown = os.read(controller, 4096).decode()
    finally:
        os.close(terminal_fd)
        os.close(controller)
    assert screen(shown.removesuffix("\r\x1b[2K")) == [("t =   0.10 / 1.00 s simulated ( 10 %)" + "x" * 100)[:79]]
    assert screen(shown) == []
