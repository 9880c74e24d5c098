"""Hostile input, as a user who tries hard would give it: more than 100 cases generated in a
temporary folder. For every one: exit code 2, exactly one line on stderr, no traceback, no
file written outside the chosen output folder, no worker process left behind, and the error
refuses before allocating (every case runs in well under a second).

The classes: output names that would leave their folder, sizes past the memory budget,
numbers that overflow float64, files that are not what their name says (encodings, binary,
nested too deeply, symbolic links, FIFOs, folders), arrays that declare more than they hold,
model files edited by hand, and command-line flags out of range.
"""

from __future__ import annotations

import io
import json
import multiprocessing
import os
import zipfile
from pathlib import Path

import numpy as np
import pytest

from hmmr_bullet.cli import main

V = (Path(__file__).resolve().parent.parent / "scenarios" / "v_shape.toml").read_text()


def _sub(old: str, new: str, count: int = 1):
    def edit(text: str) -> str:
        assert old in text, old
        return text.replace(old, new, count)
    return edit


# (case id, edit of v_shape.toml, a piece of the expected message)
SCENARIO_CASES = [
    ("name escapes", _sub('name = "v_shape"', 'name = "../../x"'), "expected a plain name"),
    ("absolute name", _sub('name = "v_shape"', 'name = "/tmp/x"'), "expected a plain name"),
    ("hidden name", _sub('name = "v_shape"', 'name = ".x"'), "expected a plain name"),
    ("name with NUL", _sub('name = "v_shape"', 'name = "a\\u0000b"'), "expected a plain name"),
    ("name with space", _sub('name = "v_shape"', 'name = "a b"'), "expected a plain name"),
    ("long name", _sub('name = "v_shape"', f'name = "{"a" * 200}"'), "expected a plain name"),
    ("start name escapes", _sub('name = "unbiased"', 'name = "../u"'), "expected a plain name"),
    ("type name escapes", _sub('name = "left"', 'name = "a/b"'), "expected a plain name"),
    ("n_steps int64", _sub("n_steps = 120", "n_steps = 9223372036854775807"), "n_steps: expected an integer"),
    ("n_steps 1e6", _sub("n_steps = 120", "n_steps = 1000000"), "n_steps: expected an integer in [2, 5000]"),
    ("reproduction n_steps", _sub('gain = "adaptive"', 'gain = "adaptive"\nn_steps = 100000'),
     "[reproduction] n_steps: expected an integer in [2, 5000]"),
    ("harmonics", _sub('variance = 0.5', 'variance = 0.5\nsmooth_harmonics = 1000000000'), "smooth_harmonics"),
    ("sweep step tiny", _sub("step = 0.01", "step = 1e-9"), "[sweep] step"),
    ("sim_rate", _sub('model = "baxter"', 'model = "baxter"\nsim_rate = 1e9'), "sim_rate: expected a number"),
    ("time_scale", _sub('model = "baxter"', 'model = "baxter"\ntime_scale = 1e6'), "time_scale"),
    ("tau huge", _sub("tau = 0.01", "tau = 1e308"), "tau: expected a number"),
    ("tau tiny", _sub("tau = 0.01", "tau = 1e-300"), "tau: expected a number"),
    ("variance huge", _sub("variance = 0.5", "variance = 1e308"), "variance: expected a number"),
    ("seed 2^40", _sub("seed = 0", f"seed = {2**40}"), "seed: expected an integer"),
    ("sweep range", _sub("from = 0.5\nto = 3.5", "from = -1e308\nto = 1e308"), "[sweep] from"),
    ("type any", _sub('name = "left"', 'name = "any"'), "'any' is reserved"),
    # within the bound in the file; the noise carries a demonstration past it: the file is named
    ("noise past the bound", _sub("points = [[2.0, 1.0], [-1.5, 8.0]]", "points = [[2.0, 1.0], [-1.5, 999999.9]]"),
     "v.toml: demonstration 0: positions up to 1e+06"),
    ("zero-length sine", _sub('path = { kind = "polyline", points = [[2.0, 1.0], [-1.5, 8.0]] }',
                              'path = { kind = "sine", start = [2.0, 1.0], end = [2.0, 1.0], '
                              'amplitude = [0.0, 0.0] }'), "has zero length"),
    ("zero-length polyline", _sub("[[2.0, 1.0], [-1.5, 8.0]]", "[[2.0, 1.0], [2.0, 1.0]]"), "repeated"),
    ("box centre huge", _sub('model = "baxter"', 'model = "baxter"\nworkspace_centre = [1e300, 0, 0]'),
     "workspace_centre"),
    ("scale tiny", _sub('model = "baxter"', 'model = "baxter"\nscale = 1e-300'), "scale: expected a number"),
    ("start huge", _sub("point = [2.0, 1.0]", "point = [1e300, 1.0]"), "point: expected an array"),
    ("n_states huge", _sub("n_states = 10", "n_states = 100000"), "n_states: expected an integer"),
    ("per_type huge", _sub("per_type = 4", "per_type = 1000000"), "per_type: expected an integer"),
    ("polyline huge", _sub("[[2.0, 1.0], [-1.5, 8.0]]", "[" + ", ".join(["[2.0, 1.0]"] * 20000) + "]"),
     "points: expected an array"),
    ("description huge", _sub('description = "', 'description = "' + "x" * 5000), "at most 1000 characters"),
    ("cycles huge", _sub('path = { kind = "polyline", points = [[2.0, 1.0], [-1.5, 8.0]] }',
                         'path = { kind = "sine", start = [2.0, 1.0], end = [-1.5, 8.0], amplitude = [1.0, 0.0], '
                         'cycles = 1e308 }'), "cycles: expected a number"),
    # a key the chosen kind does not read would be silently ignored: each is refused
    ("start on a polyline", _sub('kind = "polyline", points', 'kind = "polyline", start = [0.0, 0.0], points'),
     "path.start: used only when [[types]] #1 path.kind is 'segments' or 'sine', here 'polyline'"),
    ("cycles on a polyline", _sub('kind = "polyline", points', 'kind = "polyline", cycles = 2.0, points'),
     "path.cycles: used only when"),
    ("timing amplitude without sine", _sub('end = "ramp" }', 'end = "ramp", amplitude = 0.05 }'),
     "timing.amplitude: used only when [[types]] #1 timing.kind is 'sine', here 'constant'"),
    ("ramp_from without a ramp", _sub('end = "ramp" }', 'end = "rest", ramp_from = 0.5 }'),
     "timing.ramp_from: used only when [[types]] #1 timing.end is 'ramp', here 'rest'"),
    ("rest without an end", _sub('end = "ramp" }', 'end = "none", rest = 0.2 }'),
     "timing.rest: used only when [[types]] #1 timing.end is 'rest' or 'ramp', here 'none'"),
    ("harmonics without smooth noise", _sub("per_type = 4", "per_type = 4\nsmooth_harmonics = 3"),
     "[demonstrations] smooth_harmonics: used only when [demonstrations] noise is 'smooth', here 'iid_xv'"),
    ("a line with a sweep", _sub('path = { kind = "polyline", points = [[2.0, 1.0], [-1.5, 8.0]] }',
                                 'path = { kind = "segments", start = [2.0, 1.0], segments = [{ to = [-1.5, 8.0], '
                                 'sweep = 90.0 }] }'), "segments #1: give either 'to' (a line) or"),
    ("kp_max huge", _sub("kp_max = 200.0", "kp_max = 1e308"), "kp_max: expected a number"),
    ("zero quaternion", _sub('model = "baxter"', 'model = "baxter"\nee_orientation = [0.0, 0.0, 0.0, 0.0]'),
     "ee_orientation: expected a quaternion of length at least 1e-09, got [0.0, 0.0, 0.0, 0.0]"),
    # keys read only in some settings: refused where they would be ignored
    ("side of another arm", _sub('model = "baxter"', 'model = "panda"'),
     "[robot] arm: used only when [robot] model is 'baxter', here 'panda' (remove the key)"),
    # passed the file's check, then failed after the fit without naming the file
    ("tiny quaternion", _sub('model = "baxter"', 'model = "baxter"\nee_orientation = [1e-300, 0.0, 0.0, 0.0]'),
     "[robot] ee_orientation: expected a quaternion of length at least 1e-09, got [1e-300, 0.0, 0.0, 0.0]"),
    ("unknown robot", _sub('model = "baxter"', 'model = "ur5"'), "[robot] model: expected one of"),
    ("dim 4", _sub("dim = 2", "dim = 4"), "dim: expected an integer in [2, 3]"),
    ("unknown key", _sub("n_states = 10", "n_states = 10\ncolour = 'red'"), "unknown key 'colour'"),
    ("float for int", _sub("n_states = 10", "n_states = 10.5"), "n_states: expected an integer"),
    ("bool for int", _sub("n_states = 10", "n_states = true"), "n_states: expected an integer"),
    ("inf variance", _sub("variance = 0.5", "variance = inf"), "variance: expected a number"),
    ("negative steps", _sub("n_steps = 120", "n_steps = -5"), "n_steps: expected an integer"),
    ("end profile", _sub('end = "ramp"', 'end = "halt"'), "end: expected one of"),
    ("rest too long", _sub('end = "ramp"', 'end = "ramp", rest = 0.99'), "rest: expected a number"),
    ("nested table", _sub("[model]", "[model.sub]\na = 1\n[model]"), ""),
    ("types not a list", _sub("[[types]]", "[typesx]", 1), "unknown key"),
    ("too many types", lambda t: t + "\n".join(f'[[types]]\nname = "t{i}"\npath = {{ kind = "polyline", '
                                                f'points = [[0.0, 0.0], [1.0, {i + 1}.0]] }}' for i in range(10001)),
     "at most 10000"),
]

RAW_FILES = [  # (case id, bytes of the .toml file, message)
    ("latin-1", V.replace("V shape", "V shapé").encode("latin-1"), "not a UTF-8 text file"),
    ("utf-16", V.encode("utf-16"), "not a UTF-8 text file"),
    ("binary", bytes(range(256)) * 8, "not a UTF-8 text file"),
    ("not toml", b"this is [not = toml", "not valid TOML"),
    ("deep nesting", b"a = " + b"[" * 5000 + b"]" * 5000, "not valid TOML"),
    ("too large", b"# " + b"x" * 1_100_000, "a scenario file has at most"),
    ("empty", b"", "missing key"),
    ("only comments", b"# nothing here\n", "missing key"),
]


def _list_files(root: Path) -> set[Path]:
    out = set()
    for dirpath, _dirs, files in os.walk(root, followlinks=False):
        out |= {Path(dirpath) / f for f in files}
    return out


@pytest.fixture
def arena(tmp_path, monkeypatch):
    """A working directory in a temporary folder: the only place a command may write is its
    ``results/`` (or the ``out`` folder given)."""
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    return tmp_path


def _hostile(arena: Path, argv: list[str], message: str, capsys) -> None:
    before = _list_files(arena)
    try:
        code = main(argv)
    except SystemExit as e:  # argparse's own errors exit from the parser
        code = e.code
    captured = capsys.readouterr()
    err = captured.err
    assert code == 2, (argv, code, err)
    assert err.count("\n") == 1 and err.endswith("\n"), err
    assert "Traceback" not in err and "Traceback" not in captured.out
    assert message in err, (message, err)
    new = _list_files(arena) - before
    outside = [p for p in new if not (arena / "cwd" / "results") in p.parents and "out" not in p.parts]
    assert not outside, outside
    assert not multiprocessing.active_children()


@pytest.mark.parametrize("case, edit, message", SCENARIO_CASES, ids=[c[0] for c in SCENARIO_CASES])
def test_hostile_scenario_files(arena, capsys, case, edit, message):
    path = arena / "v.toml"
    path.write_text(edit(V))
    _hostile(arena, ["reproduce", str(path), "--method", "gmm"], message, capsys)


@pytest.mark.parametrize("case, data, message", RAW_FILES, ids=[c[0] for c in RAW_FILES])
def test_hostile_scenario_bytes(arena, capsys, case, data, message):
    path = arena / "v.toml"
    path.write_bytes(data)
    _hostile(arena, ["reproduce", str(path), "--method", "gmm"], message, capsys)


def test_a_folder_named_like_a_scenario(arena, capsys):
    (arena / "v.toml").mkdir()
    _hostile(arena, ["reproduce", str(arena / "v.toml")], "v.toml: a folder, not a scenario file", capsys)


def test_a_nul_byte_in_a_path(arena, capsys):
    _hostile(arena, ["reproduce", "a\0b.toml"], "not a valid file name", capsys)


# ------------------------------------------------------------------ demonstrations (fit)
GOOD_ROWS = "t,x,y\n" + "".join(f"{k * 0.01:.2f},{k * 0.1:.3f},{1 + 0.05 * k:.3f}\n" for k in range(40))


def _csv(rows: str = GOOD_ROWS) -> bytes:
    return rows.encode()


def _npz(**arrays) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def _npz_raw(members: dict[str, bytes]) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        for name, data in members.items():
            z.writestr(name, data)
    return buf.getvalue()


def _npy_header(shape, dtype="<f8") -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": dtype, "fortran_order": False, "shape": shape})
    return buf.getvalue()


t40 = np.arange(40) * 0.01
x40 = np.column_stack([np.linspace(0, 4, 40), np.linspace(1, 3, 40)])
DEMO_CASES = [  # (case id, {file name: bytes}, extra flags, message)
    ("underscore number", {"a.csv": _csv(GOOD_ROWS.replace("0.100", "1_000", 1))}, [], "'1_000' is not a number"),
    ("huge values", {"a.csv": _csv(GOOD_ROWS.replace("0.100", "1e300", 1))}, [], "positions are bounded by"),
    ("tiny time steps", {"a.csv": _csv("t,x,y\n" + "".join(f"{k * 1e-300},{k},{k}\n" for k in range(20)))}, [],
     "a time step of"),
    ("binary csv", {"a.csv": bytes(range(256)) * 4}, [], "not a text (UTF-8) CSV file"),
    ("utf-16 csv", {"a.csv": GOOD_ROWS.encode("utf-16")}, [], "CSV"),
    ("empty csv", {"a.csv": b""}, [], "empty file"),
    ("header only", {"a.csv": b"t,x,y\n"}, [], "no samples"),
    ("nan cell", {"a.csv": _csv(GOOD_ROWS.replace("0.100", "nan", 1))}, [], "is nan"),
    ("time goes back", {"a.csv": _csv(GOOD_ROWS.replace("0.01,", "0.00,", 1))}, [], "is not after"),
    ("long garbage cell", {"a.csv": _csv(GOOD_ROWS.replace("0.100", "z" * 1000, 1))}, [], "zzz...' is not a number"),
    ("ragged row", {"a.csv": _csv(GOOD_ROWS.replace("0.100,", "0.100,9,", 1))}, [], "cells, the header has"),
    ("npz member not npy", {"a.npz": _npz_raw({"t.npy": b"hello", "x.npy": b"world"})}, [], "not an .npy array"),
    ("npz declares 800M rows", {"a.npz": _npz_raw({"t.npy": _npy_header((800_000_000,)),
                                                   "x.npy": _npy_header((800_000_000, 2))})}, [], "budget"),
    ("npz truncated", {"a.npz": _npz_raw({"t.npy": _npy_header((40,)) + b"\0" * 16, "x.npy": _npy_header((40, 2))})},
     [], "truncated"),
    ("npy object array", {"a.npy": _npy_header((3,), "|O") + b"\0" * 24}, [], "not a readable .npy file"),
    ("npy 1-D", {"a.npy": _npz(t=t40)[:0] or (_npy_header((40,)) + t40.tobytes())}, [], "expected"),
    ("npz without x", {"a.npz": _npz(t=t40)}, [], "no array 'x'"),
    ("npz extra key", {"a.npz": _npz(t=t40, x=x40, types=np.array("a"))}, [], "unexpected array 'types'"),
    ("text named npz", {"a.npz": b"not a zip"}, [], "not a readable .npz file"),
    ("dt tiny", {"a.csv": _csv()}, ["--dt", "1e-300"], "--dt: expected a number in"),
    ("dt huge", {"a.csv": _csv()}, ["--dt", "1e300"], "--dt: expected a number in"),
    ("n-states 0", {"a.csv": _csv()}, ["--n-states", "0"], "--n-states: expected an integer"),
    ("n-states huge", {"a.csv": _csv()}, ["--n-states", "100000"], "--n-states: expected an integer"),
    ("window huge", {"a.csv": _csv()}, ["--velocity-window", "100000"], "--velocity-window: expected an integer"),
    ("window 1", {"a.csv": _csv()}, ["--velocity-window", "1"], "--velocity-window: 1: give an odd number"),
    ("topic on a csv", {"a.csv": _csv()}, ["--topic", "/x"], "a.csv: not a ROS bag, and --topic /x reads bags"),
    ("window even", {"a.csv": _csv()}, ["--velocity-window", "4"], "--velocity-window: 4: give an odd number"),
    ("a gap in the time stamps",  # 2 s missing after row 21 (sample 20) of a 100 Hz recording
     {"a.csv": _csv("t,x,y\n" + "".join(f"{k * 0.01 + 2 * (k >= 20):.2f},{k * 0.1:.3f},{1 + 0.05 * k:.3f}\n"
                                        for k in range(40)))}, [],
     "row 22, column 't': 2.01 s since the sample before, 201x the median step (0.01 s), while the arm moves"),
    # a coordinate named as a column of trajectory.csv would overwrite it there
    ("a velocity's name", {"a.csv": _csv(GOOD_ROWS.replace("t,x,y", "t,x,v_x", 1))}, [],
     "(x, v_x): 'v_x' would be the velocity column of 'x'"),
    ("a results column's name", {"a.csv": _csv(GOOD_ROWS.replace("t,x,y", "t,method,step", 1))}, [],
     "'method' names a column of the results"),
    ("npz names repeated", {"a.npz": _npz(t=t40, x=x40, columns=np.array(["a", "a"]))}, [], "'a' appears twice"),
    ("npz names t", {"a.npz": _npz(t=t40, x=x40, columns=np.array(["t", "y"]))}, [],
     "'t' names a column of the results"),
    ("seed 2^40", {"a.csv": _csv()}, ["--seed", str(2**40)], "--seed: expected an integer"),
    ("too many samples after resampling", {"a.csv": _csv("t,x,y\n0,0,0\n5,1,1\n10,2,2\n15,3,1\n20,4,0\n")},
     ["--dt", "1e-6"], "samples at dt"),
    ("fewer samples than states", {"a.csv": _csv("t,x,y\n" + "".join(f"{k / 100},{k},{k * k}\n" for k in range(6)))},
     ["--n-states", "50"], "samples in all for 50 states"),
]


@pytest.mark.parametrize("case, files, flags, message", DEMO_CASES, ids=[c[0] for c in DEMO_CASES])
def test_hostile_demonstration_files(arena, capsys, case, files, flags, message):
    demos = arena / "demos"
    demos.mkdir()
    for name, data in files.items():
        (demos / name).write_bytes(data)
    _hostile(arena, ["fit", "--demos", str(demos), "--out", str(arena / "out" / "m.npz"), *flags], message, capsys)


def test_a_symlink_to_a_system_file_is_not_quoted(arena, capsys):
    demos = arena / "demos"
    demos.mkdir()
    (demos / "a.csv").symlink_to("/etc/passwd")
    _hostile(arena, ["fit", "--demos", str(demos), "--out", str(arena / "out" / "m.npz")], "a.csv", capsys)


@pytest.mark.parametrize("kind", ["dangling link", "link loop", "folder", "fifo"])
def test_entries_that_are_not_files_are_named(arena, capsys, kind):
    demos = arena / "demos"
    demos.mkdir()
    (demos / "good.csv").write_bytes(_csv())
    bad = demos / "x.csv"
    if kind == "dangling link":
        bad.symlink_to(arena / "nowhere.csv")
    elif kind == "link loop":
        bad.symlink_to(bad)
    elif kind == "folder":
        bad.mkdir()
    else:
        os.mkfifo(bad)
    _hostile(arena, ["fit", "--demos", str(demos), "--out", str(arena / "out" / "m.npz")], "x.csv: not a regular",
             capsys)


def test_missing_and_nul_demo_paths(arena, capsys):
    _hostile(arena, ["fit", "--demos", str(arena / "nope"), "--out", str(arena / "out" / "m.npz")],
             "no such file or folder", capsys)
    _hostile(arena, ["fit", "--demos", "a\0b", "--out", str(arena / "out" / "m.npz")], "no such file or folder",
             capsys)


# ------------------------------------------------------------------ model files
@pytest.fixture(scope="module")
def model_file(tmp_path_factory):
    """A real model, fitted from V-shape demonstrations."""
    d = tmp_path_factory.mktemp("model")
    from hmmr_bullet import Scenario, TrajectoryModel

    sc = Scenario.load("v_shape")
    demos = sc.demonstrations(0)
    path = TrajectoryModel(8, random_state=0).fit(demos.positions, dt=demos.dt, labels=demos.labels).save(d / "m.npz")
    return path


def _edit_model(src: Path, dst: Path, meta=None, arrays=None) -> None:
    with np.load(src) as z:
        a = {k: z[k] for k in z.files}
    m = json.loads(a.pop("metadata").item())
    if meta:
        meta(m)
    if arrays:
        arrays(a)
    buf = io.BytesIO()
    np.savez(buf, metadata=np.array(m if isinstance(m, str) else json.dumps(m)), **a)
    dst.write_bytes(buf.getvalue())


def _set(path, value):
    def edit(m):
        d = m
        for k in path[:-1]:
            d = d[k]
        d[path[-1]] = value
    return edit


def _covars_asym(a):
    c = a["covars_"].copy()
    c[0, 0, 1] += 1.0
    a["covars_"] = c


MODEL_CASES = [  # (case id, metadata edit, arrays edit, message)
    ("n_steps 1e12", _set(["n_steps"], 10**12), None, "metadata 'n_steps'"),
    ("dt 1e300", _set(["dt"], 1e300), None, "metadata 'dt'"),
    ("negative n_states", _set(["params", "n_states"], -3), None, "params 'n_states'"),
    ("string tol", _set(["params", "tol"], "small"), None, "params 'tol'"),
    ("negative random_state", _set(["params", "random_state"], -1), None, "params 'random_state'"),
    ("newer format", _set(["format_version"], 99), None, "written by a newer hmmr_bullet"),
    ("wrong format", _set(["format"], "other"), None, "not a model file"),
    ("missing fit report", lambda m: m.pop("fit_report"), None, "fit_report"),
    ("float16 arrays", None, lambda a: a.update(means_=a["means_"].astype(np.float16)), "holds float16"),
    ("asymmetric covariance", None, _covars_asym, "not symmetric"),
    ("nan means", None, lambda a: a.update(means_=a["means_"] * np.nan), "NaN or inf"),
    ("missing array", None, lambda a: a.pop("transmat_"), "missing array transmat_"),
    ("extra array", None, lambda a: a.update(extra=np.zeros(3)), "unexpected array 'extra'"),
    ("bad shape", None, lambda a: a.update(transmat_=a["transmat_"][:2]), "has shape"),
    ("not a distribution", None, lambda a: a.update(startprob_=a["startprob_"] * 2), "not a probability"),
]


@pytest.mark.parametrize("case, meta, arrays, message", MODEL_CASES, ids=[c[0] for c in MODEL_CASES])
def test_hostile_model_files(arena, capsys, model_file, case, meta, arrays, message):
    bad = arena / "bad.npz"
    _edit_model(model_file, bad, meta, arrays)
    _hostile(arena, ["reproduce", "--model", str(bad), "--start", "2", "1", "--method", "gmm"], message, capsys)


def test_deeply_nested_metadata(arena, capsys, model_file):
    bad = arena / "deep.npz"
    _edit_model(model_file, bad, None, None)
    with np.load(bad) as z:
        a = {k: z[k] for k in z.files}
    a["metadata"] = np.array("[" * 100_000 + "]" * 100_000)
    np.savez(bad, **a)
    _hostile(arena, ["reproduce", "--model", str(bad), "--start", "2", "1"], "not valid JSON", capsys)


@pytest.mark.parametrize("case, data, message", [
    ("text", b"not a model", "not a model file"),
    ("npy", _npy_header((3,)) + b"\0" * 24, "an .npy array, not an .npz archive"),
    ("member not npy", _npz_raw({"metadata.npy": b"{}"}), "not an .npy array"),
    ("declares too much", _npz_raw({"means_.npy": _npy_header((10**9, 4))}), "budget"),
], ids=["text", "npy", "member not npy", "declares too much"])
def test_files_that_are_not_models(arena, capsys, case, data, message):
    bad = arena / "bad.npz"
    bad.write_bytes(data)
    _hostile(arena, ["sim", "--model", str(bad), "--start", "2", "1"], message, capsys)


# ------------------------------------------------------------------ command-line flags
FLAG_CASES = [  # (case id, argv (model file as {model}), message)
    ("compare seeds 0", ["compare", "v_shape", "--seeds", "0"], "--seeds: expected an integer in [1, 10000]"),
    ("compare seeds -1", ["compare", "v_shape", "--seeds", "-1"], "--seeds: expected an integer"),
    ("compare seed overflow", ["compare", "v_shape", "--seed", str(2**32 - 1), "--seeds", "2"],
     "the last seed would be 4294967296; seeds go up to 4294967295"),
    ("reproduce seed -1", ["reproduce", "v_shape", "--seed", "-1"], "--seed: expected an integer in [0,"),
    ("out empty", ["reproduce", "v_shape", "--out", ""], "--out: expected a path, got ''"),  # not the default
    ("table out blank", ["table", "--out", "  "], "--out: expected a path, got '  '"),
    ("video empty", ["sim", "v_shape", "--video", ""], "--video: expected a path, got ''"),
    ("bag empty", ["sim", "v_shape", "--bag", ""], "--bag: expected a path, got ''"),
    ("reproduce seed text", ["reproduce", "v_shape", "--seed", "abc"], "--seed: expected an integer"),
    ("sweep seeds 0", ["sweep", "v_shape", "--seeds", "0"], "--seeds: expected an integer in [1, 10000]"),
    ("steps 1e9", ["reproduce", "--model", "{model}", "--start", "2", "1", "--steps", "1000000000"],
     "--steps: expected an integer in [2, 5000]"),
    ("start huge", ["reproduce", "--model", "{model}", "--start", "1e300", "1"], "--start: expected a number"),
    ("start nan", ["reproduce", "--model", "{model}", "--start", "nan", "1"], "--start: expected a number"),
    ("start dims", ["reproduce", "--model", "{model}", "--start", "2", "1", "3"], "3 coordinates"),
    ("unknown method", ["reproduce", "v_shape", "--method", "nope"], "invalid choice: 'nope'"),
    ("unknown scenario", ["reproduce", "no_such"], "no such scenario"),
    ("table grid huge", ["table", "--grid", "100000"], "--grid: expected an integer in [0, 1000]"),
    ("table workers huge", ["table", "--workers", "100000"], "--workers: expected an integer in [1, 256]"),
    ("table seed overflow", ["table", "--seed", str(2**32 - 1), "--seeds", "2"], "the last seed would be 4294967296"),
    ("table sweep step tiny", ["table", "--scenario", "v_shape", "--sweep-step", "1e-12"],
     "sweep step 1e-12: v_shape.toml [sweep] 3e+12 start points on the line; at most 100,000"),
    ("table sweep step over a side", ["table", "--scenario", "v_shape", "--sweep-step", "0.8"],
     "sweep step 0.8: v_shape.toml [sweep] step: 0.8 puts no start of the line at x <= 1.9"),
    ("table sweep step nan", ["table", "--sweep-step", "nan"], "--sweep-step: expected a number"),
    ("sim rate huge", ["sim", "--model", "{model}", "--start", "2", "1", "--rate", "1e9"], "--rate: expected"),
    ("sim scale tiny", ["sim", "--model", "{model}", "--start", "2", "1", "--scale", "1e-300"], "--scale: expected"),
    ("sim centre huge", ["sim", "--model", "{model}", "--start", "2", "1", "--workspace-centre", "1e300", "0", "0"],
     "--workspace-centre: expected"),
    ("sim size zero", ["sim", "--model", "{model}", "--start", "2", "1", "--workspace-size", "0", "0", "0"],
     "--workspace-size: expected"),
    ("sim robot", ["sim", "v_shape", "--robot", "ur5"], "invalid choice: 'ur5'"),
    ("sim both", ["sim", "v_shape", "--model", "{model}"], "exactly one of a scenario or --model"),
    ("sim neither", ["sim"], "exactly one of a scenario or --model"),
    ("sim start with scenario", ["sim", "v_shape", "--start", "2", "1"], "--start and --steps go with --model"),
    ("sim plane of a 3-D scenario", ["sim", "s_shape", "--plane", "xy"],
     r"--plane xy places a 1-D or 2-D model in the arm's box; s_shape.toml is 3-D"),
    # 3 states: the 40 samples of the demonstrations would not support the default 10 (FitWarning)
    ("fit out is a folder", ["fit", "--demos", "{demos}", "--n-states", "3", "--out", "{arena}"],
     "a folder; give the model's file"),
    ("fit out under a file", ["fit", "--demos", "{demos}", "--n-states", "3", "--out", "{demos}/a.csv/m.npz"],
     "cannot write"),
    ("unknown command", ["fly"], "invalid choice: 'fly'"),
]


@pytest.mark.parametrize("case, argv, message", FLAG_CASES, ids=[c[0] for c in FLAG_CASES])
def test_hostile_flags(arena, capsys, model_file, case, argv, message):
    demos = arena / "demos"
    demos.mkdir()
    (demos / "a.csv").write_bytes(_csv())
    argv = [a.format(model=model_file, demos=demos, arena=arena) for a in argv]
    _hostile(arena, argv, message, capsys)


def test_there_are_more_than_a_hundred_cases():
    n = (len(SCENARIO_CASES) + len(RAW_FILES) + 2 + len(DEMO_CASES) + 1 + 4 + 2 + len(MODEL_CASES) + 1 + 4
         + len(FLAG_CASES))
    assert n >= 100, n


def _bag_case(ros_bags, folder: Path, case: str) -> tuple[list[str], str]:
    """Writes the bag of ``case`` into ``folder``; returns the flags and the expected message."""
    import numpy as np

    flags = ["--topic", "/joint_states", "--robot", "panda"]
    t, q = ros_bags.joint_path(ros_bags.home, ros_bags.left)
    states = "sensor_msgs/msg/JointState"
    if case == "truncated":
        good = ros_bags.write(folder / "whole.bag", "/joint_states", states, [], ros1=True)
        data = good.read_bytes()
        good.unlink()
        (folder / "cut.bag").write_bytes(data[: len(data) // 2])
        return flags, "cut.bag: not a readable ROS bag"
    if case == "not a bag folder":
        (folder / "rec").mkdir()
        (folder / "rec" / "metadata.yaml").write_text("this: [is not a bag")
        return flags, "rec: not a readable ROS bag"
    if case == "no such topic":
        ros_bags.write(folder / "rec", "/joint_states", states, ros_bags.joint_states(t, q))
        return ["--topic", "/tf", "--robot", "panda"], "rec: no topic /tf (topics: /joint_states)"
    if case == "wrong message type":
        String = ros_bags.ros2.types["std_msgs/msg/String"]
        ros_bags.write(folder / "rec", "/joint_states", "std_msgs/msg/String",
                       [(1.0 + k / 50, String(data="x")) for k in range(10)])
        return flags, "/joint_states carries std_msgs/msg/String; expected one of sensor_msgs/JointState"
    if case == "joints not in the URDF":
        ros_bags.write(folder / "rec", "/joint_states", states,
                       ros_bags.joint_states(t, np.zeros((len(t), 2)), names=["a1", "a2"]))
        return flags, f"none of the {len(t)} messages on /joint_states names a joint of Franka Panda"
    if case == "a joint is NaN":
        q = q.copy()
        q[4, 2] = np.nan
        ros_bags.write(folder / "rec", "/joint_states", states, ros_bags.joint_states(t, q))
        return flags, "message 4 on /joint_states: joint panda_joint3 is nan"
    if case == "no positions":
        msgs = ros_bags.joint_states(t, q)
        for _, m in msgs:
            m.position = np.array([], dtype=float)
        ros_bags.write(folder / "rec", "/joint_states", states, msgs)
        return flags, "message 0 on /joint_states: 9 joint names but 0 positions"
    if case == "stamps go backwards":
        msgs = ros_bags.joint_states(t, q)
        (t5, m5), (t6, m6) = msgs[5], msgs[6]
        msgs[5], msgs[6] = (t5, m6), (t6, m5)  # received in order, stamped out of it
        ros_bags.write(folder / "rec", "/joint_states", states, msgs)
        return flags, "message 6 on /joint_states: stamp"
    if case == "too few samples":
        # mid-motion: 3 samples at rest would be an arm that does not move, refused first
        ros_bags.write(folder / "rec", "/joint_states", states, ros_bags.joint_states(t[30:33], q[30:33]))
        return flags, "rec: 3 samples, at least 5 needed"
    raise AssertionError(case)


BAG_CASES = ["truncated", "not a bag folder", "no such topic", "wrong message type", "joints not in the URDF",
             "a joint is NaN", "no positions", "stamps go backwards", "too few samples"]


@pytest.mark.parametrize("case", BAG_CASES)
def test_hostile_bags(arena, capsys, ros_bags, case):
    demos = arena / "bags"
    demos.mkdir()
    flags, message = _bag_case(ros_bags, demos, case)
    _hostile(arena, ["fit", "--demos", str(demos), "--out", str(arena / "out" / "m.npz"), *flags], message, capsys)
    assert not (arena / "out" / "m.npz").exists()


def test_a_file_where_the_output_folder_should_be_is_named(arena, capsys):
    """The OS says "File exists" (or "Not a directory"); the line says which file is in the way."""
    (arena / "afile").write_text("")
    demos = arena / "demos"
    demos.mkdir()
    (demos / "a.csv").write_bytes(_csv())
    _hostile(arena, ["fit", "--demos", str(demos), "--n-states", "3", "--out", str(arena / "afile" / "m.npz")],
             f"cannot write ({arena / 'afile'} is a file, not a folder)", capsys)
    _hostile(arena, ["reproduce", "v_shape", "--method", "gmm", "--out", str(arena / "afile" / "sub")],
             f"cannot write ({arena / 'afile'} is a file, not a folder)", capsys)


def test_an_output_folder_that_is_a_link_to_nothing_is_named(arena, capsys):
    (arena / "gone").symlink_to(arena / "nothing here")
    for out in (arena / "gone", arena / "gone" / "sub"):
        _hostile(arena, ["reproduce", "v_shape", "--method", "gmm", "--out", str(out)],
                 f"{out}: cannot write ({arena / 'gone'} is a broken link, not a folder)", capsys)


def test_an_output_name_too_long_for_the_filesystem_is_one_line(arena, capsys):
    """A traceback (OSError: File name too long) from the output folder's lock; and a file name
    of 249 characters, legal, was refused: the temporary file's name beside it was too long."""
    long = arena / ("a" * 300)
    _hostile(arena, ["reproduce", "v_shape", "--method", "gmm", "--out", str(long)], "File name too long", capsys)
    from hmmr_bullet.atomic import atomic_write

    assert atomic_write(arena / ("b" * 249), "ok").read_text() == "ok"


def test_a_path_with_a_newline_or_an_escape_is_one_line_that_shows_it(arena, capsys):
    """The path went into the error line as it was: a newline made two lines, and an ESC
    sequence in a file name coloured the terminal."""
    for name, shown in (("no\nsuch", "no\\nsuch"), ("d\x1b[31mred", "d\\x1b[31mred")):
        _hostile(arena, ["fit", "--demos", str(arena / name), "--out", str(arena / "m.npz")], shown, capsys)


def test_an_output_path_that_is_a_file_is_named(arena, capsys):
    (arena / "afile").write_text("")
    _hostile(arena, ["reproduce", "v_shape", "--method", "gmm", "--out", str(arena / "afile")],
             f"cannot write ({arena / 'afile'} is a file, not a folder)", capsys)
