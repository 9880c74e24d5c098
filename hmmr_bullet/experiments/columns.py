"""The columns of every result table, in one place: rows are dicts keyed by these names,
CSV files are written in this order, and tests read them from here."""

from __future__ import annotations

#: the CSV files of a table's set, in the order its report names them
TABLE_CSVS = ("runs.csv", "comparison.csv", "sweep.csv", "decision.csv", "decision_summary.csv", "sim.csv",
              "perturbation.csv", "decision_maps.csv")
#: one reproduction (``reproduce.csv``; a row of :func:`hmmr_bullet.experiments.reproduce.evaluate`)
REPRODUCE_COLUMNS = ("start", "method", "intended", "followed", "switched", "n_switches", "decision_time",
                     "m1", "m2", "m3", "completion", "final_speed", "fallback_steps", "bound_steps", "overcommit",
                     "success")
#: ``compare.csv``: every seed's reproductions
COMPARE_COLUMNS = ("seed",) + REPRODUCE_COLUMNS
#: ``compare_summary.csv``: per start and method over seeds
SUMMARY_COLUMNS = ("start", "method", "intended", "n_seeds", "success_rate", "switch_rate", "followed",
                   "decision_median", "m1_mean", "m2_mean", "completion_mean", "fallback_steps", "bound_steps")
#: ``sweep.csv`` of ``hmmr-bullet sweep``: one switch point per seed and method
SWEEP_COLUMNS = ("seed", "method", "switch_at", "n_changes", "low_type", "high_type")
#: ``sim.csv`` of ``hmmr-bullet sim``: one executed run per start and method
SIM_COLUMNS = ("start", "method", "loop", "control", "pushes", "intended", "followed", "rms_expected_m", "rms_expected_coord_m",
               "rms_commanded_m", "max_error_m", "ik_failures", "outside_box", "bound_steps")

# `hmmr-bullet table` writes the same rows, tagged with their scenario (and seed, variant)
RUN_COLUMNS = ("scenario", "seed", "hmms") + REPRODUCE_COLUMNS
TABLE_SWEEP_COLUMNS = ("scenario",) + SWEEP_COLUMNS
TABLE_SIM_COLUMNS = ("scenario", "seed") + SIM_COLUMNS
MAP_COLUMNS = ("scenario", "method", "x", "y", "type")
#: the metrics of ``comparison.csv``, each as ``<key>_mean`` and ``<key>_std`` over seeds
COMPARISON_KEYS = ("m1", "m2", "m3", "decision_time", "completion", "overcommit")
COMPARISON_COLUMNS = (("scenario", "hmms", "method", "n_runs", "success_rate", "switch_rate", "decided_rate")
                      + tuple(f"{k}_{s}" for k in COMPARISON_KEYS for s in ("mean", "std")))
#: ``perturbation.csv``: per scenario, seed, method and push condition, one pushed run on the
#: impedance arm (:func:`hmmr_bullet.experiments.perturbation.run_perturbation`)
PERTURBATION_COLUMNS = ("scenario", "seed", "method", "loop", "size", "time", "force_n", "push_at_s", "decision_s",
                        "offline_type", "followed", "type_changed", "at_goal", "success", "recovery_s",
                        "peak_speed_mps", "extra_length_m")
#: ``decision.csv``: per scenario with a [sweep] boundary, seed and method, the counted starts
#: of each side that gave the expected type (:func:`hmmr_bullet.experiments.decision.decision_row`)
DECISION_COLUMNS = ("scenario", "seed", "method", "low_correct", "low_starts", "high_correct", "high_starts",
                    "accuracy", "splits", "gap_frames")
#: ``decision_summary.csv``: per scenario and method over the seeds
#: (:func:`hmmr_bullet.experiments.decision.summarise_decision`)
DECISION_SUMMARY_COLUMNS = ("scenario", "method", "n_seeds", "correct", "counted", "accuracy", "ci_low", "ci_high",
                            "never_split", "switch_median", "switch_q25", "switch_q75", "switch_found", "slope",
                            "intercept", "r")
