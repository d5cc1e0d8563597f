"""Every quantitative claim of the paper (Tables 4-10, Figs. 7-14, 20-22), the experiment and
metric that test it, and the rule that gives each a verdict. ``lorm experiment report`` turns
them and the results files into docs/REPRODUCTION.md (:mod:`lorm.experiments.report`).

A claim reads one column (``metric@condition`` of :func:`lorm.experiments.runner.summarize`) of
one experiment's results and is one of:

- ``value``: the paper's number for one variant; ours should be at least as good (``better`` says
  which way), e.g. "0.488 m/s on plain".
- ``order``: the paper's comparison of variants, as pairs (better, worse): e.g. "symmetrization
  in reference and in state & action walks faster than in the reference only".

``scale`` multiplies our values before the comparison (a forward distance from the distance per
step, a speed normalized by the robot's height), and ``paper`` is the paper's number on that
scale. Verdicts: :func:`verdict`; the rule is :data:`RULE`, printed on the page.
"""

from __future__ import annotations

from dataclasses import dataclass

from lorm.experiments.runner import EVAL_STEPS

MIN_SEEDS = 3  # fewer training seeds than this: inconclusive

RULE = (
    f"With fewer than {MIN_SEEDS} training seeds a claim is **inconclusive (n=…)**, whatever the "
    "numbers. Otherwise, with mean m and sample standard deviation s over the training seeds: a "
    "*value* claim (the paper's number p, higher or lower is better) is **reproduced** when ours "
    "is at least as good by more than the spread (m − s ≥ p, or m + s ≤ p when lower is better), "
    "**not reproduced** when it is worse by more than the spread (m + s < p, or m − s > p), and "
    "inconclusive in between. An *order* claim (the paper's variant A better than B, for each "
    "pair it names) is **reproduced** when every pair goes the paper's way by more than the sum "
    "of the two spreads (|m_A − m_B| > s_A + s_B), **not reproduced** when some pair goes the "
    "other way by more than that, and inconclusive otherwise. A claim on another metric than the "
    "falls, measured where some episode of ours fell (the paper's walk there did not), is **not "
    "reproduced (falls)** for a value and **inconclusive (falls)** for an order: a walk cut "
    "short by a fall is not the walk the paper measured. **not run**: no results file has "
    "the experiment, the variant has no finished run, or the results predate the metric."
)


@dataclass(frozen=True)
class Claim:
    """One quantitative claim of the paper and where our results test it."""

    source: str  # the table or figure of the paper
    text: str  # the claim, in a few words
    experiment: str  # the experiment of lorm.experiments.registry
    column: str  # metric@condition, or CURVE@training / CURVE@final
    variants: tuple[str, ...] = ()  # value: (variant,); order: the variants of ``pairs``
    paper: float | None = None  # value: the paper's number, on our ``scale``
    better: str = "higher"  # or "lower"
    pairs: tuple[tuple[str, str], ...] = ()  # order: (better variant, worse variant)
    paper_text: str = ""  # the paper's numbers as it prints them (shown on the page)
    scale: float = 1.0  # our value × scale is compared (e.g. distance per step × 1440 steps)
    unit: str = ""
    note: str = ""

    @property
    def kind(self) -> str:
        return "order" if self.pairs else "value"

    @property
    def all_variants(self) -> tuple[str, ...]:
        if not self.pairs:
            return self.variants
        return tuple(dict.fromkeys(v for pair in self.pairs for v in pair))


def verdict(
    claim: Claim, stats: dict[str, tuple[float | None, float | None, int]], fell: bool = False
) -> str:
    """The verdict of :data:`RULE` for a claim, given ``stats[variant] = (mean, std, n)`` of its
    column (already scaled); a variant missing from ``stats`` or without a mean was not run.
    ``fell``: an episode of one of the claim's variants fell under the claim's condition."""
    if any(stats.get(v) is None or stats[v][0] is None for v in claim.all_variants):
        return "not run"
    n = min(stats[v][2] for v in claim.all_variants)
    if n < MIN_SEEDS:
        return f"inconclusive (n={n})"
    if fell and not claim.column.startswith("falls@"):
        return "not reproduced (falls)" if claim.kind == "value" else "inconclusive (falls)"
    sign = 1.0 if claim.better == "higher" else -1.0
    if claim.kind == "value":
        mean, std, _ = stats[claim.variants[0]]
        margin = sign * (mean - claim.paper)
        if margin >= (std or 0.0):
            return "reproduced"
        return "not reproduced" if margin < -(std or 0.0) else "inconclusive"
    gaps = []
    for better, worse in claim.pairs:
        (m_a, s_a, _), (m_b, s_b, _) = stats[better], stats[worse]
        gaps.append((sign * (m_a - m_b), (s_a or 0.0) + (s_b or 0.0)))
    if all(gap > spread for gap, spread in gaps):
        return "reproduced"
    if any(gap < -spread for gap, spread in gaps):
        return "not reproduced"
    return "inconclusive"


# Variant labels of lorm.experiments.registry used below.
_NONE, _REF = "no symmetrization", "reference"
_PAPER_SYM = "reference + state & action (paper mirror)"
_OURS = "reference + state & action (exact mirror)"  # our default config: every improvement
_T313, _T313N = "0.313 m/s, symmetrization", "0.313 m/s, no symmetrization"
_T156, _T156N = "0.156 m/s, symmetrization", "0.156 m/s, no symmetrization"
_NOISE0, _NOISE1 = "training without noise", "training with noise 0.01"
_RT, _RF = "track 0.313 m/s", "fast"
_A, _B = "(a) noise", "(b) noise + pushes"
_UP, _DOWN, _SLOPES = "slope-up 0.1", "slope-down 0.1", "slopes 0.1"
_UNEVEN, _PUSH = "uneven 2 cm", "pushes 10/6 N"
PAPER_HEIGHT_M = 0.454  # the robot's height the paper's Tables 6-9 divide by


def _normalized(source, text, experiment, column, variant, paper, height, **kw) -> Claim:
    """A speed divided by our robot's height (Tables 6-9: "normalized velocity")."""
    return Claim(source, text, experiment, column, (variant,), paper, scale=1.0 / height,
                 unit="1/s", **kw)  # fmt: skip


def paper_claims(height_m: float) -> tuple[Claim, ...]:
    """The claims, in the paper's order. ``height_m`` is our robot's standing height (``lorm info``),
    which normalizes speeds as the paper's Tables 6-9 do with its 0.454 m."""
    t4, t5, f11, rob = "table4-symmetry", "table5-noise", "fig11-tracking-symmetry", "tables7-9-robustness"  # fmt: skip
    plain = "@plain"
    return (
        # --- Table 4, Fig. 10: symmetrization, task fast on plain -------------------------------
        Claim("Table 4", "no symmetrization: average speed", t4, "mean_speed_mps" + plain,
              (_NONE,), 0.365, unit="m/s"),
        Claim("Table 4", "symmetrization in the reference: average speed", t4,
              "mean_speed_mps" + plain, (_REF,), 0.411, unit="m/s"),
        Claim("Table 4", "symmetrization in reference and state & action: average speed", t4,
              "mean_speed_mps" + plain, (_PAPER_SYM,), 0.488, unit="m/s"),
        Claim("Table 4", "the same: forward distance per time step", t4,
              "distance_per_step_m" + plain, (_PAPER_SYM,), 0.0156, unit="m"),
        Claim("Table 4, Fig. 10", "speed: none < reference < reference + state & action", t4,
              "mean_speed_mps" + plain, pairs=((_PAPER_SYM, _REF), (_REF, _NONE)),
              paper_text="0.365 < 0.411 < 0.488 m/s", unit="m/s"),
        Claim("Table 4", "+34 % speed over no symmetrization", t4, "mean_speed_mps" + plain,
              pairs=((_PAPER_SYM, _NONE),), paper_text="0.488 vs 0.365 m/s (+34 %)", unit="m/s"),
        # --- Fig. 13, "Walking on plains": the full method, task fast ---------------------------
        Claim("Fig. 13", "average speed on plain", t4, "mean_speed_mps" + plain, (_OURS,), 0.488,
              unit="m/s", note="ours: every improvement, with the exact mirror (our default)"),
        Claim("Fig. 13", "forward distance in 1440 time steps", t4, "distance_per_step_m" + plain,
              (_OURS,), 22.48, scale=EVAL_STEPS, unit="m"),
        Claim("Fig. 13", "relative (lateral) deviation", t4, "relative_deviation" + plain,
              (_OURS,), 0.014, better="lower"),
        Claim("Fig. 13", "max heading deviation", t4, "max_heading_deviation_deg" + plain,
              (_OURS,), 16.2, better="lower", unit="deg"),
        Claim("Fig. 13", "relative (lateral) deviation, heading band 20 deg (the paper's)",
              "straightness-heading-band", "relative_deviation" + plain, ("band 20 deg",), 0.014,
              better="lower", note="the row above's config; evaluation seeds 10-19"),
        # --- Table 6: speed normalized by the robot's height ------------------------------------
        _normalized("Table 6", "normalized speed on plain (speed / height)", t4,
                    "mean_speed_mps" + plain, _OURS, 0.488 / PAPER_HEIGHT_M, height_m,
                    paper_text="1.075 1/s (0.488 m/s / 0.454 m)"),
        _normalized("Table 6", "normalized speed at least 2x the rated max of Darwin-OP", t4,
                    "mean_speed_mps" + plain, _OURS, 2 * 0.24 / PAPER_HEIGHT_M, height_m,
                    paper_text="2 × 0.529 1/s (rated 0.24 m/s / 0.454 m)"),
        # --- Fig. 7: reward weights --------------------------------------------------------------
        Claim("Fig. 7(b)", "w_I = 0.62 gives the fastest policy", "fig7-reward-weights",
              "mean_speed_mps" + plain, pairs=(("w_I=0.62", "w_I=0.60"), ("w_I=0.62", "w_I=0.65")),
              paper_text="0.62 best of 0.60, 0.62, 0.65", unit="m/s"),
        Claim("Fig. 7(a)", "w_I = 0.60 trains less efficiently (mean episode reward over "
              "training)", "fig7-reward-weights", "ep_rew_mean@training",
              pairs=(("w_I=0.62", "w_I=0.60"),), paper_text="0.62 above 0.60"),
        # --- Fig. 8: L_max -----------------------------------------------------------------------
        Claim("Fig. 8", "L_max = 0.02 m walks fastest", "fig8-l-max", "mean_speed_mps" + plain,
              pairs=(("L_max=0.02", "L_max=0.01"), ("L_max=0.02", "L_max=0.03")),
              paper_text="0.02 best of 0.01, 0.02, 0.03 m", unit="m/s"),
        Claim("Fig. 8(a)", "L_max > 0.02 m loses balance (mean episode length over training)",
              "fig8-l-max", "ep_len_mean@training", pairs=(("L_max=0.02", "L_max=0.03"),),
              paper_text="0.02 above 0.03", unit="steps"),
        Claim("Fig. 8(b)", "small L_max lowers the reward (mean episode reward over training)",
              "fig8-l-max", "ep_rew_mean@training", pairs=(("L_max=0.02", "L_max=0.01"),),
              paper_text="0.02 above 0.01"),
        # --- Fig. 9: RSI and FSI -----------------------------------------------------------------
        Claim("Fig. 9(a)", "RSI: longer episodes in training than FSI", "fig9-rsi-fsi",
              "ep_len_mean@training", pairs=(("RSI", "FSI"),), paper_text="RSI above FSI",
              unit="steps"),
        Claim("Fig. 9(b)", "RSI: more reward in training than FSI", "fig9-rsi-fsi",
              "ep_rew_mean@training", pairs=(("RSI", "FSI"),), paper_text="RSI above FSI"),
        Claim("Fig. 9", "RSI outperforms FSI (final speed)", "fig9-rsi-fsi",
              "mean_speed_mps" + plain, pairs=(("RSI", "FSI"),), paper_text="RSI above FSI",
              unit="m/s"),
        # --- Fig. 11, Fig. 14: speed tracking ----------------------------------------------------
        Claim("Fig. 11(a)", "tracking 0.313 m/s with symmetrization: accuracy", f11,
              "tracking_accuracy" + plain, (_T313,), 0.963, paper_text="96.3 % (0.301 m/s)"),
        Claim("Fig. 11(a)", "symmetrization tracks 0.313 m/s better (+5.6 %)", f11,
              "tracking_accuracy" + plain, pairs=((_T313, _T313N),), paper_text="+5.6 %"),
        Claim("Fig. 11(b)", "tracking 0.156 m/s with symmetrization: accuracy", f11,
              "tracking_accuracy" + plain, (_T156,), 0.958, paper_text="95.8 % (0.163 m/s)"),
        Claim("Fig. 11(b)", "symmetrization tracks 0.156 m/s better (+6.8 %)", f11,
              "tracking_accuracy" + plain, pairs=((_T156, _T156N),), paper_text="+6.8 %"),
        Claim("Fig. 14(a)", "tracking accuracy above 95 % at 0.313 m/s", f11,
              "tracking_accuracy" + plain, (_T313,), 0.95),
        Claim("Fig. 14(b)", "tracking accuracy above 95 % at 0.156 m/s", f11,
              "tracking_accuracy" + plain, (_T156,), 0.95),
        # --- Fig. 12: training efficiency with symmetrization ------------------------------------
        Claim("Fig. 12(a)", "symmetrization trains faster, task fast (mean episode reward over "
              "training)", t4, "ep_rew_mean@training", pairs=((_PAPER_SYM, _NONE),),
              paper_text="with above without"),
        Claim("Fig. 12(b)", "symmetrization trains faster, task track 0.313 m/s (mean episode "
              "reward over training)", f11, "ep_rew_mean@training", pairs=((_T313, _T313N),),
              paper_text="with above without"),
        # --- Table 5: noise in training ----------------------------------------------------------
        Claim("Table 5", "trained with noise: max lateral deviation, (a) noise", t5,
              f"max_lateral_deviation_m@{_A}", (_NOISE1,), 0.17, better="lower", unit="m"),
        Claim("Table 5", "trained with noise: max lateral deviation, (b) noise + pushes", t5,
              f"max_lateral_deviation_m@{_B}", (_NOISE1,), 0.31, better="lower", unit="m"),
        Claim("Table 5", "trained without noise: max lateral deviation, (a) noise", t5,
              f"max_lateral_deviation_m@{_A}", (_NOISE0,), 0.44, better="lower", unit="m"),
        Claim("Table 5", "trained without noise: max lateral deviation, (b) noise + pushes", t5,
              f"max_lateral_deviation_m@{_B}", (_NOISE0,), 0.70, better="lower", unit="m"),
        Claim("Table 5", "noise in training lowers the deviation, (a) (-61.4 %)", t5,
              f"max_lateral_deviation_m@{_A}", pairs=((_NOISE1, _NOISE0),), better="lower",
              paper_text="0.17 vs 0.44 m", unit="m"),
        Claim("Table 5", "noise in training lowers the deviation, (b) (-55.7 %)", t5,
              f"max_lateral_deviation_m@{_B}", pairs=((_NOISE1, _NOISE0),), better="lower",
              paper_text="0.31 vs 0.70 m", unit="m"),
        # --- Table 7, Figs. 15-16: slopes, task track 0.313 m/s ----------------------------------
        Claim("Table 7", "uphill 0.1 rad: speed", rob, f"mean_speed_mps@{_UP}", (_RT,), 0.295,
              unit="m/s"),
        Claim("Table 7", "uphill 0.1 rad: tracking accuracy", rob, f"tracking_accuracy@{_UP}",
              (_RT,), 0.940),
        _normalized("Table 7", "uphill: normalized speed", rob, f"mean_speed_mps@{_UP}", _RT,
                    0.612, height_m, paper_text="0.612 1/s as printed (0.295 / 0.454 = 0.650)"),
        Claim("Table 7", "downhill 0.1 rad: speed", rob, f"mean_speed_mps@{_DOWN}", (_RT,), 0.278,
              unit="m/s"),
        Claim("Table 7", "downhill 0.1 rad: tracking accuracy", rob, f"tracking_accuracy@{_DOWN}",
              (_RT,), 0.888),
        _normalized("Table 7", "downhill: normalized speed", rob, f"mean_speed_mps@{_DOWN}", _RT,
                    0.612, height_m, paper_text="0.612 1/s"),
        Claim("Table 7", "uphill: heading error within 18°", rob,
              f"max_heading_deviation_deg@{_UP}", (_RT,), 18.0, better="lower", unit="deg",
              note="the paper gives 25.4° uphill in the text and 18° for the slopes"),
        Claim("Table 7", "downhill: heading error within 18°", rob,
              f"max_heading_deviation_deg@{_DOWN}", (_RT,), 18.0, better="lower", unit="deg"),
        # --- Table 8, Figs. 17-18: uneven ground -------------------------------------------------
        Claim("Table 8", "uneven, task fast: speed", rob, f"mean_speed_mps@{_UNEVEN}", (_RF,),
              0.453, unit="m/s"),
        _normalized("Table 8", "uneven, task fast: normalized speed", rob,
                    f"mean_speed_mps@{_UNEVEN}", _RF, 0.998, height_m, paper_text="0.998 1/s"),
        Claim("Table 8", "uneven, task fast: max position deviation", rob,
              f"max_lateral_deviation_m@{_UNEVEN}", (_RF,), 0.234, better="lower", unit="m"),
        Claim("Table 8", "uneven, task fast: max heading deviation", rob,
              f"max_heading_deviation_deg@{_UNEVEN}", (_RF,), 17.5, better="lower", unit="deg"),
        Claim("Table 8", "uneven, task track: speed", rob, f"mean_speed_mps@{_UNEVEN}", (_RT,),
              0.299, unit="m/s"),
        Claim("Table 8", "uneven, task track: tracking accuracy", rob,
              f"tracking_accuracy@{_UNEVEN}", (_RT,), 0.955),
        Claim("Table 8", "uneven, task track: max position deviation", rob,
              f"max_lateral_deviation_m@{_UNEVEN}", (_RT,), 0.385, better="lower", unit="m"),
        Claim("Table 8", "uneven, task track: max heading deviation", rob,
              f"max_heading_deviation_deg@{_UNEVEN}", (_RT,), 21.4, better="lower", unit="deg"),
        # --- Table 9, Figs. 21-22: pushes --------------------------------------------------------
        Claim("Table 9, Figs. 21-22", "pushes up to 10 N / 6 N: walks without a fall", rob,
              f"falls@{_PUSH}", (_RF,), 0.0, better="lower", paper_text="walks stably"),
        Claim("Table 9, Fig. 22", "pushes up to 10 N / 6 N: speed", rob,
              f"mean_speed_mps@{_PUSH}", (_RF,), 0.363, unit="m/s"),
        _normalized("Table 9", "pushes: normalized speed", rob, f"mean_speed_mps@{_PUSH}", _RF,
                    0.80, height_m, paper_text="0.80 1/s"),
    )  # fmt: skip


# Table 10, capable environments: an environment is ours when a policy of the robustness
# experiment walks it without a fall in any evaluation episode (falls = 0).
CAPABLE_ENVIRONMENTS: tuple[tuple[str, str, str], ...] = (
    ("Plains", "plain", _RF),
    ("Slopes", _SLOPES, _RT),
    ("Uneven terrains", _UNEVEN, _RF),
    ("External force", _PUSH, _RF),
)


def capable_claims() -> tuple[Claim, ...]:
    """Table 10 as claims: each environment walked without a fall (:data:`CAPABLE_ENVIRONMENTS`)."""
    return tuple(
        Claim("Table 10", f"capable: {name}", "tables7-9-robustness", f"falls@{condition}",
              (variant,), 0.0, better="lower", paper_text="✓")
        for name, condition, variant in CAPABLE_ENVIRONMENTS
    )  # fmt: skip


# Figures whose claims no experiment measures yet (qualitative traces), listed as not run.
UNMEASURED: tuple[tuple[str, str], ...] = (
    ("Table 4", "original reference motion: 0.0023 m per step, 0.072 m/s; LORM +578 % over it "
     "(measured outside the experiments: `lorm reference eval`, docs/RESULTS.md)"),
    ("Fig. 20", "AnkleR higher uphill and lower downhill on the slope series, AnkleL the opposite "
     "(a trace: `lorm eval POLICY --terrain slopes --plots DIR`)"),
)  # fmt: skip
