"""Check a model of your own recordings before a robot runs it: bounded paths, and the type
you expect from starts on the demonstrations and 3 cm off them.

    python examples/your_data_check.py [OUT]      (default OUT: results/example_your_data)

The "recordings" here are generated (hmmr_bullet.data.recordings) as a stand-in for yours,
shaped like a real arm's: two types of a V drawn in a vertical plane of 3-D space, the third
axis held exactly constant within each recording (a few mm apart between the two types),
rest at both ends, 3 mm of noise, quantised to 1 mm; in metres or millimetres, near the
origin or 10 m from it, at 20, 100 or 500 Hz. Each case is written as CSV files (columns t,
x, y, z, type), fitted as ``hmmr-bullet fit --demos DIR --out model.npz`` does and reproduced
as ``hmmr-bullet reproduce --model model.npz --start ...`` does, with every method. A path
is *bounded* if it stays inside the demonstrations' bounding box grown by BOUND_GROWTH times
its largest side; from a start along one type's beginning it *follows the type* if it ends
within 3 cm (in the V's plane) of that type's end. With your own data, take your files for
the folder, starts where your robot will be placed, and the end you expect from each.
"""

import csv
import sys
from pathlib import Path

import numpy as np

from hmmr_bullet.core.activation import METHODS
from hmmr_bullet.core.controller import BOUND_GROWTH
from hmmr_bullet.data.recordings import OFF, RecordingOptions, layout, recordings
from hmmr_bullet.experiments.fit import FitRequest, fit_files
from hmmr_bullet.experiments.reproduce import ModelRequest, run_model
from hmmr_bullet.output.runs import write_model

FAR = (10.0, 10.0, 10.0)  # m
BASE = dict(quantum=0.001, offset_by_type=True, seed=0)
CASES = {
    "metres-100Hz": RecordingOptions(**BASE),
    "millimetres-100Hz": RecordingOptions(**BASE, units="mm"),
    "metres-20Hz-10m-away": RecordingOptions(**BASE, rate=20.0, origin=FAR),
    "millimetres-500Hz-10m-away": RecordingOptions(**BASE, rate=500.0, units="mm", origin=FAR),
}
END_TOL = 0.03  # m: the two ends are 20 cm apart
# gmm has no notion of type, and hmmr_eq3 (the printed Eq. 3) stalls near state centres: both
# are checked for bounds only
TYPE_METHODS = tuple(m for m in METHODS if m not in ("gmm", "hmmr_eq3"))


def write_csvs(folder: Path, options: RecordingOptions) -> None:
    """One CSV per recording, as a logger would export them."""
    d = recordings(options)
    folder.mkdir(parents=True, exist_ok=True)
    for n, (x, k) in enumerate(zip(d.positions, d.labels)):
        with open(folder / f"rec{n}.csv", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["t", *d.columns, "type"])
            w.writerows([repr(i * d.dt), *map(repr, p.tolist()), d.type_names[k]] for i, p in enumerate(x))


def check(name: str, options: RecordingOptions, out: Path) -> tuple[int, int, int, int]:
    """Fit one case from its files and reproduce from its starts; print a line per method.
    Returns (paths bounded, paths, type followed, type expected)."""
    folder = out / name
    write_csvs(folder / "demos", options)
    fit = fit_files(FitRequest(str(folder / "demos"), n_states=10, seed=0))
    model_file = write_model(fit, folder / "model.npz")
    report, columns = fit.model.fit_report_, fit.demos.columns
    held = ", ".join(report.held(columns)) or "none"
    print(f"{name}: {len(fit.demos.positions)} recordings at dt = {fit.demos.dt:g} s, EM {report.stopped}, "
          f"{report.n_states_kept}/10 states kept; held (barely moving) directions: {held}")

    lay = layout(options)
    kinds = lay.type_starts(OFF)  # {"on" | "in_plane" | "out_of_plane": (starts, expected type)}
    starts = np.concatenate([s for s, _ in kinds.values()] + [lay.around_start(OFF)])
    res = run_model(ModelRequest(str(model_file), starts=tuple(map(tuple, starts.tolist()))), METHODS,
                    record_h=False)

    pos = np.vstack(fit.demos.positions)
    lo, hi = pos.min(0), pos.max(0)
    grow = BOUND_GROWTH * (hi - lo).max()
    plane = list(lay.plane_axes)
    totals = np.zeros(4, int)
    for method, roll in res.rollouts.items():
        inside = ((roll.x >= lo - grow) & (roll.x <= hi + grow)).all(axis=(1, 2))
        line = f"  {method:16s} bounded {inside.sum():2d}/{len(inside)}"
        totals[:2] += inside.sum(), len(inside)
        if method in TYPE_METHODS:
            i = 0
            for kind, (s, types) in kinds.items():
                final = roll.x[i:i + len(s), -1][:, plane]
                i += len(s)
                ok = np.linalg.norm(final - lay.ends[types][:, plane], axis=1) / lay.scale < END_TOL
                line += f"  {kind} {ok.sum():2d}/{len(ok)}"
                totals[2:] += ok.sum(), len(ok)
        else:
            line += "  (no type claimed)"
        print(line + f"  fallback steps {int(roll.fallback_steps.sum())}")
    return tuple(int(v) for v in totals)


out = Path(sys.argv[1] if len(sys.argv) > 1 else "results/example_your_data")
total = np.zeros(4, int)
for name, options in CASES.items():
    total += check(name, options, out)
bounded, paths, followed, expected = total
verdict = f"all {paths} paths bounded" if bounded == paths else f"{paths - bounded} of {paths} paths left the bound"
print(f"your-data check, {len(CASES)} cases x {len(METHODS)} methods: {verdict}; "
      f"type followed from {followed}/{expected} starts along a type ({', '.join(TYPE_METHODS)})")
