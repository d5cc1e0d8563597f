"""The paper's experiments, one command each: ``lorm experiment run NAME``.

================================  ==============================  =====================================
experiment                        paper                           compares
================================  ==============================  =====================================
fig7-reward-weights               Fig. 7                          w_I/w_T = 0.60/0.40, 0.62/0.38, 0.65/0.35
fig8-l-max                        Fig. 8                          L_max = 0.01, 0.02, 0.03 m
fig9-rsi-fsi                      Fig. 9                          random vs fixed start states
table4-symmetry                   Table 4, Figs. 10, 12(a)        no / reference / reference + state-action
fig11-tracking-symmetry           Figs. 11, 12(b)                 tracking 0.313, 0.156 m/s, with/without
table5-noise                      Table 5                         training noise 0 / 0.01
tables7-9-robustness              Tables 7-9, Figs. 15-22         terrains and pushes
tables8-9-own-condition           Tables 8-10, Figs. 17-22        each trained on its test condition
straightness-heading-band         Fig. 13                         Eq. 22's heading band 20 / 10 deg
================================  ==============================  =====================================

See :mod:`lorm.experiments.registry` for every setting and :mod:`lorm.experiments.runner` for the
output folder and the statistics over training seeds; :mod:`lorm.experiments.distributed` runs an
experiment on a Ray cluster (``--backend ray``); :mod:`lorm.experiments.claims` holds the paper's
claims and the verdict rule, and :mod:`lorm.experiments.report` writes docs/REPRODUCTION.md from
the results files; :mod:`lorm.experiments.plan` states the runs of a grid and their time before
``lorm experiment run all`` starts them. Results measured here are in docs/RESULTS.md.
"""

from lorm.experiments.registry import EXPERIMENTS, Condition, Experiment, Variant
from lorm.experiments.runner import get_experiment, run_experiment

__all__ = ["EXPERIMENTS", "Condition", "Experiment", "Variant", "get_experiment", "run_experiment"]
