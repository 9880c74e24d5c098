"""The scripts in examples/ run as a user would run them (so they never rot): as ``__main__``,
from their own folder on ``sys.path``, with their command-line arguments, in a scratch folder.
They run in the test's process, which has paid the imports already; the CLI tests start fresh
interpreters."""

import runpy
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


@pytest.mark.parametrize("script, args, expect", [
    ("python_api.py", [], "types followed from x = 1.6 / 2.0 / 2.4: left"),
    ("compare_methods.py", ["s_shape", "2"], "s_shape, 2 seeds"),
    ("decision_map.py", ["map.png"], "wrote map.png"),
    ("fit_your_demos.py", ["demo_out"], "JointTrajectory for panda_joint1"),
    ("your_data_check.py", ["check_out"], "paths bounded; type followed"),  # "all N paths bounded" only
    ("control_loop.py", [], "start [2.3, 1.0]: followed right"),
])
def test_example_runs(tmp_path, monkeypatch, capsys, caplog, script, args, expect):
    import logging

    # as in a user's interpreter (the suite's conftest quiets hmmlearn): the examples' own fits
    # must not let its log lines through (core/em.py: the quiet convergence monitor). setLevel,
    # through caplog, also clears the logger's cache of what it let through before
    caplog.set_level(logging.WARNING, logger="hmmlearn")
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(EXAMPLES))
    monkeypatch.setattr(sys, "argv", [str(EXAMPLES / script), *args])
    try:
        runpy.run_path(str(EXAMPLES / script), run_name="__main__")
    except SystemExit as e:  # an example that exits says how: only 0 is a success
        assert e.code in (None, 0), e.code
    shown = capsys.readouterr()
    assert expect in shown.out
    # our lines only: no library's warnings, and no log record a terminal would show (pytest
    # takes the records from the root logger, so they never reach this stderr)
    assert shown.err == ""
    assert not [r.getMessage() for r in caplog.records if r.levelno >= logging.WARNING]


def test_every_example_is_tested():
    tested = {"python_api.py", "compare_methods.py", "decision_map.py", "fit_your_demos.py", "your_data_check.py",
              "control_loop.py"}
    assert {p.name for p in EXAMPLES.glob("*.py")} == tested


def test_the_readme_s_first_python_example_reproduces_the_type_each_start_should_give():
    """The README's first snippet, run as written: from x = 1.5 the V's left arm, from 2.5 its
    right, each ending near its goal (fitted on positions alone, 1.5 ended 14 units away)."""
    import re

    import numpy as np

    text = (EXAMPLES.parent / "README.md").read_text()
    section = text[text.index("## From Python"):]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    scope: dict = {}
    exec(compile(code, "README.md", "exec"), scope)
    roll, sc = scope["roll"], scope["sc"]
    goals = np.array([sc.expected(k)[-1] for k in range(len(sc.types))])  # left, right
    ends = roll.x[:, -1]
    assert np.linalg.norm(ends - goals, axis=1).max() < 1.0, ends


def test_every_command_in_the_readme_parses():
    """Each ``hmmr-bullet`` command the README shows (in its shell blocks and inline) is one the
    parser takes as written: a renamed or removed flag fails here, not for a reader."""
    import contextlib
    import io
    import re
    import shlex

    from hmmr_bullet.cli.parser import build_parser

    text = (EXAMPLES.parent / "README.md").read_text()
    commands, fence = [], None  # fence: the language of the code block a line is in
    for line in text.replace("\\\n", " ").splitlines():  # a command continued on the next line is one
        if line.startswith("```"):
            fence = line[3:].strip() if fence is None else None
        elif fence in ("sh", "bash", ""):
            m = re.match(r"\s*(?:\.venv/bin/)?hmmr-bullet (.*)", line)
            commands += [m.group(1).split(" #")[0]] if m else []
    in_shell = len(commands)
    commands += re.findall(r"`(?:\.venv/bin/)?hmmr-bullet ([^`]+)`", text)
    assert in_shell >= 15 and len(commands) >= 20, commands  # the reader is not blind
    parser = build_parser()
    for command in commands:
        argv = shlex.split(command)
        if {"-h", "--help"} & set(argv):
            continue  # prints the help and exits 0: nothing to parse
        err = io.StringIO()
        with contextlib.redirect_stderr(err):
            try:
                parser.parse_args(argv)
            except SystemExit:
                pytest.fail(f"README: hmmr-bullet {command}: {err.getvalue().strip().splitlines()[-1]}")
