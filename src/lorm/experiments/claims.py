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

from lorm.experiments.registry import MIN_SEEDS
from lorm.experiments.runner import EVAL_STEPS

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


# Why a claim is not reproduced or inconclusive, by kind: what the page says, and the verdicts the
# kind can explain (a cause is shown only beside a verdict it fits; lorm.experiments.report).
CAUSE_KINDS: dict[str, str] = {
    "protocol": "the protocol differs (the cause's text says which way)",
    "simulator": "the simulator or robot model differs (the text says what)",
    "spread": "the spread is too wide for the seeds run (the page gives the gap and the spread)",
    "worse": "ours is worse than the paper's (the page gives by how much, or the falls)",
}
NOT_REPRODUCED = ("not reproduced", "not reproduced (falls)")
INCONCLUSIVE = ("inconclusive", "inconclusive (falls)")  # and "inconclusive (n=...)"


def cause_fits(kind: str, verdict_text: str) -> bool:
    """Whether a cause of ``kind`` can explain ``verdict_text``: a spread explains only an
    inconclusive verdict without falls, "worse" a verdict that is not reproduced or was cut short
    by falls, the protocol and the simulator any verdict that is neither reproduced nor not run."""
    if verdict_text in ("reproduced", "not run"):
        return False
    if kind == "spread":
        return verdict_text == "inconclusive" or verdict_text.startswith("inconclusive (n=")
    if kind == "worse":
        return verdict_text in NOT_REPRODUCED or verdict_text == "inconclusive (falls)"
    return True


@dataclass(frozen=True)
class Cause:
    """Why a claim is not reproduced or is inconclusive: a kind of :data:`CAUSE_KINDS` and a short
    text. The numbers (by how much ours is worse, the gap against the spread, the falls) are not
    typed here: the report computes them from the results files."""

    kind: str
    text: str = ""  # protocol: which way; simulator: what; spread and worse: what lies behind

    def __post_init__(self) -> None:
        if self.kind not in CAUSE_KINDS:
            raise ValueError(f"unknown cause kind {self.kind!r}; valid: {', '.join(CAUSE_KINDS)}")
        if self.kind in ("protocol", "simulator") and not self.text:
            raise ValueError(f"a {self.kind} cause says what differs; got no text")


def protocol(text: str) -> Cause:
    return Cause("protocol", text)


def simulator(text: str) -> Cause:
    return Cause("simulator", text)


def spread(text: str = "") -> Cause:
    return Cause("spread", text)


def worse(text: str = "") -> Cause:
    return Cause("worse", text)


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
    # Why it is not reproduced or inconclusive, where it is (shown beside the verdicts they fit).
    causes: tuple[Cause, ...] = ()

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

# Causes shared by several claims (measured in the shipped runs; docs/RESULTS.md discusses each).
_MIRROR_WORSE = worse(
    "the paper's mirror flips the joint angles only (the other state dimensions unchanged, as it "
    "describes): a heading error looks alike in both half-cycles while the action is mirrored, "
    "and the walk drifts sideways; the exact mirror (the Fig. 13 rows) walks faster"
)
_MIRROR_NO_FASTER = "with the paper's joint-angle mirror the full method is no faster than the rest"
_DEAD_BAND = (
    "the heading settles a few degrees off the start inside Eq. 22's ±20° dead band, which pulls "
    "it no way back; the drift is the heading, not sideways steps"
)
_ONE_EPISODE = protocol(
    "the paper's number is one episode; ours the mean over several start phases, whose single "
    "episodes spread widely around it"
)
_YAW_SWING = (
    "the gait's own yaw swing nearly fills Eq. 22's ±20° band; a 10° band narrows it "
    "(straightness-heading-band)"
)
_LONG_STEP = simulator(
    "our servo model and robot (docs/SERVOS.md) keep the longer rewarded step of L_max = 0.03 m "
    "balanced: it does not fall here, the paper's reason against it, and walks faster"
)
_BATCH_PHASES = protocol(
    "ours trains 32 simulations at once, whose falls and resets at different times spread the "
    "start phases even under FSI (a likely reason, not tested)"
)
_TENT = "with Eq. 20's tent reward our tracking reaches 97-99 % with or without symmetrization"
_NOISE_DRIFT = (
    "the deviation is the heading drift inside Eq. 22's band, which the noise does not change, "
    "over a longer walk than the paper's 22 m"
)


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
              "mean_speed_mps" + plain, (_PAPER_SYM,), 0.488, unit="m/s",
              causes=(_MIRROR_WORSE,)),
        Claim("Table 4", "the same: forward distance per time step", t4,
              "distance_per_step_m" + plain, (_PAPER_SYM,), 0.0156, unit="m",
              causes=(_MIRROR_WORSE,)),
        Claim("Table 4, Fig. 10", "speed: none < reference < reference + state & action", t4,
              "mean_speed_mps" + plain, pairs=((_PAPER_SYM, _REF), (_REF, _NONE)),
              paper_text="0.365 < 0.411 < 0.488 m/s", unit="m/s",
              causes=(spread(_MIRROR_NO_FASTER),)),
        Claim("Table 4", "+34 % speed over no symmetrization", t4, "mean_speed_mps" + plain,
              pairs=((_PAPER_SYM, _NONE),), paper_text="0.488 vs 0.365 m/s (+34 %)", unit="m/s",
              causes=(spread(_MIRROR_NO_FASTER),)),
        # --- Fig. 13, "Walking on plains": the full method, task fast ---------------------------
        Claim("Fig. 13", "average speed on plain", t4, "mean_speed_mps" + plain, (_OURS,), 0.488,
              unit="m/s", note="ours: every improvement, with the exact mirror (our default)"),
        Claim("Fig. 13", "forward distance in 1440 time steps", t4, "distance_per_step_m" + plain,
              (_OURS,), 22.48, scale=EVAL_STEPS, unit="m"),
        Claim("Fig. 13", "relative (lateral) deviation", t4, "relative_deviation" + plain,
              (_OURS,), 0.014, better="lower",
              causes=(worse(_DEAD_BAND), _ONE_EPISODE)),
        Claim("Fig. 13", "max heading deviation", t4, "max_heading_deviation_deg" + plain,
              (_OURS,), 16.2, better="lower", unit="deg",
              causes=(worse(_YAW_SWING),)),
        Claim("Fig. 13", "relative (lateral) deviation, heading band 20 deg (the paper's)",
              "straightness-heading-band", "relative_deviation" + plain, ("band 20 deg",), 0.014,
              better="lower", note="the row above's config; evaluation seeds 10-19",
              causes=(worse(_DEAD_BAND), _ONE_EPISODE)),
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
              paper_text="0.62 best of 0.60, 0.62, 0.65", unit="m/s",
              causes=(spread("within 0.60-0.65 the weighting matters less than the training seed"),)),
        Claim("Fig. 7(a)", "w_I = 0.60 trains less efficiently (mean episode reward over "
              "training)", "fig7-reward-weights", "ep_rew_mean@training",
              pairs=(("w_I=0.62", "w_I=0.60"),), paper_text="0.62 above 0.60",
              causes=(spread("the reward's own scale moves with w_I"),)),
        # --- Fig. 8: L_max -----------------------------------------------------------------------
        Claim("Fig. 8", "L_max = 0.02 m walks fastest", "fig8-l-max", "mean_speed_mps" + plain,
              pairs=(("L_max=0.02", "L_max=0.01"), ("L_max=0.02", "L_max=0.03")),
              paper_text="0.02 best of 0.01, 0.02, 0.03 m", unit="m/s",
              causes=(spread(), _LONG_STEP)),
        Claim("Fig. 8(a)", "L_max > 0.02 m loses balance (mean episode length over training)",
              "fig8-l-max", "ep_len_mean@training", pairs=(("L_max=0.02", "L_max=0.03"),),
              paper_text="0.02 above 0.03", unit="steps",
              causes=(spread(), _LONG_STEP)),
        Claim("Fig. 8(b)", "small L_max lowers the reward (mean episode reward over training)",
              "fig8-l-max", "ep_rew_mean@training", pairs=(("L_max=0.02", "L_max=0.01"),),
              paper_text="0.02 above 0.01",
              causes=(spread(),)),
        # --- Fig. 9: RSI and FSI -----------------------------------------------------------------
        Claim("Fig. 9(a)", "RSI: longer episodes in training than FSI", "fig9-rsi-fsi",
              "ep_len_mean@training", pairs=(("RSI", "FSI"),), paper_text="RSI above FSI",
              unit="steps",
              causes=(worse("FSI trains the longer episodes here"), _BATCH_PHASES)),
        Claim("Fig. 9(b)", "RSI: more reward in training than FSI", "fig9-rsi-fsi",
              "ep_rew_mean@training", pairs=(("RSI", "FSI"),), paper_text="RSI above FSI",
              causes=(spread("FSI ahead in the mean"), _BATCH_PHASES)),
        Claim("Fig. 9", "RSI outperforms FSI (final speed)", "fig9-rsi-fsi",
              "mean_speed_mps" + plain, pairs=(("RSI", "FSI"),), paper_text="RSI above FSI",
              unit="m/s",
              causes=(spread("FSI ahead in the mean"), _BATCH_PHASES)),
        # --- Fig. 11, Fig. 14: speed tracking ----------------------------------------------------
        Claim("Fig. 11(a)", "tracking 0.313 m/s with symmetrization: accuracy", f11,
              "tracking_accuracy" + plain, (_T313,), 0.963, paper_text="96.3 % (0.301 m/s)"),
        Claim("Fig. 11(a)", "symmetrization tracks 0.313 m/s better (+5.6 %)", f11,
              "tracking_accuracy" + plain, pairs=((_T313, _T313N),), paper_text="+5.6 %",
              causes=(spread(_TENT),)),
        Claim("Fig. 11(b)", "tracking 0.156 m/s with symmetrization: accuracy", f11,
              "tracking_accuracy" + plain, (_T156,), 0.958, paper_text="95.8 % (0.163 m/s)"),
        Claim("Fig. 11(b)", "symmetrization tracks 0.156 m/s better (+6.8 %)", f11,
              "tracking_accuracy" + plain, pairs=((_T156, _T156N),), paper_text="+6.8 %",
              causes=(spread(_TENT),)),
        Claim("Fig. 14(a)", "tracking accuracy above 95 % at 0.313 m/s", f11,
              "tracking_accuracy" + plain, (_T313,), 0.95),
        Claim("Fig. 14(b)", "tracking accuracy above 95 % at 0.156 m/s", f11,
              "tracking_accuracy" + plain, (_T156,), 0.95),
        # --- Fig. 12: training efficiency with symmetrization ------------------------------------
        Claim("Fig. 12(a)", "symmetrization trains faster, task fast (mean episode reward over "
              "training)", t4, "ep_rew_mean@training", pairs=((_PAPER_SYM, _NONE),),
              paper_text="with above without",
              causes=(spread(),)),
        Claim("Fig. 12(b)", "symmetrization trains faster, task track 0.313 m/s (mean episode "
              "reward over training)", f11, "ep_rew_mean@training", pairs=((_T313, _T313N),),
              paper_text="with above without"),
        # --- Table 5: noise in training ----------------------------------------------------------
        Claim("Table 5", "trained with noise: max lateral deviation, (a) noise", t5,
              f"max_lateral_deviation_m@{_A}", (_NOISE1,), 0.17, better="lower", unit="m",
              causes=(worse(_NOISE_DRIFT),)),
        Claim("Table 5", "trained with noise: max lateral deviation, (b) noise + pushes", t5,
              f"max_lateral_deviation_m@{_B}", (_NOISE1,), 0.31, better="lower", unit="m",
              causes=(worse(), _PUSHES_DRAWN)),
        Claim("Table 5", "trained without noise: max lateral deviation, (a) noise", t5,
              f"max_lateral_deviation_m@{_A}", (_NOISE0,), 0.44, better="lower", unit="m",
              causes=(worse(_NOISE_DRIFT),)),
        Claim("Table 5", "trained without noise: max lateral deviation, (b) noise + pushes", t5,
              f"max_lateral_deviation_m@{_B}", (_NOISE0,), 0.70, better="lower", unit="m",
              causes=(worse(), _PUSHES_DRAWN)),
        Claim("Table 5", "noise in training lowers the deviation, (a) (-61.4 %)", t5,
              f"max_lateral_deviation_m@{_A}", pairs=((_NOISE1, _NOISE0),), better="lower",
              paper_text="0.17 vs 0.44 m", unit="m",
              causes=(spread("the noise does not change the heading drift the deviation comes from"),)),
        Claim("Table 5", "noise in training lowers the deviation, (b) (-55.7 %)", t5,
              f"max_lateral_deviation_m@{_B}", pairs=((_NOISE1, _NOISE0),), better="lower",
              paper_text="0.31 vs 0.70 m", unit="m",
              causes=(worse(), _PUSHES_DRAWN)),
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
              note="the paper gives 25.4° uphill in the text and 18° for the slopes",
              causes=(spread(),)),
        Claim("Table 7", "downhill: heading error within 18°", rob,
              f"max_heading_deviation_deg@{_DOWN}", (_RT,), 18.0, better="lower", unit="deg",
              causes=(worse(),)),
    ) + robustness_claims(height_m)  # fmt: skip


# The two protocols of Tables 8-10 (lorm.experiments.registry, "Protocols"): the experiment, and
# its policies for task fast on uneven ground, task track 0.313 m/s on uneven ground, task fast
# under the pushes, on plain and on the slope series (None: the experiment has no such policy).
_OWN = "tables8-9-own-condition"
PROTOCOLS: tuple[dict, ...] = (
    {"experiment": "tables7-9-robustness", "fast_uneven": _RF, "track_uneven": _RT,
     "fast_push": _RF, "plain": _RF, "slopes": _RT},
    {"experiment": _OWN, "fast_uneven": "fast, uneven 2 cm",
     "track_uneven": "track 0.313 m/s, uneven 2 cm", "fast_push": "fast, pushes 10/6 N",
     "plain": None, "slopes": None},
)  # fmt: skip

# Causes of each protocol's verdicts on Tables 8-10: the slope-series protocol (its runs of
# 2026-12-15).
_PUSHES_DRAWN = protocol(
    "the paper says neither where its force acts nor how its size is drawn; ours acts on the "
    "torso, uniform up to 10 N fore-aft or 6 N sideways, one axis at a time"
)
_CAUSES: dict[tuple[str, str], tuple[Cause, ...]] = {
    ("tables7-9-robustness", "uneven"): (
        protocol("our policy never saw uneven ground: trained on the slope series with pushes; "
                 "the paper's text reads as one policy per environment (tables8-9-own-condition "
                 "trains on the uneven ground)"),
        worse(),
    ),
    ("tables7-9-robustness", "pushes"): (
        protocol("trained under the pushes on the slope series, tested under them on plain "
                 "ground; the paper's text reads as a policy trained for walking under pushes "
                 "(tables8-9-own-condition trains on plain ground with them)"),
        _PUSHES_DRAWN,
        worse(),
    ),
    # Its runs of 2026-12-24: trained on the condition it is tested on.
    (_OWN, "uneven"): (
        worse("without a fall, but drifting as our walks do on plain ground, where the paper's "
              "straightness is not reproduced either (straightness-heading-band)"),
    ),
    (_OWN, "pushes"): (_PUSHES_DRAWN, worse()),
}  # fmt: skip


def robustness_claims(height_m: float) -> tuple[Claim, ...]:
    """Tables 8-9 under each protocol of :data:`PROTOCOLS`, in that order."""
    claims: list[Claim] = []
    for p in PROTOCOLS:
        exp, fu, tu, fp = p["experiment"], p["fast_uneven"], p["track_uneven"], p["fast_push"]
        ce, cp = _CAUSES.get((exp, "uneven"), ()), _CAUSES.get((exp, "pushes"), ())
        claims += [
            # --- Table 8, Figs. 17-18: uneven ground ---------------------------------------------
            Claim("Table 8", "uneven, task fast: speed", exp, f"mean_speed_mps@{_UNEVEN}", (fu,),
                  0.453, unit="m/s", causes=ce),
            _normalized("Table 8", "uneven, task fast: normalized speed", exp,
                        f"mean_speed_mps@{_UNEVEN}", fu, 0.998, height_m, paper_text="0.998 1/s",
                        causes=ce),
            Claim("Table 8", "uneven, task fast: max position deviation", exp,
                  f"max_lateral_deviation_m@{_UNEVEN}", (fu,), 0.234, better="lower", unit="m",
                  causes=ce),
            Claim("Table 8", "uneven, task fast: max heading deviation", exp,
                  f"max_heading_deviation_deg@{_UNEVEN}", (fu,), 17.5, better="lower",
                  unit="deg", causes=ce),
            Claim("Table 8", "uneven, task track: speed", exp, f"mean_speed_mps@{_UNEVEN}", (tu,),
                  0.299, unit="m/s", causes=ce),
            Claim("Table 8", "uneven, task track: tracking accuracy", exp,
                  f"tracking_accuracy@{_UNEVEN}", (tu,), 0.955, causes=ce),
            Claim("Table 8", "uneven, task track: max position deviation", exp,
                  f"max_lateral_deviation_m@{_UNEVEN}", (tu,), 0.385, better="lower", unit="m",
                  causes=ce),
            Claim("Table 8", "uneven, task track: max heading deviation", exp,
                  f"max_heading_deviation_deg@{_UNEVEN}", (tu,), 21.4, better="lower",
                  unit="deg", causes=ce),
            # --- Table 9, Figs. 21-22: pushes ----------------------------------------------------
            Claim("Table 9, Figs. 21-22", "pushes up to 10 N / 6 N: walks without a fall", exp,
                  f"falls@{_PUSH}", (fp,), 0.0, better="lower", paper_text="walks stably",
                  causes=cp),
            Claim("Table 9, Fig. 22", "pushes up to 10 N / 6 N: speed", exp,
                  f"mean_speed_mps@{_PUSH}", (fp,), 0.363, unit="m/s", causes=cp),
            _normalized("Table 9", "pushes: normalized speed", exp, f"mean_speed_mps@{_PUSH}", fp,
                        0.80, height_m, paper_text="0.80 1/s", causes=cp),
        ]  # fmt: skip
    return tuple(claims)


# Table 10, capable environments: an environment is ours when a policy walks it without a fall in
# any evaluation episode (falls = 0): (environment, condition, the PROTOCOLS key of its policy).
CAPABLE_ENVIRONMENTS: tuple[tuple[str, str, str], ...] = (
    ("Plains", "plain", "plain"),
    ("Slopes", _SLOPES, "slopes"),
    ("Uneven terrains", _UNEVEN, "fast_uneven"),
    ("External force", _PUSH, "fast_push"),
)


def capable_claims() -> tuple[Claim, ...]:
    """Table 10 as claims: each environment walked without a fall (:data:`CAPABLE_ENVIRONMENTS`),
    under each protocol of :data:`PROTOCOLS` that has a policy for it."""
    claims = []
    for p in PROTOCOLS:
        for name, condition, key in CAPABLE_ENVIRONMENTS:
            if p[key] is None:
                continue
            kind = {"fast_uneven": "uneven", "fast_push": "pushes"}.get(key)
            claims.append(
                Claim("Table 10", f"capable: {name}", p["experiment"], f"falls@{condition}",
                      (p[key],), 0.0, better="lower", paper_text="✓",
                      causes=_CAUSES.get((p["experiment"], kind), ()))
            )  # fmt: skip
    return tuple(claims)


# Figures whose claims no experiment measures yet (qualitative traces), listed as not run.
UNMEASURED: tuple[tuple[str, str], ...] = (
    ("Table 4", "original reference motion: 0.0023 m per step, 0.072 m/s; LORM +578 % over it "
     "(measured outside the experiments: `lorm reference eval`, docs/RESULTS.md)"),
    ("Fig. 20", "AnkleR higher uphill and lower downhill on the slope series, AnkleL the opposite "
     "(a trace: `lorm eval POLICY --terrain slopes --plots DIR`)"),
)  # fmt: skip
