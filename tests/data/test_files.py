"""Your own demonstrations: CSV/NPY/NPZ files -> Demonstrations, validation, and the CLI."""

import contextlib
import csv
import io
import json
import re
import warnings

import numpy as np
import pytest

from hmmr_bullet import DataError, TrajectoryModel, load_demonstrations, savgol_velocity
from hmmr_bullet.cli import main
from hmmr_bullet import METHODS

N = 51  # samples per demonstration, nominal step 0.02 s over 1 s
JITTER = 0.3  # time stamps moved by up to 30 % of the nominal step: non-uniform
ORDER = ("wave", "arc", "wave", "arc")  # files 1..4; first appearance: wave before arc


def position(kind: str, t: np.ndarray) -> np.ndarray:
    """The true curves, (T, 2): a sine wave y = -1 + 0.5 sin(2 pi t) and a half circle."""
    if kind == "wave":
        return np.column_stack([t, -1 + 0.5 * np.sin(2 * np.pi * t)])
    return np.column_stack([np.cos(np.pi * t), np.sin(np.pi * t)])


def velocity(kind: str, t: np.ndarray) -> np.ndarray:
    """The analytic derivative of :func:`position`, (T, 2)."""
    if kind == "wave":
        return np.column_stack([np.ones_like(t), np.pi * np.cos(2 * np.pi * t)])
    return np.column_stack([-np.pi * np.sin(np.pi * t), np.pi * np.cos(np.pi * t)])


# max |f''''| and max |f'''''| over both curves, per coordinate (wave y dominates)
D4 = 0.5 * (2 * np.pi) ** 4
D5 = 0.5 * (2 * np.pi) ** 5


def write_csv(path, t, x, kind=None, names=("x", "y")):
    cols = ["t", *names] + (["type"] if kind is not None else [])
    rows = [[f"{v:.17g}" for v in (ti, *xi)] + ([kind] if kind is not None else []) for ti, xi in zip(t, x)]
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerows([cols, *rows])
    path.write_text(buf.getvalue())


@pytest.fixture(scope="module")
def raw():
    """(t, x, kind) of four demonstrations with jittered, non-uniform time stamps."""
    rng = np.random.default_rng(0)
    out = []
    for kind in ORDER:
        t = np.linspace(0.0, 1.0, N)
        t[1:-1] += rng.uniform(-JITTER, JITTER, N - 2) / (N - 1)
        out.append((t, position(kind, t), kind))
    return out


@pytest.fixture(scope="module")
def csv_dir(tmp_path_factory, raw):
    d = tmp_path_factory.mktemp("csv")
    for n, (t, x, kind) in enumerate(raw, 1):
        write_csv(d / f"{n}.csv", t, x, kind)
    (d / "notes.txt").write_text("not a demonstration: ignored")
    return d


@pytest.fixture(scope="module")
def demos(csv_dir):
    return load_demonstrations(csv_dir)


def test_folder_loads_with_shapes_labels_types_and_median_dt(demos, raw):
    steps = np.concatenate([np.diff(t) for t, _, _ in raw])
    assert demos.dt == np.median(steps)
    assert demos.type_names == ("wave", "arc")  # order of first appearance, not alphabetical
    assert demos.labels.tolist() == [0, 1, 0, 1] and demos.labels.dtype.kind == "i"
    for (t, _, _), x, v in zip(raw, demos.positions, demos.velocities):
        n = int(np.floor((t[-1] - t[0]) / demos.dt * (1 + 1e-9))) + 1  # every t0 + k dt within the span
        assert x.shape == v.shape == (n, 2)


def test_a_folder_from_the_home_folder_loads(csv_dir, demos, monkeypatch):
    monkeypatch.setenv("HOME", str(csv_dir.parent))
    again = load_demonstrations(f"~/{csv_dir.name}")
    assert again.type_names == demos.type_names and all(np.array_equal(a, b) for a, b in
                                                          zip(again.positions, demos.positions, strict=True))
    with pytest.raises(DataError):
        load_demonstrations("~\x00")


def test_resampled_positions_match_the_true_curves(demos, raw):
    # Cubic spline interpolation error <= 5/384 h^4 max|f''''| (Hall & Meyer 1976, for the
    # clamped spline); scipy's not-a-knot ends are of the same order with a larger
    # constant, hence the factor 2. With h up to 1.6 nominal steps this is 2e-5 units.
    h = max(np.diff(t).max() for t, _, _ in raw)
    tol = 2 * 5 / 384 * h**4 * D4
    for x, label in zip(demos.positions, demos.labels):
        t = np.arange(len(x)) * demos.dt
        err = np.abs(x - position(demos.type_names[label], t)).max()
        assert err < tol  # measured 2e-6 at most
    assert tol < 1e-4  # the bound is meaningful against curves of size ~1


def test_velocities_match_the_analytic_derivative(demos, raw):
    # The velocities are a linear Savitzky-Golay operator W applied to the resampled
    # positions, so |v - f'| <= |W f - f'| (its discretisation error on the exact curve) +
    # ||W||_inf * (interpolation error bound). ||W||_inf is read off W itself.
    h = max(np.diff(t).max() for t, _, _ in raw)
    interp = 2 * 5 / 384 * h**4 * D4
    for x, v, label in zip(demos.positions, demos.velocities, demos.labels):
        kind = demos.type_names[label]
        t = np.arange(len(x)) * demos.dt
        W = savgol_velocity(np.eye(len(x)), demos.dt)  # column j: the response to sample j
        exact = savgol_velocity(position(kind, t), demos.dt)
        bound = np.abs(exact - velocity(kind, t)) + np.abs(W).sum(1)[:, None] * interp
        assert np.all(np.abs(v - velocity(kind, t)) <= bound)
        # and away from the ends (window 5: the 4th-order central difference), the classic
        # truncation error h^4/30 max|f'''''| plus the propagated interpolation error
        inner = np.abs(v - velocity(kind, t))[2:-2]
        assert inner.max() < demos.dt**4 / 30 * D5 + 18 / (12 * demos.dt) * interp
        # in plain words: within 0.1 % of the peak speed everywhere (measured 3e-4, at the ends)
        assert np.abs(v - velocity(kind, t)).max() < 1e-3 * np.abs(velocity(kind, t)).max()


def test_explicit_dt_columns_and_velocity_window(csv_dir, demos):
    d = load_demonstrations(csv_dir, dt=0.05, columns="y", velocity_window=9)
    assert d.dt == 0.05 and all(x.shape == (21, 1) for x in d.positions)  # t = 0, 0.05 .. 1.0
    np.testing.assert_array_equal(d.velocities[1], savgol_velocity(d.positions[1], 0.05, 9))
    swapped = load_demonstrations(csv_dir, columns=["y", "x"])
    np.testing.assert_allclose(swapped.positions[2], demos.positions[2][:, ::-1], rtol=1e-12, atol=1e-15)


def test_no_resample_keeps_uniform_samples_as_they_are(tmp_path):
    t = np.arange(8) * 0.1
    x = position("arc", t)
    write_csv(tmp_path / "u.csv", t, x)
    d = load_demonstrations(tmp_path / "u.csv", resample=False)
    np.testing.assert_array_equal(d.positions[0], x)
    assert d.dt == pytest.approx(0.1, rel=1e-12) and d.type_names == ("demo",) and d.labels.tolist() == [0]
    with pytest.raises(DataError, match=r"u\.csv: row 3, column 't': time step 0\.1 s differs from dt = 0\.2 s"):
        load_demonstrations(tmp_path / "u.csv", resample=False, dt=0.2)


def test_time_counts_from_the_first_sample_so_unix_time_reads(tmp_path):
    """A recorder's Unix time stamps (1.7e9 s, beyond the bound of positions) read as the same
    demonstration as stamps from 0, to float64's rounding of the stamps (0.2 us)."""
    t = np.arange(40) * 0.01
    for name, t0 in (("zero", 0.0), ("unix", 1_700_000_000.0)):
        (tmp_path / name).mkdir()
        write_csv(tmp_path / name / "a.csv", t0 + t, position("wave", t))
    zero, unix = (load_demonstrations(tmp_path / name) for name in ("zero", "unix"))
    assert abs(unix.dt - zero.dt) <= 2 * np.spacing(1.7e9)  # a step between two rounded stamps
    # the stamps' rounding (0.24 us) at up to 3.2 units/s, through the spline: about 1e-6
    np.testing.assert_allclose(unix.positions[0], zero.positions[0], atol=5e-6)


def test_npy_and_npz_load_equal_to_csv(tmp_path, raw, demos):
    (tmp_path / "npy").mkdir()
    (tmp_path / "npz").mkdir()
    for n, (t, x, kind) in enumerate(raw, 1):
        np.save(tmp_path / "npy" / f"{n}.npy", np.column_stack([t, x]))
        np.savez(tmp_path / "npz" / f"{n}.npz", t=t, x=x, type=np.array(kind), columns=np.array(["x", "y"]))
    for form in ("npy", "npz"):
        d = load_demonstrations(tmp_path / form)
        assert d.dt == demos.dt
        for a, b in zip(d.positions + d.velocities, demos.positions + demos.velocities):
            np.testing.assert_array_equal(a, b)  # %.17g in the CSV: the same floats
    assert load_demonstrations(tmp_path / "npy").type_names == ("demo",)  # NPY carries no type
    d = load_demonstrations(tmp_path / "npz")
    assert d.type_names == demos.type_names and d.labels.tolist() == demos.labels.tolist()
    # NPZ with columns mixes with CSV; an integer type is a label like any other
    t, x, _ = raw[0]
    (tmp_path / "mix").mkdir()
    write_csv(tmp_path / "mix" / "a.csv", t, x, "7")
    np.savez(tmp_path / "mix" / "b.npz", t=t, x=x, type=np.array(7), columns=np.array(["x", "y"]))
    mix = load_demonstrations(tmp_path / "mix")
    assert mix.type_names == ("7",) and mix.labels.tolist() == [0, 0]


def _good(n=6, names=("x", "y"), kind=None):
    """A valid CSV text: n uniform samples."""
    head = ",".join(["t", *names] + (["type"] if kind else []))
    rows = [",".join([f"{0.1 * k:.1f}"] + [f"{k + j}" for j in range(len(names))] + ([kind] if kind else []))
            for k in range(n)]
    return "\n".join([head, *rows]) + "\n"


def _edit(text, row, col, value):
    """``text`` with the cell at (1-based file row, 0-based column) replaced."""
    lines = text.splitlines()
    cells = lines[row - 1].split(",")
    cells[col] = value
    lines[row - 1] = ",".join(cells)
    return "\n".join(lines) + "\n"


def _npz(**arrays):
    def write(path):
        np.savez(path, **arrays)
    return write


T6 = np.arange(6) * 0.1
X6 = np.column_stack([T6, T6**2])


def _npy_with_nan(path):
    a = np.column_stack([T6, X6])
    a[3, 1] = np.nan  # sample 3, the first position column
    np.save(path, a)


def _truncated_npz(path):
    np.savez(path, t=T6, x=X6)
    path.write_bytes(path.read_bytes()[:200])

BAD = {
    "nan": ({"a.csv": _edit(_good(), 4, 2, "nan")}, {}, r"a\.csv: row 4, column 'y' is nan"),
    "inf in t": ({"a.csv": _edit(_good(), 3, 0, "inf")}, {}, r"a\.csv: row 3, column 't' is inf"),
    "first bad cell": ({"a.csv": _edit(_edit(_good(), 5, 1, "-inf"), 6, 2, "nan")}, {},
                       r"a\.csv: row 5, column 'x' is -inf"),
    "too few": ({"a.csv": _good(3)}, {}, r"a\.csv: 3 samples, at least 5 needed"),
    "header only": ({"a.csv": _good(0)}, {}, r"a\.csv: no samples"),
    "dimensions": ({"a.csv": _good(), "b.csv": _good(names=("x", "y", "z"))}, {},
                   r"b\.csv: 3 position columns \(x, y, z\), but a\.csv has 2 \(x, y\)"),
    "names": ({"a.csv": _good(), "b.csv": _good(names=("x", "z"))}, {},
              r"b\.csv: position columns \(x, z\) differ from \(x, y\) in a\.csv"),
    "files beside type folders": ({"d01.csv": _good(), "a/d00.csv": _good(), "b/d04.csv": _good()}, {},
                                  r"holds demonstrations \(d01\.csv\) beside type folders \(a, b\): put every "
                                  r"demonstration in a type folder, or move the folders out$"),
    "time in nanoseconds": ({"a.csv": "t,x,y\n" + "".join(f"{1.7e18 + k * 1e7:.17g},{k},{k}\n" for k in range(6))},
                            {}, r"a\.csv: row 2, column 't': time 1\.7e\+18; time stamps are bounded by 1e\+10 s "
                                r"\(are they in seconds\?\)$"),
    "time not increasing": ({"a.csv": _edit(_good(), 5, 0, "0.2")}, {},
                            r"a\.csv: row 5, column 't': time 0\.2 is not after 0\.2"),
    "time backwards": ({"a.csv": _edit(_good(), 4, 0, "0.05")}, {},
                       r"a\.csv: row 4, column 't': time 0\.05 is not after 0\.1"),
    "empty file": ({"a.csv": ""}, {}, r"a\.csv: empty file"),
    "blank lines only": ({"a.csv": "\n \n"}, {}, r"a\.csv: empty file"),
    "no t column": ({"a.csv": _good().replace("t,x,y", "time,x,y")}, {}, r"a\.csv: no 't' column"),
    "non-numeric": ({"a.csv": _edit(_good(), 3, 1, "abc")}, {}, r"a\.csv: row 3, column 'x': 'abc' is not a number"),
    "empty cell": ({"a.csv": _edit(_good(), 7, 2, "")}, {}, r"a\.csv: row 7, column 'y': '' is not a number"),
    "ragged row": ({"a.csv": _good().replace("0.2,2,3", "0.2,2")}, {}, r"a\.csv: row 4 has 2 cells, the header has 3"),
    "repeated column": ({"a.csv": _good().replace("t,x,y", "t,x,x")}, {}, r"a\.csv: row 1: column 'x' appears twice"),
    "type changes": ({"a.csv": _edit(_good(kind="up"), 5, 3, "down")}, {},
                     r"a\.csv: row 5, column 'type': 'down' differs from 'up' in row 2"),
    "type on some files": ({"a.csv": _good(kind="up"), "b.csv": _good()}, {}, r"b\.csv: no type, but a\.csv has one"),
    "unknown column": ({"a.csv": _good()}, {"columns": "x,z"}, r"a\.csv: no column 'z' \(position columns: x, y\)"),
    "t as a column": ({"a.csv": _good()}, {"columns": ["t", "x"]}, r"columns: 't' and 'type' are not position"),
    "not uniform": ({"a.csv": _edit(_good(), 4, 0, "0.25")}, {"resample": False},
                    r"a\.csv: row 4, column 't': time step 0\.15 s differs from dt = 0\.1 s"),
    "dt too coarse": ({"a.csv": _good()}, {"dt": 0.2}, r"a\.csv: spans 0\.5 s, only 3 samples at dt = 0\.2 s"),
    "bad dt": ({"a.csv": _good()}, {"dt": -1.0}, r"dt must be a time step in \[1e-06, 1\] s"),
    "empty folder": ({}, {}, r"no \*\.csv, \*\.npy, \*\.npz files in this folder"),
    "only other files": ({"a.txt": _good()}, {}, r"no \*\.csv, \*\.npy, \*\.npz files"),
    "npy nan": ({"a.npy": _npy_with_nan}, {}, r"a\.npy: array\[3, 1\] is nan"),
    "npy 1-d": ({"a.npy": lambda p: np.save(p, T6)}, {}, r"a\.npy: the array has shape \(6,\), expected \(T, D\)"),
    "npy strings": ({"a.npy": lambda p: np.save(p, np.array([["a", "b"]] * 6))}, {}, r"a\.npy: the array holds <U1"),
    "npy random bytes": ({"a.npy": lambda p: p.write_bytes(np.random.default_rng(0).bytes(300))}, {},
                         r"a\.npy: not a readable \.npy file \(unknown format\)"),
    "npz no x": ({"a.npz": _npz(t=T6)}, {}, r"a\.npz: no array 'x'"),
    "npz typo": ({"a.npz": _npz(t=T6, x=X6, types=np.array("a"))}, {}, r"a\.npz: unexpected array 'types'"),
    "npz inf": ({"a.npz": _npz(t=T6, x=np.where(T6[:, None] == T6[2], np.inf, X6))}, {}, r"a\.npz: x\[2, 0\] is inf"),
    "npz lengths": ({"a.npz": _npz(t=T6[:5], x=X6)}, {}, r"a\.npz: t has 5 samples, x has 6"),
    "npz 2-d type": ({"a.npz": _npz(t=T6, x=X6, type=np.array(["a", "b"]))}, {}, r"a\.npz: type must be one string"),
    "npz truncated": ({"a.npz": _truncated_npz}, {}, r"a\.npz: not a readable \.npz file"),
    # names the terminal and the CSVs show: a line break or a terminal escape would garble both
    "line break in a column": ({"a.csv": _good().replace("t,x,y", 't,"x\ny",y')}, {},
                               r"a\.csv: position columns: the name 'x\\ny' holds the control character '\\n'$"),
    "escape in a type": ({"a.csv": _good(kind="\x1b[31mup")}, {},
                         r"a\.csv: type '\\x1b\[31mup' holds the control character '\\x1b'$"),
    "npz empty column name": ({"a.npz": _npz(t=T6, x=X6, columns=np.array(["", "y"]))}, {},
                              r"a\.npz: position columns: the name '' is empty$"),
    "npz type not utf-8": ({"a.npz": _npz(t=T6, x=X6, type=np.array(b"\xff\xfeleft"))}, {},
                           r"a\.npz: type b'\\xff\\xfeleft' is not UTF-8 text$"),
    "no positions": ({"a.csv": "t,type\n" + "".join(f"{0.1 * k:.1f},up\n" for k in range(6))}, {},
                     r"a\.csv: no position columns"),
    "npz no positions": ({"a.npz": _npz(t=T6, x=np.zeros((6, 0)))}, {}, r"a\.npz: no position columns"),
}


@pytest.mark.parametrize("files, kwargs, match", list(BAD.values()), ids=list(BAD))
def test_bad_input_is_one_line_naming_file_row_and_column(tmp_path, files, kwargs, match):
    for name, content in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        if callable(content):
            content(tmp_path / name)
        else:
            (tmp_path / name).write_text(content)
    with pytest.raises(DataError, match=match) as e:
        load_demonstrations(tmp_path, **kwargs)
    assert "\n" not in str(e.value)


def test_a_folder_of_files_may_hold_folders_without_demonstrations(tmp_path):
    (tmp_path / "plots").mkdir()
    (tmp_path / "plots" / "a.png").write_bytes(b"\x89PNG")
    for name in ("1.csv", "2.csv"):
        (tmp_path / name).write_text(_good())
    d = load_demonstrations(tmp_path)
    assert len(d.positions) == 2 and d.type_names == ("demo",)


def test_the_files_not_read_are_those_of_other_extensions_in_every_folder_read(tmp_path):
    from hmmr_bullet.data.files import unread_files

    for kind in ("a", "b"):
        (tmp_path / kind).mkdir()
        (tmp_path / kind / "1.csv").write_text(_good())
    (tmp_path / "a" / "sheet.xlsx").write_bytes(b"PK")
    (tmp_path / "a" / ".hidden").write_text("")
    (tmp_path / "README.txt").write_text("")
    assert [f.relative_to(tmp_path).as_posix() for f in unread_files(tmp_path)] == ["README.txt", "a/sheet.xlsx"]
    assert unread_files(tmp_path / "a" / "1.csv") == []  # a file given by name: nothing beside it is meant
    (tmp_path / "bag").mkdir()
    (tmp_path / "bag" / "metadata.yaml").write_text("")
    assert unread_files(tmp_path / "bag", bags=True) == []  # a ROS 2 bag given by name: its own files


def test_path_errors(tmp_path):
    with pytest.raises(DataError, match=r"nowhere: no such file or folder"):
        load_demonstrations(tmp_path / "nowhere")
    (tmp_path / "a.txt").write_text(_good())
    with pytest.raises(DataError, match=r"a\.txt: unknown extension '\.txt' \(known: \.csv, \.npy, \.npz\)"):
        load_demonstrations(tmp_path / "a.txt")


def test_a_model_fits_on_loaded_demonstrations(demos):
    m = TrajectoryModel(n_states=6, random_state=0).fit(demos.positions, demos.dt, velocities=demos.velocities,
                                                         labels=demos.labels)
    assert m.state_types_.shape == (m.n_states_, 2) and m.n_dim_ == 2 and m.dt_ == demos.dt
    # both types own states (measured: every state > 99 % one type)
    owner = m.state_types_.argmax(1)
    assert set(owner) == {0, 1} and np.all(m.state_types_.max(1) > 0.9)
    # from each type's start the reproduction ends nearer that type's end than the other's
    ends = {k: position(k, np.array([1.0]))[0] for k in ("wave", "arc")}
    for kind, other in (("wave", "arc"), ("arc", "wave")):
        x = m.reproduce(position(kind, np.array([0.0]))[0], method="calinon").x[0, -1]
        assert np.linalg.norm(x - ends[kind]) < 0.5 * np.linalg.norm(x - ends[other])


# ---------------------------------------------------------------------------- CLI
@pytest.fixture(scope="module")
def cli_fit(tmp_path_factory, csv_dir):
    out = tmp_path_factory.mktemp("cli")
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(["fit", "--demos", str(csv_dir), "--out", str(out / "model.npz"), "--n-states", "6"])
    return rc, buf.getvalue(), out


def test_cli_fit_then_reproduce(cli_fit, demos, capsys):
    rc, printed, out = cli_fit
    assert rc == 0 and (out / "model.npz").is_file()
    note, line = printed.strip().split("\n")
    assert note == "note: 1 file(s) beside the demonstrations not read (not .csv, .npy or .npz): notes.txt"
    assert "4 demonstrations, 2 types (wave, arc)" in line
    assert f"{sum(len(x) for x in demos.positions)} samples" in line and "states kept" in line and "EM " in line
    rc = main(["reproduce", "--model", str(out / "model.npz"), "--start", "0", "-1", "--steps", "40",
               "--out", str(out / "r")])
    assert rc == 0
    shown = capsys.readouterr().out
    assert all(m in shown for m in METHODS) and "final point" in shown
    assert "from states (sd)" in shown and "standard deviations from every HMM state" not in shown
    assert "model.npz: 2-D (x, y), " in shown  # the order --start follows
    rows = list(csv.DictReader((out / "r" / "trajectory.csv").open()))
    assert tuple(rows[0]) == ("method", "step", "t", "x", "y", "v_x", "v_y")  # the CSV's own column names
    assert len(rows) == 40 * len(METHODS) and [r["method"] for r in rows[::40]] == list(METHODS)
    values = np.array([[float(r[c]) for c in ("t", "x", "y", "v_x", "v_y")] for r in rows])
    assert np.all(np.isfinite(values))
    assert values[0, 1:3].tolist() == [0.0, -1.0]  # the first step is the start point
    meta = json.loads((out / "r" / "trajectory.json").read_text())
    assert (meta["methods"], meta["starts"], meta["n_steps"]) == (list(METHODS), [[0.0, -1.0]], 40)
    # a run from another start into the folder replaces this one, and says so; the same again does not
    again = ["reproduce", "--model", str(out / "model.npz"), "--method", "gmm", "--steps", "40",
             "--out", str(out / "r")]
    for start, said in ((["0", "-1"], True), (["0", "-1"], False)):
        assert main([*again, "--start", *start]) == 0
        assert (f"note: replaced the run of {out / 'model.npz'}" in capsys.readouterr().out) == said


@pytest.mark.filterwarnings(r"always:\d+ states have \S+ free parameters:UserWarning")  # expected here
def test_cli_fit_notes_more_free_parameters_than_numbers(csv_dir, tmp_path, capsys):
    # 4 demonstrations of 51 samples of [x, y, xdot, ydot] are 816 numbers; 23 states have 850
    # free parameters: a note, once, before the fit's summary
    assert main(["fit", "--demos", str(csv_dir), "--out", str(tmp_path / "m.npz"), "--n-states", "23"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("note: 23 states have 850 free parameters, more than the 816 numbers of the "
                          "demonstrations (204 samples of 4)") and out.count("free parameters") == 1
    # the user's own filter still decides: ignored, it is not said
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        assert main(["fit", "--demos", str(csv_dir), "--out", str(tmp_path / "m2.npz"), "--n-states", "23"]) == 0
    assert "free parameters" not in capsys.readouterr().out


def test_cli_a_run_that_ends_off_the_states_is_noted(cli_fit, capsys):
    """A start beyond the grown box stays where it is: 5 standard deviations from every state
    and more, which the table shows and a note says."""
    _, _, out = cli_fit
    assert main(["reproduce", "--model", str(out / "model.npz"), "--start", "8", "8", "--method", "hmmr",
                 "--out", str(out / "far")]) == 0
    shown = capsys.readouterr().out
    assert re.search(r"note: 1 run\(s\) ended more than 5 standard deviations from every HMM state "
                     r"\(e\.g\. hmmr: \d+\.\d\)", shown), shown


@pytest.mark.parametrize("args, match", [
    (["fit", "--demos", "{dir}/nowhere", "--out", "{dir}/m.npz"], "nowhere: no such file or folder"),
    (["fit", "--demos", "{csv}", "--out", "{dir}/m.npz", "--columns", "x,z"], "no column 'z'"),
    (["reproduce", "--model", "{model}", "--start", "0", "0", "0"], "3 coordinates, but .* is a 2-D model"),
    (["reproduce", "v_shape", "--model", "{model}", "--start", "0", "0"], "exactly one of a scenario or --model"),
    (["reproduce"], "exactly one of a scenario or --model"),
    (["reproduce", "--model", "{model}"], "--model needs --start"),
    (["reproduce", "v_shape", "--start", "0", "0"], "--start, --steps and --demos go with --model"),
    (["reproduce", "--model", "{csv}/1.csv", "--start", "0", "0"], "not a model file"),
    (["reproduce", "--model", "{model}", "--start", "0", "nan"], r"--start: expected a number in \[-1e\+06, 1e\+06\], got 'nan'"),
    (["reproduce", "--model", "{model}", "--start", "0", "x"], r"--start: expected a number in .*, got 'x'"),
    (["fit", "--demos", "{csv}", "--out", "{dir}/m2.npz", "--seed", "-1"], r"--seed: expected an integer in \[0, 4294967295\], got '-1'"),
    (["fit", "--demos", "{csv}", "--out", "{dir}"], "a folder; give the model's file"),
    (["fit", "--demos", "{csv}", "--out", "{dir}/m3.npz", "--velocity-window", "-3"], r"--velocity-window: expected an integer in \[0, 201\]"),
    (["fit", "--demos", "{csv}", "--out", "{dir}/m4.npz", "--dt", "0.12"], "time step 0.12 s is too coarse"),
    (["fit", "--demos", "{csv}", "--out", "{dir}/m5.npz", "--dt", "0.0001"],
     r"median length is 10,001 samples at dt = 0\.0001 s, and a reproduction has at most 5,000 steps: "
     r"resample them to a time step of at least 0\.00021 s$"),
])
def test_cli_bad_input_is_one_line_and_exit_2(cli_fit, csv_dir, capsys, args, match):
    _, _, out = cli_fit
    argv = [a.format(dir=out, csv=csv_dir, model=out / "model.npz") for a in args]
    assert _exit_code(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("hmmr-bullet")
    assert re.search(match, err)


def test_recordings_stamped_in_milliseconds_are_named_with_a_rate_to_resample_to(tmp_path, capsys):
    """Time stamps in ms read as a 10 s step: the loader lets the fit say it is too coarse,
    naming the folder and a --dt (not a bare "dt" bound from the differentiator)."""
    for n in range(4):
        x = np.column_stack([np.linspace(0, 1, 60), np.linspace(0, 2, 60) + 0.01 * n])
        np.savetxt(tmp_path / f"d{n}.csv", np.column_stack([np.arange(60) * 10.0, x]), delimiter=",",
                   header="t,x,y", comments="")
    assert _exit_code(["fit", "--demos", str(tmp_path), "--out", str(tmp_path / "m.npz")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{tmp_path}: time step 10 s is too coarse" in err and "--dt" in err


def test_cli_demonstrations_drawn_beside_a_model_must_have_its_dimension(tmp_path, capsys):
    """A model fitted from Python on arrays has no column names to pick the demonstrations' by."""
    t = np.arange(20) * 0.05
    TrajectoryModel(2, random_state=0).fit([np.column_stack([np.cos(t), np.sin(t)])], dt=0.05).save(tmp_path / "m.npz")
    (tmp_path / "three").mkdir()
    np.save(tmp_path / "three" / "a.npy", np.column_stack([t, np.ones((20, 3))]))
    capsys.readouterr()
    argv = ["reproduce", "--model", str(tmp_path / "m.npz"), "--start", "0", "0", "--demos", str(tmp_path / "three"),
            "--out", str(tmp_path / "o")]
    assert _exit_code(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert re.search(r"--demos .*three: 3-D demonstrations, but .*m\.npz is a 2-D model$", err.strip())


def _exit_code(argv) -> int:
    """argparse errors leave through SystemExit; the code is what the shell sees."""
    try:
        return main(argv)
    except SystemExit as e:
        return e.code


def test_a_short_dropout_at_1khz_is_bridged_and_a_long_one_is_refused(tmp_path):
    """30 missing samples at 1 kHz (30 ms, under MIN_GAP_S) while moving: the spline bridges
    them; 300 (0.3 s) is refused, naming the row after the gap."""

    def write(name, missing):
        t = np.arange(600) * 0.001
        keep = np.ones(600, bool)
        keep[200:200 + missing] = False
        rows = "".join(f"{a:.3f},{np.sin(4 * a):.6f},{a:.6f}\n" for a in t[keep])
        (tmp_path / name).mkdir()
        (tmp_path / name / "a.csv").write_text("t,x,y\n" + rows)

    write("short", 30)
    d = load_demonstrations(tmp_path / "short")
    # across the 30 ms the cubic spline is within 1.3e-6 of sin(4 t) (measured): bridged, not invented
    np.testing.assert_allclose(d.positions[0][:, 0], np.sin(4 * np.arange(len(d.positions[0])) * d.dt), atol=1e-5)
    write("long", 300)
    with pytest.raises(DataError, match=r"a.csv: row 202, column 't': 0.301 s since the sample before"):
        load_demonstrations(tmp_path / "long")


def test_a_dropout_in_a_pause_of_a_noisy_sensor_is_bridged(tmp_path):
    """A 1 kHz recording at rest for 1 s (2 um of sensor noise), then a move: 0.3 s of missing
    samples in the middle of the rest is a pause (bridged); judged step by step, the noise over
    a 1 ms step was motion and the dropout was refused as one "while the arm moves"."""
    rng = np.random.default_rng(0)
    t = np.arange(2000) * 0.001
    s = np.clip(t - 1.0, 0, 1)
    x = np.stack([0.1 * s * s * (3 - 2 * s), 0.05 * s], axis=1) + rng.normal(0, 2e-6, (len(t), 2))
    keep = np.ones(len(t), bool)
    keep[350:650] = False
    (tmp_path / "a.csv").write_text("t,x,y\n" + "".join(f"{a:.3f},{p:.9f},{q:.9f}\n" for a, (p, q) in
                                                          zip(t[keep], x[keep])))
    d = load_demonstrations(tmp_path / "a.csv")
    assert len(d.positions) == 1 and abs(len(d.positions[0]) * d.dt - 2.0) < 0.01


@pytest.mark.parametrize("rate, gap, shape", [
    (100.0, 5.0, "still, then moving at once"),  # the spline dipped to -0.148 m before the motion
    (1000.0, 1.0, "out to the gap, back after it"),  # it overshot the recording's top by 5 cm
])
def test_a_gap_beside_motion_is_refused_however_still_the_far_side(tmp_path, rate, gap, shape):
    """A window of the stillness test never reaches across a gap: beside motion the gap is
    refused, as it was when stillness was judged step by step."""
    t = np.arange(int(rate)) / rate  # 1 s before the gap, 1 s after it
    before, after = (np.zeros_like(t), 0.2 * t) if shape.startswith("still") else (0.2 * t, 0.2 * (1 - t))
    stamps = np.concatenate([t, t[-1] + gap + t])
    x = np.concatenate([before, after])
    (tmp_path / "a.csv").write_text("t,x,y\n" + "".join(f"{a:.4f},{p:.9f},0\n" for a, p in zip(stamps, x)))
    with pytest.raises(DataError, match=rf"a.csv: row {len(t) + 2}, column 't': .* while the arm moves"):
        load_demonstrations(tmp_path / "a.csv")


def test_a_time_step_too_fine_for_a_model_is_refused_before_resampling(csv_dir, monkeypatch):
    """1-s demonstrations at dt = 1e-6 s: a million samples each were made, and their velocities
    estimated, before the fit found the median length past what a reproduction runs."""
    from hmmr_bullet.data import files

    made = []
    monkeypatch.setattr(files, "_resample", lambda r, dt: made.append(dt))
    with pytest.raises(DataError, match=r"^the demonstrations' median length is 1,000,001 samples at dt = 1e-06 s, "
                                        r"and a reproduction has at most 5,000 steps: resample them to a time step "
                                        r"of at least 0\.00021 s$"):
        load_demonstrations(csv_dir, dt=1e-6)
    assert made == []


@pytest.mark.parametrize("call", [
    lambda d: load_demonstrations(None), lambda d: load_demonstrations(3), lambda d: load_demonstrations(b"x"),
    lambda d: load_demonstrations([d]), lambda d: load_demonstrations(d, columns=3),
    lambda d: load_demonstrations(d, bags="joint_states"), lambda d: load_demonstrations(d, resample="no"),
    lambda d: TrajectoryModel(3).fit([[[0.0, 1.0], [1.0]]], dt=0.02),
], ids=["None", "int", "bytes", "a list", "columns int", "bags str", "resample str", "ragged rows"])
def test_the_api_refuses_what_is_not_its_input_in_one_line(csv_dir, call):
    """These were a TypeError, an AttributeError or numpy's ValueError from inside, or (resample="no")
    taken as True."""
    with pytest.raises(DataError) as e:
        call(csv_dir)
    assert "\n" not in str(e.value)


def test_fit_will_not_write_its_model_over_a_recording(csv_dir, tmp_path, capsys):
    """``--out`` a recording of ``--demos`` replaced it with the model (a new file beside them
    is the user's choice; the next fit names it if it is no recording)."""
    before = {p.name: p.read_bytes() for p in csv_dir.iterdir()}
    one = csv_dir / "1.csv"
    for demos in (csv_dir, one):
        assert main(["fit", "--demos", str(demos), "--n-states", "3", "--out", str(one)]) == 2
        err = capsys.readouterr().err
        assert err == (f"hmmr-bullet: error: --out {one}: a recording of --demos {demos}; the model would be written "
                       "over it: write it elsewhere\n")
    assert {p.name: p.read_bytes() for p in csv_dir.iterdir()} == before
