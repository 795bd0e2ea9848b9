"""The experiment behind ``radarfly paper``: the paper's simulation section, made quantitative.

Three radar layouts (``ridge``: DESIGN.md's hills and five radars; ``shadow``: a corridor whose only way
through is a radar's terrain shadow; ``jacksboro``: a real USGS DEM with four radars on its ridge), each
planned once and flown by the three controllers (the paper's ``lpv-mpc-itasmc``, ``pid``, ``lqr``) under two
conditions - ``nominal`` (the paper's plant) and ``disturbed`` (:data:`radarfly.campaign.compare.DISTURBED`:
wind and gusts through drag, +20 % mass and inertia, sensor noise; several seeds) - each twice: through the
CBF safety filter (the mission as the paper flies it) and without it (the tracking law alone, so tracking is
not confused with the filter's deliberate deviations). A sensitivity run on ``ridge`` applies each disturbance
on its own.

Modules: :mod:`~radarfly.experiments.definitions` (what is flown), :mod:`~radarfly.experiments.run`
(:func:`run_paper`), :mod:`~radarfly.experiments.records` (one :class:`FlightRecord` per flight),
:mod:`~radarfly.experiments.summary` (aggregation), :mod:`~radarfly.experiments.claims` (the paper's claims
as data, thresholds as named constants). The document and its figures are written by
:mod:`radarfly.report.results_md` and :mod:`radarfly.report.paper_figures`.
"""

from radarfly.experiments.claims import Claim, check_claims

# the package's public names: this import list resembles run.py's (`duplicates` pairs them) because both
# name the same definitions; it is a re-export, not a copy of logic
from radarfly.experiments.definitions import (
    CASCADE,
    CONDITIONS,
    CONTROLLERS,
    LAYOUTS,
    QUICK_DURATION_S,
    QUICK_SENSITIVITY,
    SENSITIVITY,
    SENSITIVITY_LAYOUT,
    Layout,
)
from radarfly.experiments.records import FlightRecord, LayoutRun, PaperRun
from radarfly.experiments.run import Feedback, run_paper
from radarfly.experiments.summary import Summary, summarise

__all__ = [
    "CASCADE",
    "CONDITIONS",
    "CONTROLLERS",
    "LAYOUTS",
    "QUICK_DURATION_S",
    "QUICK_SENSITIVITY",
    "SENSITIVITY",
    "SENSITIVITY_LAYOUT",
    "Claim",
    "Feedback",
    "FlightRecord",
    "Layout",
    "LayoutRun",
    "PaperRun",
    "Summary",
    "check_claims",
    "run_paper",
    "summarise",
]
