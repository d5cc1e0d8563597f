"""Evaluation: recorded rollouts (:class:`Rollout`) and the metrics contract computed from them."""

from lorm.evaluation.metrics import (
    METRIC_KEYS,
    aggregate,
    compute_metrics,
    format_table,
    forward_speed,
    heading_deviation_rad,
    start_frame_positions,
    start_frame_velocity,
)
from lorm.evaluation.rollout import Rollout

__all__ = [
    "METRIC_KEYS",
    "Rollout",
    "aggregate",
    "compute_metrics",
    "format_table",
    "forward_speed",
    "heading_deviation_rad",
    "start_frame_positions",
    "start_frame_velocity",
]
