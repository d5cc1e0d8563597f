"""Visualisation: paper-figure plots (:mod:`lorm.viz.plots`) and offscreen video
(:mod:`lorm.viz.video`).

Only the plots are imported here; import :mod:`lorm.viz.video` explicitly, because importing it
sets ``MUJOCO_GL`` (default ``egl``) and imports mujoco.
"""

from lorm.viz.plots import (
    plot_ankles,
    plot_position_orientation,
    plot_push_response,
    plot_reference_cycle,
    plot_speed,
    plot_step_responses,
    push_windows,
    write_all_plots,
)

__all__ = [
    "plot_ankles",
    "plot_position_orientation",
    "plot_push_response",
    "plot_reference_cycle",
    "plot_speed",
    "plot_step_responses",
    "push_windows",
    "write_all_plots",
]
