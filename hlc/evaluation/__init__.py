"""Evaluation: seeded episode protocols, success tables with confidence intervals, plots."""

from hlc.evaluation.protocol import EvalProtocol, EvalSampler
from hlc.evaluation.report import HEIGHT_BINS, breakdown, failure_modes, write_report
from hlc.evaluation.stats import wilson_interval

__all__ = [
    "HEIGHT_BINS",
    "EvalProtocol",
    "EvalSampler",
    "breakdown",
    "failure_modes",
    "wilson_interval",
    "write_report",
]
