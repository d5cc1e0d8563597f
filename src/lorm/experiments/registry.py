"""The paper's experiments, one config each: what is trained, how it is evaluated, what is reported.

Every experiment trains each of its variants with the ``fast`` preset from scratch (one run per
training seed), evaluates every final policy with the project's evaluation (1440 control steps,
deterministic actions) under each of its evaluation conditions, and reports a table of metrics
next to the paper's numbers, plus the learning curves the paper's figure shows.

Variants and conditions are overrides of :class:`lorm.envs.config.LormConfig` fields, applied with
:func:`dataclasses.replace`: a run's config is ``LormConfig()`` with :data:`TRAINING_DEFAULTS`, then
the experiment's ``base``, then the variant's overrides; an evaluation condition starts from the
trained config without its training noise and applies its own overrides.

Constants (one table; their sources):

=================  =========================  =================================================
name               value                      source
=================  =========================  =================================================
PAPER_PUSHES       10 N fore-aft / 6 N side,  paper, "External force": 8 control steps in every
                   8 steps every 200          200, "up to 10N from forward and back, or up to
                                              6N from the left or right"
UNEVEN_2CM         2 cm peak to peak, seed 0  paper, "Uneven terrain" (Fig. 17), Table 8; one
                                              heightfield of lorm.terrain, trained and tested
                                              on (as the paper's one Webots world)
TRAINING_DEFAULTS  action noise sigma 0.01    paper, "Noise in training"
ROBUSTNESS_STEPS   2,500,000 env steps        ours: the budget of a Tables 7-9 run
MIN_SEEDS          3 training seeds           the verdict rule (lorm.experiments.claims.RULE):
                                              fewer give "inconclusive"
DEFAULT_SEEDS      0 1 2                      ours: the first MIN_SEEDS seeds, so that a plain
                                              ``lorm experiment run NAME`` gives a verdict
=================  =========================  =================================================

Protocols. Where two experiments test the same claims in two ways, each names its ``protocol``
(how its policies meet the conditions they are tested on) and the report labels their claims
with it. ``tables7-9-robustness`` trains one policy per task on the slope series with the
paper's pushes and tests it everywhere; ``tables8-9-own-condition`` trains each Table 8-9 policy
on the condition it is tested on, as the paper's text suggests it did ("the velocity is limited
to around 0.313 m/s during the training" of the slopes' policy: each environment's policy
trained for it).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from lorm.envs.config import PushConfig, RewardWeights
from lorm.terrain import TerrainConfig

PAPER_PUSHES = PushConfig(force_x=10.0, force_y=6.0)  # "External force": 8 steps every 200
UNEVEN_2CM = TerrainConfig("uneven", amplitude=0.02)  # Table 8's ground
ROBUSTNESS_STEPS = 2_500_000  # env steps per run of the robustness experiments
MIN_SEEDS = 3  # training seeds a verdict needs (lorm.experiments.claims.RULE)
DEFAULT_SEEDS: tuple[int, ...] = tuple(range(MIN_SEEDS))  # lorm experiment run's --seeds
SLOPES_PROTOCOL = "trained on the slope series with pushes, tested everywhere"
OWN_CONDITION_PROTOCOL = "trained on the condition it is tested on"
_OWN_CONDITIONS = ("plain", "uneven 2 cm", "pushes 10/6 N")  # tables8-9-own-condition's tests
# Every training run starts from these env settings, as `lorm train` does: the paper trains with
# Gaussian action noise sigma = 0.01 ("Noise in training").
TRAINING_DEFAULTS: dict = {"action_noise_std": 0.01}


@dataclass(frozen=True)
class Variant:
    """One trained setting: a label and its env-config overrides."""

    label: str
    env: dict[str, Any] = field(default_factory=dict)
    paper: dict[str, float] = field(default_factory=dict)  # the paper's value per table column


@dataclass(frozen=True)
class Condition:
    """One evaluation setting: a label and env-config overrides applied to the trained config."""

    label: str
    env: dict[str, Any] = field(default_factory=dict)


PLAIN = Condition("plain")


@dataclass(frozen=True)
class Experiment:
    name: str
    paper: str  # the table or figure of the paper it reproduces
    question: str  # what it compares, in one sentence
    variants: tuple[Variant, ...]
    base: dict[str, Any] = field(default_factory=dict)  # env overrides shared by every variant
    conditions: tuple[Condition, ...] = (PLAIN,)
    metrics: tuple[str, ...] = ("mean_speed_mps", "relative_deviation")  # table columns
    # Learning curves plotted: columns of progress.csv (lorm.run_folder.PROGRESS_FIELDS).
    curves: tuple[str, ...] = ("ep_rew_mean",)
    total_steps: int = 1_500_000  # env steps per training run
    # Evaluation seeds when none are given (None: lorm.experiments.runner.EVAL_SEEDS); more where
    # the variants differ by less than three episodes can separate.
    eval_seeds: tuple[int, ...] | None = None
    # How the policies meet the conditions they are tested on, where another experiment tests the
    # same claims another way (the report labels their claims with it); "" for the others.
    protocol: str = ""


NO_PUSHES = PushConfig()


def _on(label: str, terrain: TerrainConfig, pushes: PushConfig = NO_PUSHES) -> Condition:
    """An evaluation on ``terrain`` with ``pushes`` (none unless given) instead of the trained ones."""
    return Condition(label, {"terrain": terrain, "pushes": pushes})


# The paper's robustness evaluations (Tables 7-9): slopes of 0.1 rad, the slope series, 2 cm uneven
# ground, and pushes on plain. Also used by bench/evaluate_policies.py.
ROBUSTNESS_CONDITIONS: tuple[Condition, ...] = (
    _on("plain", TerrainConfig("plain")),
    _on("slope-up 0.1", TerrainConfig("slope-up", angle=0.1)),
    _on("slope-down 0.1", TerrainConfig("slope-down", angle=0.1)),
    _on("slopes 0.1", TerrainConfig("slopes", angle=0.1)),
    _on("uneven 2 cm", UNEVEN_2CM),
    _on("pushes 10/6 N", TerrainConfig("plain"), PAPER_PUSHES),
)


def _weights(imitation: float) -> RewardWeights:
    return RewardWeights(imitation=imitation, task=round(1.0 - imitation, 10))


EXPERIMENTS: dict[str, Experiment] = {
    e.name: e
    for e in (
        Experiment(
            name="fig7-reward-weights",
            paper="Fig. 7",
            question="Imitation/task weights w_I/w_T of Eq. 19 (task fast, plain).",
            variants=(
                Variant("w_I=0.60", {"rewards": _weights(0.60)}),
                Variant("w_I=0.62", {"rewards": _weights(0.62)}),
                Variant("w_I=0.65", {"rewards": _weights(0.65)}),
            ),
        ),
        Experiment(
            name="fig8-l-max",
            paper="Fig. 8",
            question="Ceiling L_max of the forward-step reward, Eq. 20 (task fast, plain).",
            variants=(
                Variant("L_max=0.01", {"l_max": 0.01}),
                Variant("L_max=0.02", {"l_max": 0.02}),
                Variant("L_max=0.03", {"l_max": 0.03}),
            ),
            curves=("ep_len_mean", "ep_rew_mean"),
        ),
        Experiment(
            name="fig9-rsi-fsi",
            paper="Fig. 9",
            question="Random (RSI) against fixed (FSI, phase 0) start states (task fast, plain).",
            variants=(Variant("RSI", {"init": "rsi"}), Variant("FSI", {"init": "fsi"})),
            curves=("ep_len_mean", "ep_rew_mean"),
        ),
        Experiment(
            name="table4-symmetry",
            paper="Table 4, Fig. 10, Fig. 12(a)",
            question="Symmetrization in the reference, and in state and action (task fast, plain).",
            variants=(
                Variant("no symmetrization", {"symmetry": "none"}, {"mean_speed_mps": 0.365}),
                Variant("reference", {"symmetry": "reference"}, {"mean_speed_mps": 0.411}),
                Variant(
                    "reference + state & action (paper mirror)",
                    {"symmetry": "reference+state-action", "mirror": "joints"},
                    {"mean_speed_mps": 0.488},
                ),
                Variant(
                    "reference + state & action (exact mirror)",
                    {"symmetry": "reference+state-action", "mirror": "exact"},
                ),
            ),
            metrics=(
                "mean_speed_mps",
                "distance_per_step_m",
                "relative_deviation",
                "max_heading_deviation_deg",
            ),
            curves=("ep_rew_mean", "forward_speed_mps"),
        ),
        Experiment(
            name="fig11-tracking-symmetry",
            paper="Fig. 11, Fig. 12(b)",
            question="Speed tracking at 0.313 and 0.156 m/s with and without symmetrization.",
            base={"task": "track"},
            variants=(
                Variant(
                    "0.313 m/s, no symmetrization", {"target_speed": 0.313, "symmetry": "none"}
                ),
                Variant(
                    "0.313 m/s, symmetrization",
                    {"target_speed": 0.313},
                    {"tracking_accuracy": 0.963, "mean_speed_mps": 0.301},
                ),
                Variant(
                    "0.156 m/s, no symmetrization", {"target_speed": 0.156, "symmetry": "none"}
                ),
                Variant(
                    "0.156 m/s, symmetrization",
                    {"target_speed": 0.156},
                    {"tracking_accuracy": 0.958, "mean_speed_mps": 0.163},
                ),
            ),
            metrics=("tracking_accuracy", "mean_speed_mps"),
            curves=("ep_rew_mean", "forward_speed_mps"),
        ),
        Experiment(
            name="table5-noise",
            paper="Table 5",
            question="Action noise in training (sigma 0 or 0.01), evaluated (a) with the noise and "
            "(b) with the noise and random pushes; max lateral deviation over 1440 steps.",
            variants=(
                Variant(
                    "training without noise",
                    {"action_noise_std": 0.0},
                    {
                        "max_lateral_deviation_m@(a) noise": 0.44,
                        "max_lateral_deviation_m@(b) noise + pushes": 0.70,
                    },
                ),  # fmt: skip
                Variant(
                    "training with noise 0.01",
                    {"action_noise_std": 0.01},
                    {
                        "max_lateral_deviation_m@(a) noise": 0.17,
                        "max_lateral_deviation_m@(b) noise + pushes": 0.31,
                    },
                ),  # fmt: skip
            ),
            conditions=(
                Condition("(a) noise", {"action_noise_std": 0.01}),
                Condition("(b) noise + pushes", {"action_noise_std": 0.01, "pushes": PAPER_PUSHES}),
            ),
            metrics=("max_lateral_deviation_m", "mean_speed_mps", "falls"),
        ),
        Experiment(
            name="tables7-9-robustness",
            paper="Tables 7-9, Figs. 15-22",
            question="One policy per task trained on the slope series with pushes, evaluated on "
            "every terrain and under pushes.",
            base={"terrain": TerrainConfig("slopes"), "pushes": PAPER_PUSHES},
            variants=(
                Variant(
                    "track 0.313 m/s",
                    {"task": "track", "target_speed": 0.313},
                    {"mean_speed_mps@slope-up 0.1": 0.295, "mean_speed_mps@slope-down 0.1": 0.278},
                ),
                Variant(
                    "fast",
                    {"task": "fast"},
                    {"mean_speed_mps@uneven 2 cm": 0.453, "mean_speed_mps@pushes 10/6 N": 0.363},
                ),
            ),
            conditions=ROBUSTNESS_CONDITIONS,
            metrics=(
                "mean_speed_mps",
                "tracking_accuracy",
                "max_lateral_deviation_m",
                "max_heading_deviation_deg",
                "falls",
            ),
            total_steps=ROBUSTNESS_STEPS,
            protocol=SLOPES_PROTOCOL,
        ),
        Experiment(
            name="tables8-9-own-condition",
            paper="Tables 8-10, Figs. 17-22",
            question="Each Table 8-9 policy trained on the condition it is tested on: task fast "
            "and task track 0.313 m/s on 2 cm uneven ground, task fast on plain ground under the "
            "paper's pushes; each evaluated on plain, uneven ground and under the pushes.",
            variants=(
                Variant(
                    "fast, uneven 2 cm",
                    {"task": "fast", "terrain": UNEVEN_2CM},
                    {"mean_speed_mps@uneven 2 cm": 0.453},
                ),
                Variant(
                    "track 0.313 m/s, uneven 2 cm",
                    {"task": "track", "target_speed": 0.313, "terrain": UNEVEN_2CM},
                    {"mean_speed_mps@uneven 2 cm": 0.299, "tracking_accuracy@uneven 2 cm": 0.955},
                ),
                Variant(
                    "fast, pushes 10/6 N",
                    {"task": "fast", "pushes": PAPER_PUSHES},
                    {"mean_speed_mps@pushes 10/6 N": 0.363},
                ),
            ),
            conditions=tuple(c for c in ROBUSTNESS_CONDITIONS if c.label in _OWN_CONDITIONS),
            metrics=(
                "mean_speed_mps",
                "tracking_accuracy",
                "max_lateral_deviation_m",
                "max_heading_deviation_deg",
                "falls",
            ),
            total_steps=ROBUSTNESS_STEPS,  # the budget of tables7-9-robustness
            protocol=OWN_CONDITION_PROTOCOL,
        ),
        Experiment(
            name="straightness-heading-band",
            paper="Fig. 13",
            question="Eq. 22's heading band, 20 deg (the paper) against 10 deg (task fast, plain): "
            "the sideways drift is the heading wandering inside the band (bench/straightness.py).",
            variants=(
                Variant(
                    "band 20 deg",
                    {"heading_penalty_deg": 20.0},
                    {"relative_deviation@plain": 0.014},
                ),
                Variant("band 10 deg", {"heading_penalty_deg": 10.0}),
            ),  # fmt: skip
            metrics=(
                "mean_speed_mps",
                "relative_deviation",
                "max_heading_deviation_deg",
                "falls",
            ),
            eval_seeds=tuple(range(10, 20)),  # ten start phases: the drift changes with the phase
        ),
    )
}
