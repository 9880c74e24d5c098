"""The command line's own rules (hmmr_bullet/cli/parser.py and the console script): a flag that
takes one value given twice is an error line, not the last value kept; negative numbers in
any notation are values; and what a command line can point at (a loop of links, a closed
stdout) is one line or nothing, never a traceback."""

import os
import subprocess
import sys

import pytest

from hmmr_bullet.cli import main
from hmmr_bullet.cli.parser import build_parser


@pytest.mark.parametrize("argv, flag", [
    (["reproduce", "v_shape", "--seed", "1", "--seed", "2"], "--seed"),
    (["reproduce", "v_shape", "--out", "a", "--out=b"], "--out"),
    (["reproduce", "--model", "m.npz", "--start", "0", "0", "--start", "1", "1"], "--start"),  # one start there
    (["sim", "v_shape", "--robot", "panda", "--robot", "iiwa"], "--robot"),
    (["reproduce", "v_shape", "--see", "1", "--seed", "2"], "--seed"),  # argparse's abbreviations are the flag
    (["reproduce", "v_shape", "--out=a", "--ou=b"], "--out"),
])
def test_a_flag_given_twice_is_one_line_not_the_last_one_kept(capsys, monkeypatch, tmp_path, argv, flag):
    monkeypatch.chdir(tmp_path)  # what a run kept going would write
    with pytest.raises(SystemExit) as e:  # argparse's own errors
        main(argv)
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"error: {flag} given twice: give it once" in err


def test_repeatable_flags_and_switches_repeat():
    args = build_parser().parse_args(["sim", "--model", "m.npz", "--start", "0", "0", "--start", "1", "1",
                                      "--method", "hmmr", "--method", "gmm", "--kinematic", "--kinematic"])
    assert args.start == [[0.0, 0.0], [1.0, 1.0]] and args.method == ["hmmr", "gmm"] and args.kinematic


def test_negative_numbers_in_every_notation_are_values():
    """argparse reads only -1 and -1.5 as numbers: "-1e-3" and "-1." were "unrecognized arguments"."""
    args = build_parser().parse_args(["sim", "--model", "m.npz", "--start", "0", "-1e-3", "--start", "-1.", "-.5",
                                      "--workspace-centre", "0.5", "-2E-1", "0.3"])
    assert args.start == [[0.0, -0.001], [-1.0, -0.5]] and args.workspace_centre == [0.5, -0.2, 0.3]


def test_an_output_folder_in_a_loop_of_links_is_one_line(tmp_path, capsys):
    os.symlink(tmp_path / "b", tmp_path / "a")
    os.symlink(tmp_path / "a", tmp_path / "b")
    assert main(["reproduce", "v_shape", "--method", "gmm", "--out", str(tmp_path / "a")]) == 2
    err = capsys.readouterr().err
    assert err == f"hmmr-bullet: error: {tmp_path / 'a'}: a loop of symbolic links; give another --out\n"


def test_the_console_script_with_stdout_closed_ends_quietly(tmp_path):
    """Started with stdout closed (`hmmr-bullet list >&-`), the command ran and then failed in
    its last flush with an AttributeError."""
    done = subprocess.run(f"{sys.executable} -m hmmr_bullet list >&-", shell=True, capture_output=True, text=True,
                          timeout=120, cwd=tmp_path)
    assert (done.returncode, done.stderr) == (0, "")


@pytest.mark.parametrize("argv", [["-v", "list"], ["list", "-v"], ["list", "--verbose"]])
def test_verbose_shows_the_libraries_log_lines_before_or_after_the_command(monkeypatch, caplog, argv):
    """`hmmr-bullet list -v` was "unrecognized arguments: -v": the flag went only before the command."""
    import logging

    from hmmr_bullet.cli import info

    def chatty(args):
        logging.getLogger("hmmlearn").info("a library's line")
        return 0

    monkeypatch.setattr(info, "cmd_list", chatty)
    try:
        assert main(["list"]) == 0
        assert "a library's line" not in caplog.text  # kept off the terminal without -v
        assert main(argv) == 0
        assert "a library's line" in caplog.text
    finally:
        for name in ("hmmlearn", "py.warnings"):
            logging.getLogger(name).setLevel(logging.ERROR)


def test_the_flags_defaults_and_ranges_are_those_of_the_things_they_set(capsys):
    """A flag states no default or bound of its own: the table's are TableConfig's, the box's the
    [robot] keys', the export rate the writers' own default."""
    import inspect

    from hmmr_bullet.experiments.table_config import TableConfig
    from hmmr_bullet.limits import EXPORT_RATE_HZ
    from hmmr_bullet.output.runs import write_sim_set
    from hmmr_bullet.robot.teach import guided_recording
    from hmmr_bullet.scenario.config import table_defaults

    table, parse = TableConfig(), build_parser().parse_args
    args = parse(["table"])
    assert (args.seeds, args.grid, args.sim) == (len(table.seeds), table.grid, table.sim)
    assert parse(["teach", "--out", "x"]).rate == parse(["sim", "v_shape"]).rate == EXPORT_RATE_HZ
    assert inspect.signature(write_sim_set).parameters["rate"].default == EXPORT_RATE_HZ
    assert inspect.signature(guided_recording).parameters["rate"].default == EXPORT_RATE_HZ
    help_text = build_parser()._subparsers._group_actions[0].choices["sim"].format_help()
    robot = table_defaults("robot")
    assert f"else {robot['time_scale']:g};" in help_text and f"(default {robot['plane']})" in " ".join(help_text.split())
    for argv, message in ((["sim", "v_shape", "--workspace-size", "1", "1", "20"], "expected a number in (0, 10]"),
                          (["sim", "v_shape", "--scale", "0"], "expected a number in [1e-06, 10]"),
                          (["table", "--sweep-seeds", "0"], "expected an integer in [1, 10000]")):
        with pytest.raises(SystemExit):
            parse(argv)
        assert message in capsys.readouterr().err


@pytest.mark.parametrize("argv, message", [
    (["reproduce", "v_shape", "--seed", "1_0"], "--seed: expected an integer in [0, 4294967295], got '1_0'"),
    (["reproduce", "--model", "m.npz", "--start", "1_0", "0"], "--start: expected a number in [-1e+06, 1e+06], got '1_0'"),
    (["sim", "v_shape", "--push", "1_0,0,0,0,1"], "--push: expected AT,FX,FY,FZ,DURATION"),
    (["fit", "--demos", "", "--out", "m.npz"], "--demos: expected a path, got ''"),
    (["sim", "--model", "", "--start", "0", "0"], "--model: expected a path, got ''"),
    (["teach", "--out", "t", "--guide", ""], "--guide: expected a path, got ''"),
    # a one-step reproduction shows no type: the floor of a scenario's n_steps
    (["reproduce", "--model", "m.npz", "--start", "0", "0", "--steps", "1"], "--steps: expected an integer in [2, 5000]"),
])
def test_what_python_reads_but_a_person_would_not_mean_is_refused(capsys, argv, message):
    """``int("1_0")`` is 10 and ``Path("")`` the current folder: neither is what was typed."""
    with pytest.raises(SystemExit) as e:
        build_parser().parse_args(argv)
    assert e.value.code == 2 and message in capsys.readouterr().err


def test_a_path_flag_reads_a_leading_tilde_as_the_home_folder(monkeypatch, tmp_path):
    """The shell expands ``--out ~/r`` but leaves ``--out=~/r`` as written; both are the same folder."""
    monkeypatch.setenv("HOME", str(tmp_path))
    parse = build_parser().parse_args
    assert parse(["reproduce", "v_shape", "--out=~/r"]).out == str(tmp_path / "r")
    args = parse(["fit", "--demos=~/d", "--out=~/m.npz"])
    assert (args.demos, args.out) == (str(tmp_path / "d"), str(tmp_path / "m.npz"))
    assert parse(["reproduce", "v_shape", "--out=a~/r"]).out == "a~/r"  # only a leading one
