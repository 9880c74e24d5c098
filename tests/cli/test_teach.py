"""``teach`` end to end: guided recordings of two types of V arm (headless), `fit` on their bags,
and `reproduce --model` from near each type's start produces that type; bad input is one line
and exit 2 with nothing written; the GUI mode without a display is one line."""

from __future__ import annotations

import csv
import re
from pathlib import Path

import numpy as np
import pytest

from hmmr_bullet.cli import main

END = (0.5, 0.0, 0.22)  # m: the V's bottom, in the Panda's box
TOPS = {"left": -0.15, "right": 0.15}  # y of each arm's top (z 0.45)


def v_guides(root):
    """Two guides per type (left, right arm of a V; the second 15 mm higher) as type folders:
    still for 0.1 s, 1 s down, then 0.3 s at rest at the bottom, as a demonstrator pauses there.
    (With 0.1 s of rest the fit of four recordings ended 0.6-10 mm from the bottom, by the
    joint configuration the recordings started from: too short a rest makes no resting state.)"""
    t = np.linspace(0.0, 1.4, 29)
    s = np.clip((t - 0.1) / 1.0, 0, 1)
    s = s * s * (3 - 2 * s)
    for kind, y in TOPS.items():
        for i, dz in enumerate((0.0, 0.015)):
            a = np.array([0.5, y, 0.45 + dz])
            x = a + s[:, None] * (np.array(END) - a)
            f = root / kind / f"g{i}.csv"
            f.parent.mkdir(parents=True, exist_ok=True)
            f.write_text("t,x,y,z\n" + "".join(f"{tk},{p[0]},{p[1]},{p[2]}\n" for tk, p in zip(t, x)))
    return root


def test_teach_fit_reproduce_gives_each_type_from_its_start(tmp_path, capsys):
    guides, demos, model = v_guides(tmp_path / "guides"), tmp_path / "demos", tmp_path / "m.npz"
    assert main(["teach", "--robot", "panda", "--out", str(demos), "--guide", str(guides)]) == 0
    out = capsys.readouterr().out
    errors = [float(m) for m in re.findall(r"within (\d+\.\d) mm of the guide", out)]
    assert len(errors) == 4 and max(errors) < 5.0 and "strays" not in out
    assert sorted(str(p.relative_to(demos)) for p in demos.glob("*/rec*")) == [
        "left/rec1", "left/rec2", "right/rec1", "right/rec2"]
    assert main(["fit", "--demos", str(demos), "--topic", "/joint_states", "--robot", "panda",
                 "--out", str(model)]) == 0
    assert "4 demonstrations, 2 types (left, right)" in capsys.readouterr().out
    for kind, y in TOPS.items():
        run = tmp_path / f"run_{kind}"
        start = ["0.5", str(y * 0.93), "0.455"]  # near the type's start, between its two recordings
        assert main(["reproduce", "--model", str(model), "--start", *start, "--method", "hmmr",
                     "--out", str(run)]) == 0
        row = next(line for line in capsys.readouterr().out.splitlines() if line.startswith("hmmr "))
        assert row.split()[1] == kind
        with open(run / "trajectory.csv") as fh:
            path = np.array([[float(r["x"]), float(r["y"]), float(r["z"])] for r in csv.DictReader(fh)])
        # down that arm of the V: halfway, on its side; at the end, at the V's bottom
        assert np.sign(path[len(path) // 2, 1]) == np.sign(y)
        assert np.linalg.norm(path[-1] - END) < 0.01


def test_teach_a_guide_file_into_a_named_type_folder(tmp_path, capsys, monkeypatch):
    from hmmr_bullet.robot import teach

    solved = []  # each guide's IK once: checked before anything is written, recorded from that answer
    monkeypatch.setattr(teach, "check_reach", lambda arm, guide, solve=teach.check_reach: solved.append(guide.source)
                        or solve(arm, guide))
    guides = v_guides(tmp_path / "guides")
    out = tmp_path / "demos"
    assert main(["teach", "--out", str(out), "--guide", str(guides / "left" / "g0.csv"),
                 "--guide", str(guides / "left" / "g1.csv"), "--type", "down", "--rate", "50"]) == 0
    assert [Path(s).name for s in solved] == ["g0.csv", "g1.csv"]
    assert sorted(p.name for p in (out / "down").iterdir()) == ["rec1", "rec2"]
    assert "71 samples at 50 Hz" in capsys.readouterr().out
    # a second run adds to the folder; a recording does not depend on the guides taught before it
    assert main(["teach", "--out", str(out), "--guide", str(guides / "left" / "g1.csv"), "--type", "down",
                 "--rate", "50"]) == 0
    assert (out / "down" / "rec3" / "ee_path.csv").read_bytes() == (out / "down" / "rec2" / "ee_path.csv").read_bytes()


def test_a_guide_too_fast_to_follow_is_noted(tmp_path, capsys):
    """0.28 m in 0.25 s (over 1 m/s): the hand's spring lags more than it keeps to, and says so."""
    t = np.linspace(0.0, 0.25, 26)
    s = t / 0.25
    a, b = np.array([0.5, -0.15, 0.45]), np.array(END)
    x = a + s[:, None] * (b - a)
    (tmp_path / "fast.csv").write_text("t,x,y,z\n" + "".join(f"{tk},{p[0]},{p[1]},{p[2]}\n" for tk, p in zip(t, x)))
    assert main(["teach", "--robot", "panda", "--out", str(tmp_path / "demos"), "--guide", str(tmp_path / "fast.csv")]) == 0
    out = capsys.readouterr().out
    strayed = re.search(r"note: .*rec1 strays up to (\d+\.\d) mm from its guide \(the hand's spring keeps within "
                        r"5 mm up to about 0\.5 m/s\): slow the guide down", out)
    assert strayed and float(strayed.group(1)) > 5.0, out


@pytest.mark.parametrize("rows, match", [
    ("t,x,y\n0,1,2\n1,1,2\n", "exactly t,x,y,z"),
    ("t,x,y,z\n0,0.5,0,0.3\n0,0.5,0.1,0.3\n", "not after"),
    ("t,x,y,z\n0,0.5,0,0.3\n1,2.5,0,0.3\n", "out of the .* reach"),
    ("t,x,y,z\n0,0.5,0,0.35\n20000,0.5,0.1,0.35\n", "more than .* physics steps"),  # refused before the good one runs
])
def test_a_bad_guide_is_one_line_exit_2_and_nothing_written(tmp_path, capsys, rows, match):
    good = v_guides(tmp_path / "guides") / "left" / "g0.csv"
    bad = tmp_path / "bad.csv"
    bad.write_text(rows)
    out = tmp_path / "demos"
    assert main(["teach", "--out", str(out), "--guide", str(good), "--guide", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(bad) in err and re.search(match, err)
    assert not out.exists()


def test_the_window_without_a_display_is_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["teach", "--out", str(tmp_path / "demos"), "--types", "a,b"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "DISPLAY is not set" in err and "--guide" in err
    assert not (tmp_path / "demos").exists()


def test_flags_that_do_not_go_together(tmp_path, capsys):
    guides = v_guides(tmp_path / "guides")
    assert main(["teach", "--out", str(tmp_path / "d"), "--guide", str(guides), "--type", "x"]) == 2
    assert "--type goes with a guide file" in capsys.readouterr().err
    assert main(["teach", "--out", str(tmp_path / "d"), "--guide", str(guides), "--types", "a,b"]) == 2
    assert "--types" in capsys.readouterr().err
