"""What the commands print: plain-text tables and the column specs of each one.

A spec is a tuple of (row key, header, format) triples.
"""

from __future__ import annotations

from typing import Sequence


def format_table(rows: list[dict], columns: Sequence[tuple[str, str, str]]) -> str:
    """A plain-text table; ``columns`` are (key, header, format) triples. Every row holds every
    key (None prints ``-``): a key no row holds is a ``KeyError``, so a column renamed where
    the rows are made cannot print as ``-`` in silence."""
    def cell(v, fmt):
        if v is None:
            return "-"
        if isinstance(v, bool):
            return "yes" if v else "no"
        return format(v, fmt) if fmt else str(v)
    body = [[cell(r[k], f) for k, _, f in columns] for r in rows]
    heads = [h for _, h, _ in columns]
    widths = [max(len(h), *(len(b[i]) for b in body)) if body else len(h) for i, h in enumerate(heads)]
    line = lambda cells: "  ".join(c.rjust(w) if i > 1 else c.ljust(w) for i, (c, w) in enumerate(zip(cells, widths)))
    return "\n".join([line(heads), line(["-" * w for w in widths])] + [line(b) for b in body])


REPRODUCE_TABLE = (("start", "start", ""), ("method", "method", ""), ("intended", "intended", ""),
                   ("followed", "followed", ""), ("switched", "switched", ""), ("decision_time", "decide", "d"),
                   ("m1", "M1", ".3f"), ("m2", "M2", ".3f"), ("completion", "end err", ".3f"),
                   ("fallback_steps", "fallback", "d"), ("bound_steps", "bounded", "d"), ("success", "success", ""))


MODEL_TABLE = (("method", "method", ""), ("type", "type produced", ""), ("final", "final point", ""),
               ("off_states", "from states (sd)", ".1f"), ("steps", "steps", "d"),
               ("fallback_steps", "fallback", "d"), ("bound_steps", "bounded", "d"))


SUMMARY_TABLE = (("start", "start", ""), ("method", "method", ""), ("intended", "intended", ""),
                 ("success_rate", "success", ".2f"), ("switch_rate", "switched", ".2f"), ("followed", "followed", ""),
                 ("decision_median", "decide (median)", ".1f"), ("m1_mean", "M1", ".3f"), ("m2_mean", "M2", ".3f"),
                 ("completion_mean", "end err", ".3f"))


SIM_TABLE = (("start", "start", ""), ("method", "method", ""), ("loop", "loop", ""), ("followed", "followed", ""),
             ("rms_expected_m", "RMS vs expected (m)", ".5f"), ("rms_expected_coord_m", "per coord (m)", ".5f"),
             ("rms_commanded_m", "RMS vs commanded (m)", ".2e"),
             ("max_error_m", "max err (m)", ".4f"), ("ik_failures", "IK fail", "d"), ("outside_box", "outside", "d"),
             ("wall_time_s", "wall (s)", ".2f"))
TABLE1 = (("method", "technique", ""), ("rms_unbiased_m", "unbiased: RMS (m)", ".5f"),
          ("rms_unbiased_coord_m", "per coordinate (m)", ".5f"), ("rms_biased_m", "biased starts (m)", ".5f"),
          ("rms_commanded_m", "tracking RMS (m)", ".2e"), ("ik_failures", "IK fail", "d"),
          ("outside_box", "outside", "d"))
SWEEP_TABLE = (("method", "method", ""), ("median", "switch at (median)", ".3f"), ("q25", "25 %", ".3f"),
               ("q75", "75 %", ".3f"), ("n_split", "seeds with a switch", "d"), ("clean", "single change", "d"))
ROBOTS_TABLE = (("name", "robot", ""), ("title", "arm", ""), ("joints", "joints", "d"), ("ee", "end effector", ""),
                ("box", "default workspace box (m, base frame)", ""), ("urdf", "URDF", ""))
