"""The paper's numbers we compare with, in one place (Table 1; section 4.3)."""

#: Table 1: end-effector RMS error (m) on the S-shape task, Baxter
TABLE1_M = {"calinon": 0.01371, "hmmr": 0.01368}
#: section 4.3: start x where the produced V type changes
SWITCH_AT = {"hmmr": 1.94, "calinon": 1.62}


def switch_points_for(sc) -> dict[str, float]:
    """The paper's switch points to show with a scenario's sweep: :data:`SWITCH_AT` where its
    ``[experiments]`` table sets ``paper_switch_point``, else none."""
    return SWITCH_AT if sc.experiments.paper_switch_point else {}
