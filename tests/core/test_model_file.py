"""TrajectoryModel.save / load: identical predictions after a round trip, clear errors."""

import io
import json
import re

import numpy as np
import pytest

from hmmr_bullet import ModelError, Scenario, TrajectoryModel
from hmmr_bullet import METHODS
from hmmr_bullet.experiments.reproduce import fit_scenario, scenario_rollout
from hmmr_bullet.core.model import HYPER_PARAMETERS
from hmmr_bullet.core.model_file import FORMAT_NAME, FORMAT_VERSION


@pytest.fixture(scope="module")
def saved(tmp_path_factory, scenario_dir):
    sc = Scenario.load(scenario_dir / "v_shape.toml")
    demos, model = fit_scenario(sc, seed=0)
    path = tmp_path_factory.mktemp("model") / "v.npz"
    assert model.save(path) == path
    return sc, demos, model, path, TrajectoryModel.load(path)


@pytest.mark.parametrize("method", METHODS)
def test_round_trip_reproduces_bit_for_bit(saved, method):
    sc, _, model, _, loaded = saved
    starts = np.array([s.point for s in sc.starts])
    for a, b in ((model.reproduce(starts, method=method), loaded.reproduce(starts, method=method)),
                 (scenario_rollout(sc, model, method), scenario_rollout(sc, loaded, method))):  # the scenario's gains
        np.testing.assert_array_equal(a.x, b.x)
        np.testing.assert_array_equal(a.xdot, b.xdot)
        np.testing.assert_array_equal(a.h, b.h)
        np.testing.assert_array_equal(a.fallback_steps, b.fallback_steps)


def test_a_path_from_the_home_folder_is_read_as_a_shell_reads_it(saved, tmp_path, monkeypatch):
    _, _, model, _, _ = saved
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    (tmp_path / "home").mkdir()
    monkeypatch.chdir(tmp_path)  # where a literal "~" folder would go
    assert model.save("~/m.npz") == tmp_path / "home" / "m.npz" and (tmp_path / "home" / "m.npz").is_file()
    assert not (tmp_path / "~").exists()
    np.testing.assert_array_equal(TrajectoryModel.load("~/m.npz").means_, model.means_)
    with pytest.raises(ModelError) as e:  # not ValueError("embedded null byte") from the home lookup
        TrajectoryModel.load("~\x00")
    assert "\n" not in str(e.value)


def test_round_trip_predict_score_and_attributes(saved):
    _, demos, model, _, loaded = saved
    X = np.vstack(demos.features)
    lengths = [len(x) for x in demos.positions]
    np.testing.assert_array_equal(loaded.predict(X, lengths), model.predict(X, lengths))
    assert loaded.score(X, lengths) == model.score(X, lengths)
    for key in ("means_", "covars_", "startprob_", "transmat_", "weights_", "phase_", "state_types_"):
        np.testing.assert_array_equal(getattr(loaded, key), getattr(model, key), err_msg=key)
    for key in (*HYPER_PARAMETERS, "dt_", "n_steps_", "n_dim_", "n_states_", "fit_report_"):
        assert getattr(loaded, key) == getattr(model, key), key
    np.testing.assert_array_equal(loaded.hmm_.means_, model.hmm_.means_)
    np.testing.assert_array_equal(loaded.hmm_.covars_, model.hmm_.covars_)


def test_the_file_is_plain_npz_with_json_metadata(saved):
    _, _, model, path, _ = saved
    with np.load(path, allow_pickle=False) as z:
        meta = json.loads(z["metadata"].item())
        np.testing.assert_array_equal(z["means_"], model.means_)  # user units, readable as they are
        assert z["scaler_std"].shape == (4,)
    assert meta["format"] == FORMAT_NAME and meta["format_version"] == FORMAT_VERSION == 1
    assert meta["params"]["n_states"] == model.n_states and meta["n_dim"] == 2
    assert meta["fit_report"]["n_iter"] == model.fit_report_.n_iter and meta["package_version"]
    assert not list(path.parent.glob(".*.tmp"))  # written through a temporary file, renamed


def test_a_model_without_labels_round_trips(tmp_path):
    rng = np.random.default_rng(3)
    t = np.linspace(0, 1, 40)[:, None]
    demos = [np.hstack([t, np.sin(3 * t)]) + rng.normal(0, 0.01, (40, 2)) for _ in range(3)]
    model = TrajectoryModel(4, random_state=0).fit(demos, dt=0.02)
    model.save(tmp_path / "m.npz")
    loaded = TrajectoryModel.load(tmp_path / "m.npz")
    assert model.state_types_ is None and loaded.state_types_ is None
    with np.load(tmp_path / "m.npz") as z:
        assert "state_types_" not in z.files
    np.testing.assert_array_equal(loaded.reproduce(demos[0][0], method="bcf").x,
                                  model.reproduce(demos[0][0], method="bcf").x)


def test_a_file_saved_before_the_bound_loads_unbounded(saved, tmp_path):
    # no bounds_ array and a fit report without held_directions: the format of earlier versions
    _, _, model, path, loaded = saved
    a, m = _contents(path)
    report = {k: v for k, v in m["fit_report"].items() if k != "held_directions"}
    _rewrite(path, tmp_path / "old.npz", drop=("bounds_",), meta={"fit_report": report})
    old = TrajectoryModel.load(tmp_path / "old.npz")
    assert old.bounds_ is None and old.fit_report_.held_directions == []
    np.testing.assert_array_equal(loaded.bounds_, model.bounds_)
    np.testing.assert_array_equal(a["bounds_"], model.bounds_)


def test_saving_an_unfitted_model_is_an_error(tmp_path):
    with pytest.raises(ModelError, match="not fitted yet"):
        TrajectoryModel(4).save(tmp_path / "m.npz")
    assert not (tmp_path / "m.npz").exists()


def _contents(path):
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    return arrays, json.loads(arrays.pop("metadata").item())


def _rewrite(src, dst, drop=(), meta=None, **arrays):
    """``src`` with arrays dropped or replaced and metadata keys updated, saved as ``dst``."""
    a, m = _contents(src)
    a = {k: v for k, v in {**a, **arrays}.items() if k not in drop}
    buf = io.BytesIO()
    np.savez(buf, metadata=np.array(json.dumps({**m, **(meta or {})})), **a)
    dst.write_bytes(buf.getvalue())


def _write_npy(dst, a):
    with dst.open("wb") as f:  # np.save(path) would append .npy to the name
        np.save(f, a)


# each case writes a damaged copy of the saved model: damage(src, dst)
CASES = {
    "random bytes": (lambda src, dst: dst.write_bytes(np.random.default_rng(0).bytes(4000)),
                     r"not a model file \(not a readable \.npz archive: unknown format\)"),
    "truncated": (lambda src, dst: dst.write_bytes(src.read_bytes()[: src.stat().st_size // 2]),
                  r"not a model file \(not a readable \.npz archive"),
    "empty": (lambda src, dst: dst.write_bytes(b""), r"not a model file \(not a readable \.npz archive"),
    "an npy array": (lambda src, dst: _write_npy(dst, np.zeros(3)),
                     r"not a model file \(an \.npy array, not an \.npz archive\)"),
    "no metadata": (lambda src, dst: np.savez(dst, means_=np.zeros(3)), r"not a model file \(no metadata entry\)"),
    "newer format": (lambda src, dst: _rewrite(src, dst, meta={"format_version": 2}),
                     r"written by a newer hmmr_bullet \(format 2\); this version reads format 1$"),
    "other format": (lambda src, dst: _rewrite(src, dst, meta={"format": "sklearn.GMM"}),
                     r"not a model file \(format 'sklearn\.GMM', expected 'hmmr_bullet\.TrajectoryModel'\)"),
    "missing array": (lambda src, dst: _rewrite(src, dst, drop=("transmat_",)), r"missing array transmat_$"),
    "bad shape": (lambda src, dst: _rewrite(src, dst, transmat_=np.eye(3)),
                  r"array 'transmat_' has shape \(3, 3\), expected \(\d+, \d+\)"),
    "dimension": (lambda src, dst: _rewrite(src, dst, meta={"n_dim": 3}),
                  r"array 'means_' has shape \(\d+, 4\), expected \(\d+, 6\)"),
    "nan": (lambda src, dst: _rewrite(src, dst, hmm_means=np.full_like(_contents(src)[0]["hmm_means"], np.nan)),
            r"array 'hmm_means' contains NaN or inf"),
    "edited means": (lambda src, dst: _rewrite(src, dst, means_=_contents(src)[0]["means_"] + 1.0),
                     r"means_ do not match hmm_means and the scaler"),
    "not probabilities": (lambda src, dst: _rewrite(src, dst, startprob_=2 * _contents(src)[0]["startprob_"]),
                          r"array 'startprob_' is not a probability distribution"),
    "inverted bounds": (lambda src, dst: _rewrite(src, dst, bounds_=_contents(src)[0]["bounds_"][::-1].copy()),
                        r"array 'bounds_': its first row \(lowest per axis\) must not exceed its second"),
    "no hyper-parameters": (lambda src, dst: _rewrite(src, dst, meta={"params": {"n_states": 10}}),
                            r"metadata 'params' must hold n_states, n_iter"),
    "type names without types": (lambda src, dst: _rewrite(src, dst, drop=("state_types_",),
                                                           meta={"type_names": ["a"]}),
                                 r"metadata 'type_names': expected none: the file has no state_types_ array"),
    "state types not shares": (lambda src, dst: _rewrite(src, dst, state_types_=5 * _contents(src)[0]["state_types_"]),
                               r"array 'state_types_' is not a probability distribution"),
    # names trajectory.csv could not hold apart: its columns would overwrite one another
    "repeated names": (lambda src, dst: _rewrite(src, dst, meta={"columns": ["x", "x"]}),
                       r"metadata 'columns': the name 'x' appears twice"),
    "a velocity's name": (lambda src, dst: _rewrite(src, dst, meta={"columns": ["x", "v_x"]}),
                          r"metadata 'columns': 'v_x' would be the velocity column of 'x'"),
    # a sim would take the model for one of unknown units and scale it into the arm's box
    "not a side of Baxter": (lambda src, dst: _rewrite(src, dst, meta={"arm": "middle"}),
                             r"metadata 'arm': expected 'left' or 'right' \(Baxter's side\), got 'middle'"),
    # names the terminal, the CSVs and the figures show
    "escape in a type name": (lambda src, dst: _rewrite(src, dst, meta={"type_names": ["up\x1b[31m", "down"]}),
                              r"metadata 'type_names': the name 'up\\x1b\[31m' holds the control character '\\x1b'"),
    "line break in the frame": (lambda src, dst: _rewrite(src, dst, meta={"frame": "base\u2028x"}),
                                r"metadata 'frame': the name 'base\\u2028x' holds the control character '\\u2028'"),
    "units not metres": (lambda src, dst: _rewrite(src, dst, meta={"units": "mm"}),
                         r"metadata 'units': expected 'm' \(metres and seconds\) or none, got 'mm'"),
    # the value quoted as every message quotes one: its repr, cut to 60 characters
    "a long name": (lambda src, dst: _rewrite(src, dst, meta={"columns": ["x" * 200]}),
                    r"metadata 'columns': expected 2 names of at most 100 characters, got \['x{55}\.\.\.$"),
}


@pytest.mark.parametrize("damage, match", list(CASES.values()), ids=list(CASES))
def test_a_damaged_file_is_one_line_naming_it(saved, tmp_path, damage, match):
    dst = tmp_path / "damaged.npz"
    damage(saved[3], dst)
    with pytest.raises(ModelError, match=f"^{re.escape(str(dst))}: {match}") as e:
        TrajectoryModel.load(dst)
    assert "\n" not in str(e.value)


def test_missing_path_or_a_folder(tmp_path):
    with pytest.raises(ModelError, match=r"nothere\.npz: no such model file"):
        TrajectoryModel.load(tmp_path / "nothere.npz")
    with pytest.raises(ModelError, match=f"^{re.escape(str(tmp_path))}: not a file"):
        TrajectoryModel.load(tmp_path)


@pytest.mark.parametrize("field, value, words", [
    ("n_iter", "garbage", "expected int, got 'garbage'"),
    ("converged", 1, "expected bool, got 1"),
    ("history", [1.0, "x"], "expected a list of float, got [1.0, 'x']"),
    ("restarts", [None, True], "expected a list of float or None, got [None, True]"),
    ("held_directions", [1.0], "expected a list of a list of float, got [1.0]"),
])
def test_a_fit_report_of_the_wrong_types_is_one_line(saved, tmp_path, field, value, words):
    """The report is the file's too: a hand-edited one loaded as garbage (``n_iter='garbage'``)."""
    meta = _contents(saved[3])[1]
    dst = tmp_path / "report.npz"
    _rewrite(saved[3], dst, meta={"fit_report": {**meta["fit_report"], field: value}})
    with pytest.raises(ModelError, match=f"^{re.escape(str(dst))}: metadata 'fit_report' '{field}': "
                                         f"{re.escape(words)}$"):
        TrajectoryModel.load(dst)
    _rewrite(saved[3], dst, meta={"fit_report": {**meta["fit_report"], "log_likelihood": 3}})  # JSON's 3.0
    assert TrajectoryModel.load(dst).fit_report_.log_likelihood == 3
