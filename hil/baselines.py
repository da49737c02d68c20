"""The two baselines a run is compared with, each named by what it is (one word, one meaning):

- ``passive_damper``: the passive damper at its passive coefficient, the plant's own damper
  with ``damper_mode`` passive and c = ``c_passive`` (1600 N.s/m for the paper's car), run
  offline on the same road (``hil-run --compare passive-damper``, the default; the paper's
  Table 3 "passive" row). ``hil-run``'s printed change, ``summary.json``'s ``baseline``, the
  sweep table's ``<metric>_vs_passive_damper_pct`` and the paper report's changes are against
  it.
- ``passive_law``: the passive law on the MR damper, the ECU's ``passive`` controller
  commanding c_passive through the run's damper (``--controller passive``, the MR damper by
  default: its hysteresis and response make it another damper than the passive one). The
  sweep table's ``<metric>_vs_passive_law_pct`` is against the grid's passive-law twin.
"""

from __future__ import annotations

#: The ``--compare`` value of the passive damper baseline.
COMPARE_PASSIVE_DAMPER = "passive-damper"
#: The ``--compare`` values (None: no baseline).
COMPARE_CHOICES = (COMPARE_PASSIVE_DAMPER, "none")
PASSIVE_DAMPER, PASSIVE_LAW = "passive_damper", "passive_law"
#: Each baseline's name and what it is.
BASELINES: dict[str, str] = {
    PASSIVE_DAMPER: "the passive damper at its passive coefficient (damper_mode passive, "
                    "c = c_passive), offline on the same road",
    PASSIVE_LAW: "the passive law (controller passive) on the run's damper, the MR damper "
                 "unless --damper says otherwise",
}
#: How each baseline is labelled in tables and figures.
LABELS: dict[str, str] = {PASSIVE_DAMPER: "passive damper", PASSIVE_LAW: "passive law"}


def change_column(metric: str, baseline: str) -> str:
    """The sweep table's column of ``metric``'s change against ``baseline`` [%]."""
    return f"{metric}_vs_{baseline}_pct"


def controller_label(controller: str) -> str:
    """A controller as a table's column says it: ``passive`` is the passive law."""
    return LABELS[PASSIVE_LAW] if controller == "passive" else controller
