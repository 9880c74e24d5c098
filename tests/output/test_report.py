"""REPORT.md's sections say the numbers of the run they describe."""

import dataclasses

from hmmr_bullet.output.report import render_report


def _only(res, methods, scenarios=None):
    """``res`` as if the table had run ``methods`` (and ``scenarios``) only."""
    names = scenarios or [sc.name for sc in res.scenarios]
    def keep(rows):
        return [r for r in rows if r["method"] in methods and r.get("scenario", names[0]) in names]

    return dataclasses.replace(res, config=dataclasses.replace(res.config, methods=tuple(methods)),
                               scenarios=[sc for sc in res.scenarios if sc.name in names], rows=keep(res.rows),
                               sweep=keep(res.sweep), decision=keep(res.decision), sim=keep(res.sim),
                               sweep_types={k: {m: v for m, v in d.items() if m in methods}
                                            for k, d in res.sweep_types.items() if k in names},
                               fits=[f for f in res.fits if f["scenario"] in names], maps={}, first={},
                               crossings=[], sim_runs=[], perturbation=[], pushes={})


def test_every_table_of_the_report_ends_at_a_blank_line(small_run, tmp_path):
    """Without a method to divide by calinon's, the Table 1 figure and the biased starts' line
    followed the table at once: GitHub's Markdown read them as rows of it."""
    res, _ = small_run
    for methods in (("gmm", "calinon", "hmmr", "bcf"), ("hmmr",), ("calinon",)):
        lines = render_report(_only(res, methods), tmp_path, {}).splitlines()
        for a, b in zip(lines, lines[1:]):
            assert not (a.startswith("|") and b.strip() and not b.startswith("|")), (methods, a, b)
    text = render_report(_only(res, ("hmmr",)), tmp_path, {})
    assert ("- **Table 1 (Baxter, s_shape, unbiased start):** needs calinon and hmmr run on the robot from the "
            "unbiased start, which this table did not run: **not testable**.") in text
    # every claim whose scenario ran says so when its methods did not, the crossing as the switch points
    for lead in ("**V switch point, calinon (paper 1.62):** needs calinon", "**V switch point, order",
                 "**V, left-biased starts (Fig. 10):** needs hmmr and calinon",
                 "**Overcommitting (Fig. 5, s_shape):** needs calinon and hmmr", "**m-shape (m_shape):** needs"):
        assert f"- {lead}" in text, lead


def test_a_report_that_tests_no_claim_says_so(small_run, tmp_path):
    """Without the paper's experiments (here: v_shape with its [experiments] all off) the
    section held its heading alone."""
    res, _ = small_run
    res = _only(res, ("bcf",), ["v_shape"])
    off = {f.name: False for f in dataclasses.fields(res.scenarios[0].experiments)}
    res = dataclasses.replace(res, scenarios=[dataclasses.replace(sc, experiments=dataclasses.replace(
        sc.experiments, **off)) for sc in res.scenarios])
    text = render_report(res, tmp_path, {})
    section = text.split("## Where we agree with the paper, and where we do not\n")[1].split("\n## ")[0]
    assert section.strip().startswith("No claim of the paper was tested: they need the paper's scenarios")


def test_a_small_table_reports_decision_accuracy_with_its_numbers(tmp_path):
    """2 seeds of v_shape: the section, its table and the verdicts come from the run's rows."""
    from hmmr_bullet.experiments.decision import summarise_decision
    from hmmr_bullet.experiments.table import TableConfig, run_table
    from hmmr_bullet.output.report import render_report, render_verdicts

    cfg = TableConfig(scenarios=("v_shape",), methods=("calinon", "hmmr"), seeds=(0, 1), sweep_seeds=2, grid=0,
                      sweep_step=0.05, sim="off")
    res = run_table(cfg, progress=False)
    assert {r["seed"] for r in res.decision} == {0, 1} and len(res.decision) == 4
    text = render_report(res, tmp_path, {})
    section = text.split("#### Decision accuracy (v_shape)\n")[1].split("\n## ")[0]
    assert "from x <= 1.9 `left`, from x >= 2.1 `right`" in section and "(9 + 9 per seed)" in section
    assert "pooled over 2 seeds" in section
    for r in summarise_decision(res.decision, res.sweep, "v_shape", cfg.methods):
        line = next(x for x in section.splitlines() if x.startswith(f"| `{r['method']}` |"))
        cells = [c.strip() for c in line.strip("|").split("|")]
        assert cells[1] == f"{r['accuracy']:.3f} [{r['ci_low']:.3f}–{r['ci_high']:.3f}]"
        low = sum(d["low_correct"] for d in res.decision if d["method"] == r["method"])
        assert cells[2] == f"{low}/18"
        ids = r["never_split"].split()
        assert cells[4] == ("0" if not ids else f"{len(ids)} (seed{'s' if len(ids) > 1 else ''} {', '.join(ids)})")
        assert cells[5].startswith(f"{r['switch_median']:.3f} [")
        assert 0.0 <= r["accuracy"] <= 1.0 and "nan" not in line
    verdicts = render_verdicts(res)
    assert any(v.startswith("**V switch point, hmmr (paper 1.94):**") and v.endswith("**not testable**.")
               for v in verdicts)  # 2 seeds: too few to compare
    assert any(v.startswith("**V, left-biased starts (Fig. 10):**") and "each of 2 seeds" in v for v in verdicts)


def test_the_seeds_that_never_split_read_as_seeds_not_as_a_count():
    """``0`` in never_split is seed 0: the cell said ``1: 0``, which reads as a count of none."""
    from hmmr_bullet.output.report import _never_split

    assert (_never_split(""), _never_split("0"), _never_split("3 7")) == ("0", "1 (seed 0)", "2 (seeds 3, 7)")
