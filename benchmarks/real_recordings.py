"""Issue 21 reproduction: real-shaped recordings whose reproduction runs away (a fix must make every case
below end inside the demonstrations' box; run it before and after).

Data: two types of a V in the vertical y-z plane of 3-D space (metres): both arms leave a
common start at (0.5, 0, 0.3) and end 0.1 m to the left / right and 0.2 m up; 150 samples at
100 Hz, 15 % rest at each end, smoothstep timing with a little time jitter, 3 mm iid noise on
y and z; x (the out-of-plane axis) EXACTLY constant within each recording, offset per
recording (OFFSET below). 4 recordings per type. Fit: TrajectoryModel(10, random_state=seed)
.fit(positions, dt, labels=...) (Savitzky-Golay velocities, as `hmmr-bullet fit`).
Starts: the demonstrated start, 3 cm beside it in y (+/-), 3 cm along the held axis, 3 cm below.

    .venv/bin/python benchmarks/real_recordings.py            # API: the diverging cases below
    .venv/bin/python benchmarks/real_recordings.py --cli DIR  # the same through hmmr-bullet fit / reproduce

Cases (all measured on HEAD 1166526):
  A  offset "none" (x identical in every recording), seed 0: +/-3 cm in y -> hundreds of metres
     (the y-z part of this data diverges in 2-D as well);
  B  offset "same_type" (+3 mm for one type, -3 mm for the other), seed 5: +3 cm on the held
     axis -> 5 m; seed 0 (B0): every start, the demonstrated one included, ends 0.3-1.3 m beyond;
  C  C500: same_type at 500 Hz, seed 3 (6 m); C20: offset N(0, 3 mm) per recording (the issue's
     wording) at 20 Hz, seed 7 (14 m). At 100 Hz with N(0, 3 mm) offsets (the lead's try) no seed
     of 0-9 leaves the demonstrations by more than one box side.
"""
from __future__ import annotations

import argparse
import logging
import subprocess
import sys
from pathlib import Path

import numpy as np

logging.getLogger("hmmlearn").setLevel(logging.ERROR)  # the fit report states convergence

HZ, SECONDS, PER_TYPE, REST, NOISE = 100.0, 1.5, 4, 0.15, 0.003
ORIGIN = np.array([0.5, 0.0, 0.3])
ENDS = [np.array([0.0, -0.10, 0.20]), np.array([0.0, 0.10, 0.20])]


def recordings(seed: int, offset: str = "normal", hz: float = HZ, units: float = 1.0):
    """(positions list of (T, 3), labels, dt, demonstrated start) in metres * units."""
    rng = np.random.default_rng(seed)
    T = int(round(SECONDS * hz))
    n0 = int(round(REST * T))
    u = np.linspace(0.0, 1.0, T - 2 * n0)
    prof = np.concatenate([np.zeros(n0), u * u * (3 - 2 * u), np.ones(n0)])
    grid = np.linspace(0, 1, T)
    pos, labels = [], []
    for k in range(2):
        for r in range(PER_TYPE):
            s = np.clip(np.interp(grid - rng.normal(0, 0.02), grid, prof), 0, 1)
            a = ORIGIN[None] + ENDS[k][None] * s[:, None]
            a[:, 1] += rng.normal(0, NOISE, T)
            a[:, 2] += rng.normal(0, NOISE, T)
            off = {"normal": lambda: rng.normal(0, 0.003), "same_type": lambda: 0.003 * (1 if k == 0 else -1),
                   "alternating": lambda: 0.003 * (1 if r % 2 == 0 else -1), "none": lambda: 0.0}[offset]()
            a[:, 0] = ORIGIN[0] + off  # exactly constant within the recording
            pos.append(a * units)
            labels.append(k)
    return pos, np.array(labels), 1.0 / hz, ORIGIN * units


def starts(s0: np.ndarray, units: float = 1.0) -> dict[str, np.ndarray]:
    d = 0.03 * units
    return {"on": s0, "+3cm_y": s0 + [0, d, 0], "-3cm_y": s0 - [0, d, 0], "+3cm_held": s0 + [d, 0, 0],
            "-3cm_z": s0 - [0, 0, d]}


CASES = [("A", "none", 0, 100.0), ("B", "same_type", 5, 100.0), ("B0", "same_type", 0, 100.0),
         ("C500", "same_type", 3, 500.0), ("C20", "normal", 7, 20.0)]


def api():
    from hmmr_bullet.core.activation import METHODS
    from hmmr_bullet.core.model import TrajectoryModel

    for name, offset, seed, hz in CASES:
        pos, labels, dt, s0 = recordings(seed, offset, hz)
        m = TrajectoryModel(10, random_state=seed).fit(pos, dt, labels=labels)
        S = starts(s0)
        X = np.array(list(S.values()))
        lo, hi = np.vstack(pos).min(0), np.vstack(pos).max(0)
        ev = min(np.linalg.eigvalsh(c)[0] for c in m.covars_)
        print(f"case {name}: offset={offset} seed={seed} {hz:g} Hz; fit {m.fit_report_.stopped}, "
              f"{m.fit_report_.n_states_kept}/10 kept, smallest covariance eigenvalue {ev:.2g}")
        for meth in METHODS:
            r = m.reproduce(X, method=meth, engine="numpy", record_h=False)
            far = np.maximum(0, np.maximum(lo - r.x[:, -1], r.x[:, -1] - hi)).max(1)
            bad = [f"{n}: {np.round(r.x[i, -1], 2).tolist()}" for i, n in enumerate(S) if far[i] > 0.2]
            if bad:
                print(f"   {meth:16s} fallback_steps={r.fallback_steps.tolist()}  final beyond the data: "
                      + "; ".join(bad))


def cli(out: Path, case: str = "A"):
    name, offset, seed, hz = next(c for c in CASES if c[0] == case)
    pos, labels, dt, s0 = recordings(seed, offset, hz)
    demos = out / f"demos_{name}"
    demos.mkdir(parents=True, exist_ok=True)
    for i, (p, k) in enumerate(zip(pos, labels)):
        t = np.arange(len(p)) * dt
        rows = "\n".join(f"{ti:.6f},{x:.9f},{y:.9f},{z:.9f},{'left' if k == 0 else 'right'}"
                         for ti, (x, y, z) in zip(t, p))
        (demos / f"rec{i}.csv").write_text("t,x,y,z,type\n" + rows + "\n")
    exe = Path(sys.executable).parent / "hmmr-bullet"
    model = out / f"m_{name}.npz"
    subprocess.run([str(exe), "fit", "--demos", str(demos), "--out", str(model), "--seed", str(seed)], check=True)
    for sn, sp in starts(s0).items():
        o = out / f"rep_{name}_{sn}"
        res = subprocess.run([str(exe), "reproduce", "--model", str(model), "--start", *map(str, sp), "--out", str(o),
                              "--method", "hmmr", "--method", "calinon"], capture_output=True, text=True)
        print(f"--- start {sn} exit {res.returncode}:", res.stdout.strip().splitlines()[-3:], res.stderr.strip()[-200:])


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--cli", type=Path)
    ap.add_argument("--case", default="A")
    a = ap.parse_args()
    cli(a.cli, a.case) if a.cli else api()
