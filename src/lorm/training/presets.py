"""Training configurations. ``paper`` is Table 1 exactly; ``fast`` is ours, chosen for wall-clock speed
on a 2-core CPU (measurements in docs/RESULTS.md "Training speed")."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from lorm.validate import check_keys, flag, integer, is_integer, is_number

ACTIVATIONS = ("tanh", "relu", "elu")


@dataclass(frozen=True)
class TrainConfig:
    """Every training option and its default (the ``fast`` preset's values)."""

    preset: str = "fast"
    total_steps: int = 3_000_000  # env steps (control steps summed over all envs)
    num_envs: int = 32  # simulations in the batched env
    nthread: int = 2  # MuJoCo threads stepping them
    n_steps: int = 128  # steps per env between updates (num_envs × n_steps samples per update)
    batch_size: int = 1024  # minibatch size
    n_epochs: int = 5
    learning_rate: float = 3e-4
    # None: constant. A number: the step size falls linearly from learning_rate to this value at
    # total_steps (counted in samples, so a resumed run follows the same line), starting at the
    # first update, or held at learning_rate until learning_rate_decay_start samples.
    learning_rate_end: float | None = None
    learning_rate_decay_start: int = 0
    # None: fresh networks. A policy (a .zip with its .json, a run folder, a checkpoint folder
    # RUN/checkpoints/<steps> or a shipped name): the run starts from its policy and value networks
    # (the Gaussian's log std included) and its observation normalisation (fine-tuning). Its task,
    # observation size and network shape must be this run's; the optimizer starts afresh. With
    # another env action_scale the action layer and log std are rescaled to the same joint biases
    # in radians (lorm.training.train.start_from_policy).
    init_from: str | None = None
    # None: a fine-tuning keeps the initial policy's log std. A number: every action's log std is
    # set to it before the first rollout (the exploration noise of the fine-tuning; needs init_from).
    init_log_std: float | None = None
    clip_range: float = 0.2
    gamma: float = 0.99
    gae_lambda: float = 0.95
    ent_coef: float = 0.0
    max_grad_norm: float = 0.5
    net_arch: tuple[int, ...] = (128, 128)  # hidden layers of the policy and value networks
    activation: str = "tanh"
    log_std_init: float = -1.0  # initial log std of the Gaussian policy (std 0.37 × action_scale)
    normalize_obs: bool = True  # running mean/std normalisation, saved with every checkpoint
    checkpoint_every: int = 200_000  # env steps between checkpoints
    seed: int = 0
    torch_threads: int = 1  # torch threads while collecting rollouts (2 fight the physics threads)
    update_threads: int = 2  # torch threads in the PPO update, when the physics threads are idle
    extra: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in (
            "total_steps",
            "num_envs",
            "nthread",
            "n_steps",
            "batch_size",
            "n_epochs",
            "checkpoint_every",
            "torch_threads",
            "update_threads",
        ):
            value = getattr(self, name)
            if not is_integer(value) or value < 1:
                raise ValueError(f"training option {name} must be an integer >= 1; got {value!r}")
        for name, most in (("total_steps", 10**12), ("num_envs", 4096), ("nthread", 256),
                           ("n_steps", 10**6), ("n_epochs", 1000), ("torch_threads", 256),
                           ("update_threads", 256)):  # fmt: skip
            integer(f"training option {name}", getattr(self, name), 1, most)
        integer("training option seed", self.seed, 0)
        flag("training option normalize_obs", self.normalize_obs)
        if self.init_from is not None and (
            not isinstance(self.init_from, str) or not self.init_from
        ):
            raise ValueError(
                f"training option init_from must name a policy (a path or a shipped name); "
                f"got {self.init_from!r}"
            )
        if not isinstance(self.preset, str) or not isinstance(self.extra, dict):
            raise ValueError(
                f"training options preset and extra must be a name and a table; got "
                f"{self.preset!r}, {self.extra!r}"
            )
        if (self.num_envs * self.n_steps) % self.batch_size:
            raise ValueError(
                f"num_envs × n_steps ({self.num_envs * self.n_steps}) must be a multiple of "
                f"batch_size ({self.batch_size})"
            )

        def in_range(name, lo, hi, lo_open=False):
            value = getattr(self, name)
            if not is_number(value):
                raise ValueError(f"training option {name} must be a number; got {value!r}")
            ok = (lo < value if lo_open else lo <= value) and value <= hi
            if not ok:
                low = "(" if lo_open else "["
                raise ValueError(
                    f"training option {name} must be in {low}{lo}, {hi}]; got {value!r}"
                )

        if not is_number(self.learning_rate) or not 0 < self.learning_rate < 1:
            raise ValueError(
                f"training option learning_rate must be in (0, 1); got {self.learning_rate!r}"
            )
        if self.learning_rate_end is not None:
            in_range("learning_rate_end", 0.0, 1.0)
        integer("training option learning_rate_decay_start", self.learning_rate_decay_start, 0,
                self.total_steps - 1)  # fmt: skip
        if self.learning_rate_decay_start and self.learning_rate_end is None:
            raise ValueError(
                "training option learning_rate_decay_start needs learning_rate_end (the value the "
                f"step size falls to); got learning_rate_decay_start = "
                f"{self.learning_rate_decay_start} and no learning_rate_end"
            )
        in_range("gamma", 0.0, 1.0, lo_open=True)
        in_range("gae_lambda", 0.0, 1.0)
        in_range("clip_range", 0.0, 1.0, lo_open=True)
        in_range("ent_coef", 0.0, 1.0)
        in_range("max_grad_norm", 0.0, 1e3, lo_open=True)
        in_range("log_std_init", -20.0, 5.0)
        if self.init_log_std is not None:
            in_range("init_log_std", -20.0, 5.0)
            if self.init_from is None:
                raise ValueError(
                    "training option init_log_std sets a fine-tuning's log std and needs init_from "
                    f"(the policy to fine-tune); got init_log_std = {self.init_log_std!r} and no "
                    "init_from"
                )
        if (
            not isinstance(self.net_arch, tuple | list)
            or not self.net_arch
            or not all(is_integer(n) and 1 <= n <= 4096 for n in self.net_arch)
        ):
            raise ValueError(
                f"training option net_arch must be a list of layer sizes (integers 1-4096); "
                f"got {self.net_arch!r}"
            )
        if not isinstance(self.activation, str) or self.activation not in ACTIVATIONS:
            raise ValueError(f"activation must be tanh, relu or elu; got {self.activation!r}")


@dataclass(frozen=True)
class LinearSchedule:
    """SB3 schedule: ``start`` until progress_remaining ``fall_from`` (1: from the first update),
    then a line to ``end`` at 0 (a class, so it pickles; runs saved before ``fall_from`` existed
    load with its default)."""

    start: float
    end: float
    fall_from: float = 1.0

    def __call__(self, progress_remaining: float) -> float:
        if self.fall_from < 1.0 and progress_remaining >= self.fall_from:
            return self.start
        # x / 1.0 is x exactly: a line from the first update gives the values it always gave
        return self.end + (self.start - self.end) * (progress_remaining / self.fall_from)


def learning_rate_schedule(cfg: TrainConfig) -> float | LinearSchedule:
    """What PPO gets as ``learning_rate``: the constant, or the line to ``learning_rate_end``
    (held at ``learning_rate`` for the first ``learning_rate_decay_start`` samples)."""
    if cfg.learning_rate_end is None:
        return cfg.learning_rate
    fall_from = 1.0 - cfg.learning_rate_decay_start / cfg.total_steps  # 1.0 exactly for 0
    return LinearSchedule(cfg.learning_rate, cfg.learning_rate_end, fall_from)


PRESETS: dict[str, TrainConfig] = {
    "fast": TrainConfig(),
    # Table 1: 2048 steps per update in total, clip 0.1, 10 epochs, step size 1e-4, minibatch 64,
    # gamma 0.99, lambda 0.95; Fig. 3: two hidden layers (OpenAI Baselines' default 64 units, tanh).
    "paper": TrainConfig(
        preset="paper",
        num_envs=16,
        n_steps=128,
        batch_size=64,
        n_epochs=10,
        learning_rate=1e-4,
        clip_range=0.1,
        gamma=0.99,
        gae_lambda=0.95,
        net_arch=(64, 64),
        activation="tanh",
        log_std_init=0.0,
        normalize_obs=True,
    ),  # fmt: skip
    # The second Optuna study of docs/notebook/2026-12-tuning.md (bench/tune_fast.py --space v2, trial 20, tuned on
    # seeds 200-229): short rollouts (32 x 32), minibatches of 128, 5 epochs, a shorter horizon
    # (gamma 0.97, GAE lambda 0.875) and 256 x 256 networks. Task fast reaches 0.488 m/s in a median
    # of 68 s against tuned-v1's 92 s (seeds 0-2, one machine, 2026-12-19). Opt-in: the shipped
    # policies and the experiments were trained with "fast".
    "tuned": TrainConfig(
        preset="tuned",
        num_envs=32,
        n_steps=32,
        batch_size=128,
        n_epochs=5,
        learning_rate=0.00012258442653411957,  # the trial's values, unrounded
        clip_range=0.30271633542967674,
        gamma=0.97,
        gae_lambda=0.8754703004082245,
        log_std_init=-1.4045440796593198,
        net_arch=(256, 256),
    ),  # fmt: skip
    # The first study (trial 4, seeds 100-115), `tuned` from 2026-12-15 to 2026-12-19 (run v16):
    # minibatches of 256, 7 epochs, gamma 0.98; 105 s to 0.488 m/s on the Intel Xeon.
    "tuned-v1": TrainConfig(
        preset="tuned-v1",
        num_envs=32,
        n_steps=64,
        batch_size=256,
        n_epochs=7,
        learning_rate=0.00016241942004026325,  # the trial's values, unrounded
        clip_range=0.3801523898399257,
        gamma=0.98,
        log_std_init=-1.2736239917813004,
    ),  # fmt: skip
}


def get_preset(name: str, **overrides) -> TrainConfig:
    if not isinstance(name, str) or name not in PRESETS:
        raise ValueError(f"unknown training preset {name!r}; valid choices: {', '.join(PRESETS)}")
    check_keys("train config", overrides, {f.name for f in dataclasses.fields(TrainConfig)})
    return dataclasses.replace(PRESETS[name], **overrides)
