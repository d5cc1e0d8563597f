"""Every bad input ends in one clear line: the command line, config files and the Python API.

Each CLI case runs the real ``main([...])`` in an empty folder and asserts a non-zero exit, exactly
one line on stderr that names the option (or field) and the problem, no traceback, nothing on
stdout and no file written. The work itself (training, rollouts, rendering, exports) is replaced by
a stub that fails the test, so every case must be refused before any work starts. Each Python API
case must raise ``ValueError`` (never ``TypeError``, ``KeyError``, ...) with the field's name.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import lorm.envs  # noqa: F401  (registers lorm/DarwinOP-v0)
from lorm.cli import main
from lorm.envs.config import (
    CommandConfig,
    LormConfig,
    PushConfig,
    RandomizationConfig,
    config_from_dict,
)
from lorm.terrain import TerrainConfig
from lorm.training import TrainConfig, get_preset

nan, inf = math.nan, math.inf

# (argv, text the one error line must hold). "AFILE" is an existing plain file, "BAD.yaml" a
# broken YAML file, "CORRUPT" a policy whose archive is garbage.
CLI_CASES = [
    # the parser: unknown commands, choices, types, ranges
    (["nope"], "invalid choice"),
    (["info", "extra"], "unrecognized arguments: extra"),
    (["info", "--servo", "bad"], "--servo: invalid choice: 'bad'"),
    (["render-pose"], "required: --out"),
    (
        ["render-pose", "--out", "x.png", "--width", "0"],
        "--width: must be an integer in [16, 4096]",
    ),
    (["render-pose", "--out", "x.png", "--width", "-5"], "--width"),
    (["render-pose", "--out", "x.png", "--height", "100000"], "--height"),
    (["render-pose", "--out", "x.png", "--width", "1.5"], "--width"),
    (["render-pose", "--out", "x.png", "--x", "nan"], "--x: must be a finite number in [-2, 38] m"),
    (["render-pose", "--out", "x.png", "--x", "inf"], "--x"),
    (["render-pose", "--out", "x.png", "--x", "1e9"], "--x"),
    (["render-pose", "--out", "x.png", "--x", "abc"], "--x"),
    (["render-pose", "--out", "x.gif"], "--out 'x.gif': give a file name ending in .png"),
    (["render-pose", "--out", ""], "--out ''"),
    (["render-pose", "--out", "AFILE/x.png"], "--out: cannot write in"),
    (["render-pose", "--out", "x.png", "--terrain", "lava"], "--terrain: unknown terrain 'lava'"),
    (["render-pose", "--out", "x.png", "--angle", "0.2"], "--angle has no effect on terrain plain"),
    (["render-pose", "--out", "x.png", "--terrain", "slopes", "--angle", "nan"], "--angle"),
    (["render-pose", "--out", "x.png", "--terrain", "slopes", "--angle", "-0.1"], "--angle"),
    (["render-pose", "--out", "x.png", "--terrain", "slope-up", "--angle", "0.5"], "[0, 0.5)"),
    (["render-pose", "--out", "x.png", "--terrain", "uneven", "--amplitude", "inf"], "--amplitude"),
    (["render-pose", "--out", "x.png", "--terrain", "uneven", "--amplitude", "-1"], "--amplitude"),
    (
        ["render-pose", "--out", "x.png", "--terrain", "uneven", "--terrain-seed", "-1"],
        "--terrain-seed",
    ),
    (["render-pose", "--out", "x.png", "--terrain-seed", "abc"], "--terrain-seed: invalid int"),
    (["render-pose", "--out", "x.png", "--amplitude", "0.05"], "--amplitude has no effect"),
    (["reference", "nope"], "argument action: invalid choice"),
    (["reference", "eval", "--steps", "0"], "--steps: must be an integer in [1, 10000000]"),
    (["reference", "eval", "--steps", "-5"], "--steps"),
    (["reference", "eval", "--steps", "1e3"], "--steps"),
    (["reference", "eval", "--servo", "x"], "--servo: invalid choice"),
    (["reference", "eval", "--terrain", "lava"], "valid choices"),
    (["reference", "eval", "--plots", "AFILE"], "--plots 'AFILE': give a folder name"),
    (["reference", "build", "--out", "x.txt"], "--out 'x.txt': give a file name ending in .npz"),
    (["reference", "build-grid", "--out", "x.png"], "ending in .npz"),
    (["reference", "plot", "--out", "x.txt"], "ending in .png"),
    (["reference", "build", "--steps", "10"], "--steps has no effect on lorm reference build"),
    (
        ["reference", "plot", "--terrain", "slopes"],
        "--terrain has no effect on lorm reference plot",
    ),
    (["reference", "eval", "--out", "x.npz"], "--out has no effect on lorm reference eval"),
    (["reference", "build", "--json"], "--json has no effect"),
    # train: flags
    (["train"], "required: --out"),
    (["train", "--out", ""], "--out must name a run folder"),
    (["train", "--out", "AFILE"], "--out 'AFILE': give a folder name"),
    (["train", "--out", "r", "--total-steps", "0"], "--total-steps: training option total_steps"),
    (["train", "--out", "r", "--total-steps", "-1"], "--total-steps"),
    (["train", "--out", "r", "--total-steps", "1e6"], "--total-steps: invalid int"),
    (["train", "--out", "r", "--num-envs", "0"], "--num-envs"),
    (["train", "--out", "r", "--num-envs", "3"], "--num-envs: num_envs × n_steps"),
    (["train", "--out", "r", "--num-envs", "100000"], "--num-envs"),
    (["train", "--out", "r", "--nthread", "0"], "--nthread"),
    (
        ["train", "--out", "r", "--seed", "-1"],
        "--seed: training option seed must be an integer >= 0",
    ),
    (["train", "--out", "r", "--checkpoint-every", "0"], "--checkpoint-every"),
    (["train", "--out", "r", "--task", "bogus"], "--task: invalid choice"),
    (["train", "--out", "r", "--task", "track", "--target-speed", "nan"], "--target-speed"),
    (["train", "--out", "r", "--task", "track", "--target-speed", "-1"], "--target-speed"),
    (["train", "--out", "r", "--task", "track", "--target-speed", "100"], "--target-speed"),
    (["train", "--out", "r", "--task", "track", "--target-speed", "inf"], "--target-speed"),
    (["train", "--out", "r", "--target-speed", "0.2"], "--target-speed has no effect"),
    (["train", "--out", "r", "--noise", "-1"], "--noise: action_noise_std"),
    (["train", "--out", "r", "--noise", "nan"], "--noise"),
    (["train", "--out", "r", "--noise", "5"], "--noise"),
    (["train", "--out", "r", "--l-max", "0"], "--l-max: l_max"),
    (["train", "--out", "r", "--l-max", "inf"], "--l-max"),
    (["train", "--out", "r", "--task", "track", "--l-max", "0.05"], "--l-max has no effect"),
    (["train", "--out", "r", "--w-imitation", "2"], "--w-imitation"),
    (["train", "--out", "r", "--w-imitation", "nan"], "--w-imitation"),
    (["train", "--out", "r", "--w-imitation", "-0.5"], "--w-imitation"),
    (["train", "--out", "r", "--max-episode-steps", "0"], "--max-episode-steps"),
    (["train", "--out", "r", "--max-episode-steps", "1.5"], "--max-episode-steps: invalid int"),
    (["train", "--out", "r", "--push", "nan", "0"], "--push: pushes.force_x"),
    (["train", "--out", "r", "--push", "0", "1e9"], "--push: pushes.force_y"),
    (["train", "--out", "r", "--push", "1"], "--push: expected 2 arguments"),
    (["train", "--out", "r", "--push", "1", "2", "3"], "unrecognized arguments: 3"),
    (["train", "--out", "r", "--push-fixed"], "--push-fixed and --push-axes shape the pushes"),
    (["train", "--out", "r", "--push-axes", "both"], "--push-axes"),
    (["train", "--out", "r", "--push-axes", "three"], "--push-axes: invalid choice"),
    (["train", "--out", "r", "--mirror", "joints", "--symmetry", "none"], "--mirror has no effect"),
    (["train", "--out", "r", "--command-reference", "fixed"], "--command-reference has no effect"),
    (["train", "--out", "r", "--task", "command", "--symmetry", "reference"], "--task, --symmetry"),
    (["train", "--out", "r", "--terrain", "lava"], "--terrain"),
    (["train", "--out", "r", "--terrain", "slopes", "--angle", "0.7"], "--angle"),
    (["train", "--out", "r", "--terrain", "uneven", "--amplitude", "-1"], "--amplitude"),
    (["train", "--out", "r", "--preset", "nope"], "--preset: invalid choice"),
    (["train", "--out", "r", "--resume", "--overwrite"], "give one"),
    (["train", "--out", "r", "--config", "missing.yaml"], "--config: config file 'missing.yaml'"),
    (["train", "--out", "r", "--config", "."], "--config"),
    (["train", "--out", "r", "--config", "BAD.yaml"], "not valid YAML"),
    # eval
    (["eval"], "required: policy"),
    (["eval", "nope"], "neither a file nor a shipped policy"),
    (["eval", ""], "neither a file nor a shipped policy"),
    (["eval", "CORRUPT"], "corrupt"),
    (["eval", "fast-plain", "--steps", "0"], "--steps"),
    (["eval", "fast-plain", "--steps", "-1"], "--steps"),
    (["eval", "fast-plain", "--steps", "ten"], "--steps"),
    (["eval", "fast-plain", "--seed", "-1"], "--seed: must be an integer >= 0"),
    (["eval", "fast-plain", "--command", "0.3", "0", "0"], "need a commanded policy"),
    (["eval", "fast-plain", "--command", "0.3", "0"], "--command: expected 3 arguments"),
    (["eval", "walk", "--command", "5", "0", "0"], "--command command.fixed: v_x 5.0 is outside"),
    (["eval", "walk", "--command", "0.3", "0", "inf"], "--command: values must be finite"),
    (["eval", "walk", "--command", "0.3", "0", "9"], "ω_z 9.0 is outside"),
    (["eval", "walk", "--command-schedule", "missing.txt"], "--command-schedule: file"),
    (["eval", "walk", "--command-schedule", "AFILE"], "--command-schedule"),
    (["eval", "walk", "--command", "0.3", "0", "0", "--command-schedule", "AFILE"], "not both"),
    (["eval", "walk", "--task", "fast"], "--task fast: policy walk was trained for task command"),
    (["eval", "fast-plain", "--task", "command"], "--task command: policy fast-plain"),
    (["eval", "fast-plain", "--mass-scale", "0"], "--mass-scale: randomization.mass_scale"),
    (["eval", "fast-plain", "--mass-scale", "nan"], "--mass-scale"),
    (["eval", "fast-plain", "--friction", "0"], "--friction"),
    (["eval", "fast-plain", "--friction", "inf"], "--friction"),
    (["eval", "fast-plain", "--kp-scale", "1000"], "--kp-scale"),
    (["eval", "fast-plain", "--video", "v.avi"], "--video 'v.avi': lorm writes H.264 MP4 videos"),
    (["eval", "fast-plain", "--video", "v.gif"], "--video"),
    (["eval", "fast-plain", "--video", ""], "--video"),
    (["eval", "fast-plain", "--video", "AFILE/v.mp4"], "--video: cannot write in"),
    (["eval", "fast-plain", "--plots", ""], "--plots ''"),
    (["eval", "fast-plain", "--plots", "AFILE"], "--plots 'AFILE'"),
    (["eval", "fast-plain", "--noise", "-0.1"], "--noise"),
    (["eval", "fast-plain", "--target-speed", "0.2"], "--target-speed has no effect"),
    (["eval", "fast-plain", "--task", "track", "--target-speed", "nan"], "--target-speed"),
    (["eval", "fast-plain", "--push-fixed"], "--push-fixed"),
    (["eval", "fast-plain", "--push", "inf", "0"], "--push"),
    (["eval", "fast-plain", "--l-max", "0.05"], "--l-max has no effect on lorm eval"),
    (["eval", "fast-plain", "--w-imitation", "0.5"], "--w-imitation has no effect on lorm eval"),
    (["eval", "fast-plain", "--max-episode-steps", "5"], "--max-episode-steps has no effect"),
    (["eval", "fast-plain", "--angle", "0.3"], "--angle has no effect on terrain plain"),
    (["eval", "fast-plain", "--amplitude", "0.05"], "--amplitude has no effect"),
    (["eval", "fast-plain", "--terrain-seed", "3"], "--terrain-seed has no effect"),
    (["eval", "fast-plain", "--terrain", "uneven", "--amplitude", "nan"], "--amplitude"),
    (["eval", "fast-plain", "--command-reference", "fixed"], "--command-reference has no effect"),
    # policies, export, experiment, demo
    (["policies", "--refresh-regression"], "--refresh-regression: expected at least one"),
    (["policies", "--refresh-regression", "nope"], "neither a file nor a shipped policy"),
    (["export"], "required: source"),
    (["export", "nope", "--onnx", "x.onnx"], "neither a file nor a shipped policy"),
    (["export", "fast-plain"], "needs an output: --out NAME.zip or --onnx OUT.onnx"),
    (["export", "fast-plain", "--out", "x.zip", "--best", "speed"], "is not a run folder"),
    (["export", "fast-plain", "--speed-loop", "--out", "x.zip"], "needs a commanded policy"),
    (["export", "walk", "--speed-loop-set", "kp=1"], "give --out NAME.zip"),
    (
        ["eval", "walk", "--speed-loop-set", "kpp=1"],
        "--speed-loop-set 'kpp=1': give NAME=VALUE with NAME one of ki, limit, window, kp, "
        "deadband, kp_window",
    ),
    (["eval", "walk", "--speed-loop-set", "kp=-1"], "--speed-loop-set 'kp=-1': speed_loop.kp"),
    (["eval", "walk", "--speed-loop-set", "window=2.5"], "window must be an integer"),
    (
        ["eval", "walk", "--no-speed-loop", "--speed-loop-set", "kp=1"],
        "cannot go with --no-speed-loop",
    ),
    (["eval", "fast-plain", "--speed-loop-set", "kp=1"], "needs a commanded policy"),
    (
        ["export", "fast-plain", "--onnx", "x.txt"],
        "--onnx 'x.txt': give a file name ending in .onnx",
    ),
    (["export", "fast-plain", "--onnx", ""], "--onnx ''"),
    (["export", "fast-plain", "--onnx", "AFILE/x.onnx"], "--onnx: cannot write in"),
    (["export", "fast-plain", "--onnx", "x.onnx", "--candidates", "0"], "--candidates"),
    (["export", "fast-plain", "--onnx", "x.onnx", "--select-seeds", "-1"], "--select-seeds"),
    (["export", "fast-plain", "--onnx", "x.onnx", "--best", "fastest"], "--best: invalid choice"),
    (
        ["export", "fast-plain", "--out", "x.onnx"],
        "--out 'x.onnx': give a file name ending in .zip",
    ),
    (["export", "fast-plain", "--steps", "0", "--onnx", "x.onnx"], "--steps"),
    (["export", ".", "--steps", "5", "--best", "speed", "--out", "p.zip"], "not both"),
    (["experiment"], "required: action"),
    (["experiment", "go"], "argument action: invalid choice"),
    (["experiment", "run"], "experiment run needs a NAME"),
    (["experiment", "run", "nope"], "unknown experiment 'nope'"),
    (["experiment", "list", "nope"], "takes no NAME"),
    (["experiment", "run", "table4-symmetry", "--seeds", "-1"], "--seeds"),
    (["experiment", "run", "table4-symmetry", "--seeds", "0", "0"], "--seeds: each seed once"),
    (["experiment", "run", "table4-symmetry", "--eval-seeds"], "--eval-seeds: expected at least"),
    (["experiment", "run", "table4-symmetry", "--total-steps", "0"], "--total-steps"),
    (["experiment", "run", "table4-symmetry", "--eval-steps", "0"], "--eval-steps"),
    (["experiment", "run", "table4-symmetry", "--num-envs", "0"], "--num-envs"),
    (["experiment", "run", "table4-symmetry", "--out", ""], "--out ''"),
    (["experiment", "table", "table4-symmetry", "--out", "AFILE"], "--out 'AFILE'"),
    (["demo", "--steps", "0"], "--steps"),
    (["demo", "--steps", "-1"], "--steps"),
    (["demo", "--policy", "nope"], "neither a file nor a shipped policy"),
    (["demo", "--out", ""], "--out ''"),
    (["demo", "--out", "AFILE"], "--out 'AFILE'"),
]

# (config file name, text, text the error line must hold): lorm train --config FILE --out run
CONFIG_CASES = [
    ("c.yaml", "env:\n  tsak: fast\n", "unknown env config keys ['tsak']"),
    ("c.yaml", "env:\n  l_max: -1\n", "l_max"),
    ("c.yaml", "train:\n  n_epochs: 0\n", "n_epochs"),
    ("c.yaml", "train:\n  warp: 9\n", "unknown train config keys ['warp']"),
    ("c.yaml", "- a list\n", "mapping"),
    ("c.yaml", "just text\n", "mapping"),
    ("c.yaml", "env: [unclosed\n", "not valid YAML"),
    ("c.yaml", "envs:\n  task: fast\n", "unknown sections ['envs']"),
    ("c.yaml", "env: 5\n", "section 'env'"),
    ("c.yaml", "train: [1, 2]\n", "section 'train'"),
    ("c.yaml", "env:\n  pushes: 10\n", "pushes must be a PushConfig or a table"),
    ("c.yaml", "env:\n  terrain: slopes\n", "terrain must be a TerrainConfig or a table"),
    ("c.yaml", "env:\n  terrain: {name: slopes, angle: steep}\n", "terrain angle"),
    ("c.yaml", "env:\n  terrain: {nmae: slopes}\n", "unknown terrain keys ['nmae']"),
    ("c.toml", "[train]\ngamma = 5.0\n", "gamma must be in (0.0, 1.0]"),
    ("c.toml", '[train]\ngamma = "high"\n', "gamma must be a number"),
    ("c.toml", "[train]\nnet_arch = 128\n", "net_arch must be a list"),
    ("c.toml", "[train]\nnet_arch = [64, 0]\n", "net_arch"),
    ("c.toml", "[train]\nclip_range = -1\n", "clip_range must be in"),
    ("c.toml", "[train]\ngae_lambda = 2\n", "gae_lambda must be in"),
    ("c.toml", "[train]\nent_coef = nan\n", "ent_coef"),
    ("c.toml", '[train]\nlearning_rate = "fast"\n', "learning_rate"),
    ("c.toml", "[train]\nlog_std_init = 50\n", "log_std_init"),
    ("c.toml", "[train]\nlearning_rate_end = 2\n", "learning_rate_end must be in [0.0, 1.0]"),
    ("c.toml", '[train]\nlearning_rate_end = "low"\n', "learning_rate_end must be a number"),
    ("c.toml", "[train]\nlearning_rate_decay_start = 1000\n", "needs learning_rate_end"),
    (
        "c.toml",
        "[train]\ntotal_steps = 5000\nlearning_rate_end = 1e-5\nlearning_rate_decay_start = 5000\n",
        "learning_rate_decay_start must be an integer in [0, 4999]",
    ),
    (
        "c.toml",
        "[train]\ninit_log_std = -2.3\n",
        "init_log_std sets a fine-tuning's log std and needs init_from",
    ),
    (
        "c.toml",
        '[train]\ninit_from = "walk"\ninit_log_std = 9\n',
        "init_log_std must be in [-20.0, 5.0]",
    ),
    ("c.toml", "[train]\nmax_grad_norm = 0\n", "max_grad_norm"),
    ("c.toml", '[train]\nactivation = "sigmoid"\n', "activation"),
    ("c.toml", '[train]\nnormalize_obs = "yes"\n', "normalize_obs must be true or false"),
    ("c.toml", "[train]\nseed = -3\n", "seed"),
    ("c.toml", "[train]\ntotal_steps = 1.5\n", "total_steps"),
    ("c.toml", "[train]\nbatch_size = 1000\n", "multiple of batch_size"),
    ("c.toml", '[train]\npreset = "slow"\n', "unknown training preset 'slow'"),
    ("c.toml", '[env]\ntarget_speed = "fast"\n', "target_speed must be a number"),
    ("c.toml", "[env]\ntarget_speed = inf\n", "target_speed must be a finite number"),
    ("c.toml", "[env]\nmax_episode_steps = true\n", "max_episode_steps"),
    ("c.toml", '[env]\nseed = "0"\n', "seed must be an integer"),
    ("c.toml", "[env]\ntask = 3\n", "task must be one of"),
    ("c.toml", "[env.pushes]\nforce_x = nan\n", "pushes.force_x must be a finite force"),
    ("c.toml", '[env.pushes]\nforce_x = "10"\n', "pushes.force_x"),
    ("c.toml", '[env.pushes]\nrandom = "yes"\n', "pushes.random must be true or false"),
    ("c.toml", "[env.pushes]\ninterval = 0\n", "interval >= 1"),
    ("c.toml", "[env.pushes]\nstrength = 3\n", "unknown pushes keys ['strength']"),
    ("c.toml", "[env.command]\nvx_range = [0.5, 0.1]\n", "vx_range"),
    ("c.toml", '[env.command]\nvx_range = "fast"\n', "command.vx_range must be a list"),
    ("c.toml", '[env.command]\nvx_scale = "big"\n', "command.vx_scale must be a number"),
    ("c.toml", "[env.command]\nfixed = [9.0, 0.0, 0.0]\n", "v_x 9.0 is outside"),
    ("c.toml", "[env.command]\nschedule = [[1.0, 0.1, 0.0, 0.0]]\n", "start at 0"),
    ("c.toml", "[env.command]\nzero_prob = 2\n", "zero_prob"),
    ("c.toml", "[env.randomization]\nfriction = [0, 1]\n", "friction"),
    ("c.toml", "[env.randomization]\nmass_scale = 2\n", "mass_scale must be a list of 2"),
    ("c.toml", '[env.randomization]\nobs_noise = "lots"\n', "obs_noise"),
    ("c.toml", '[env.randomization]\nterrains = "plain"\n', "randomization.terrains"),
    ("c.toml", '[[env.randomization.terrains]]\nname = "lava"\n', "unknown terrain 'lava'"),
    ("c.toml", "[env.rewards]\nimitation = 0.5\n", "rewards.imitation + rewards.task must be 1"),
    ("c.toml", "[env\n", "not valid TOML"),
    ("c.toml", b"\xff\xfe\x00binary", "is not TOML text"),
]

# (zero-argument callable, text the ValueError must hold): the Python API
API_CASES = [
    (lambda: LormConfig(target_speed="fast"), "target_speed must be a number"),
    (lambda: LormConfig(target_speed=None), "target_speed"),
    (lambda: LormConfig(target_speed=True), "target_speed"),
    (lambda: LormConfig(l_max="1"), "l_max"),
    (lambda: LormConfig(task=3), "task must be one of"),
    (lambda: LormConfig(task=["fast"]), "task"),
    (lambda: LormConfig(servo="ideal"), "servo"),
    (lambda: LormConfig(heading_limit_deg="x"), "heading_limit_deg"),
    (lambda: LormConfig(tilt_limit_deg=nan), "tilt_limit_deg"),
    (lambda: LormConfig(max_episode_steps=1.5), "max_episode_steps"),
    (lambda: LormConfig(max_episode_steps=True), "max_episode_steps"),
    (lambda: LormConfig(substeps="8"), "substeps"),
    (lambda: LormConfig(action_scale=-1), "action_scale"),
    (lambda: LormConfig(com_height_limit=inf), "com_height_limit"),
    (lambda: LormConfig(seed=-1), "seed"),
    (lambda: LormConfig(seed=1.5), "seed"),
    (lambda: LormConfig(pushes={"force_x": "10"}), "pushes.force_x"),
    (lambda: LormConfig(pushes={"force_x": 1, "bogus": 2}), "unknown pushes keys ['bogus']"),
    (lambda: LormConfig(pushes=5), "pushes must be a PushConfig"),
    (lambda: LormConfig(pushes={"random": "yes"}), "pushes.random"),
    (lambda: LormConfig(pushes={"duration": 500}), "duration <= interval"),
    (lambda: LormConfig(pushes={"axes": "three"}), "pushes.axes"),
    (lambda: LormConfig(terrain={"name": "lava"}), "unknown terrain 'lava'"),
    (lambda: LormConfig(terrain={"angle": "steep"}), "terrain angle"),
    (lambda: LormConfig(terrain={"amplitude": nan}), "terrain amplitude"),
    (lambda: LormConfig(terrain="plain"), "terrain must be a TerrainConfig"),
    (lambda: LormConfig(terrain={"seed": -3}), "terrain seed"),
    (lambda: LormConfig(terrain={"bump_size": inf}), "bump_size"),
    (lambda: LormConfig(rewards={"imitation": "a"}), "rewards.imitation"),
    (lambda: LormConfig(rewards={"joints": nan}), "rewards.joints"),
    (lambda: LormConfig(command={"vx_range": [0, nan]}), "command.vx_range"),
    (lambda: LormConfig(command={"vx_range": [0]}), "command.vx_range"),
    (lambda: LormConfig(command={"fixed": ["a", 0, 0]}), "command.fixed"),
    (lambda: LormConfig(command={"fixed": [0.3, 0, 0], "schedule": [[0, 0, 0, 0]]}), "both"),
    (lambda: LormConfig(command={"schedule": [[0, 1]]}), "command.schedule"),
    (lambda: LormConfig(command={"schedule": 5}), "command.schedule"),
    (lambda: LormConfig(command={"schedule": [[0, 0, 0, 0], [0, 0, 0, 0]]}), "increase"),
    (lambda: LormConfig(command={"vy_sigma": inf}), "command.vy_sigma"),
    (lambda: LormConfig(command={"vx_weight": "a"}), "command.vx_weight"),
    (lambda: LormConfig(command={"resample_min": 0}), "resample_min"),
    (lambda: LormConfig(command={"reference": "x"}), "command.reference"),
    (lambda: LormConfig(command={"vx_kernel": "box"}), "command.vx_kernel"),
    (lambda: LormConfig(randomization={"mass_scale": [2, 1]}), "randomization.mass_scale"),
    (lambda: LormConfig(randomization={"kp_scale": [0.5, "x"]}), "randomization.kp_scale"),
    (lambda: LormConfig(randomization={"terrains": [{"nam": "plain"}]}), "unknown randomization"),
    (lambda: LormConfig(randomization={"terrains": 5}), "randomization.terrains"),
    (lambda: LormConfig(randomization={"ramp_steps": -1}), "randomization.ramp_steps"),
    (
        lambda: LormConfig(randomization={"terrains": [{}, {}], "terrain_weights": [1]}),
        "randomization.terrain_weights must be a list of 2",
    ),
    (
        lambda: LormConfig(randomization={"terrains": [{}], "terrain_weights": [0]}),
        "not all 0",
    ),
    (
        lambda: LormConfig(randomization={"terrains": [{}], "terrain_weights": ["x"]}),
        "randomization.terrain_weights must be numbers",
    ),
    (lambda: LormConfig(randomization={"latency_max": 2}), "randomization.latency_max"),
    (lambda: LormConfig(task="command", symmetry="reference"), "state-action symmetry"),
    (lambda: TerrainConfig(name=None), "unknown terrain None"),
    (lambda: TerrainConfig(angle=0.5), "terrain angle"),
    (lambda: PushConfig(force_y=-inf), "pushes.force_y"),
    (lambda: CommandConfig(vx_scale=None), "command.vx_scale"),
    (lambda: CommandConfig(vx_tent_floor=-2), "command.vx_tent_floor"),
    (lambda: RandomizationConfig(friction=(0, nan)), "randomization.friction"),
    (lambda: config_from_dict("x"), "an env config must be a table"),
    (lambda: config_from_dict({"taks": "fast"}), "unknown env config keys ['taks']"),
    (lambda: config_from_dict({"terrain": [1]}), "terrain must be a TerrainConfig"),
    (lambda: gym.make("lorm/DarwinOP-v0", target_speed=nan), "target_speed"),
    (lambda: gym.make("lorm/DarwinOP-v0", bogus=1), "unknown LormConfig keys ['bogus']"),
    (lambda: gym.make("lorm/DarwinOP-v0", pushes={"force_x": inf}), "pushes.force_x"),
    (lambda: gym.make("lorm/DarwinOP-v0", terrain={"name": "slopes", "angle": 1}), "angle"),
    (lambda: gym.make("lorm/DarwinOP-v0", config=5), "config must be a LormConfig"),
    (lambda: gym.make("lorm/DarwinOP-v0", config={"l_max": 0}), "l_max"),
    (lambda: get_preset("fast", gamma="a"), "gamma must be a number"),
    (lambda: get_preset("fast", gamma=nan), "gamma"),
    (lambda: get_preset("fast", learning_rate="a"), "learning_rate"),
    (lambda: get_preset("fast", seed=-1), "seed"),
    (lambda: get_preset("fast", warp=1), "unknown train config keys ['warp']"),
    (lambda: get_preset("nope"), "unknown training preset"),
    (lambda: get_preset(["fast"]), "unknown training preset"),
    (lambda: get_preset("fast", net_arch=(0,)), "net_arch"),
    (lambda: get_preset("fast", ent_coef=inf), "ent_coef"),
    (lambda: get_preset("fast", normalize_obs="yes"), "normalize_obs"),
    (lambda: get_preset("fast", total_steps=1.5), "total_steps"),
    (lambda: get_preset("fast", activation=None), "activation"),
    (lambda: get_preset("fast", num_envs=10**9), "num_envs"),
    (lambda: get_preset("fast", batch_size=7), "batch_size"),
    (lambda: TrainConfig(clip_range="x"), "clip_range"),
]


@pytest.fixture
def empty_cwd(tmp_path, monkeypatch, tiny_policy_files):
    """An empty working folder with the few input files the cases name; the work is stubbed."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "AFILE").write_text("not a folder\n")
    (tmp_path / "BAD.yaml").write_text("env: [unclosed\n")
    corrupt = tmp_path / "CORRUPT.zip"
    corrupt.write_bytes(b"garbage")
    corrupt.with_suffix(".json").write_text(tiny_policy_files)

    def work(*args, **kwargs):
        raise AssertionError("a bad input reached the work")

    import lorm.demo
    import lorm.evaluation.engine
    import lorm.evaluation.runner
    import lorm.experiments
    import lorm.export
    import lorm.export_onnx
    import lorm.reference.commanded
    import lorm.reference.record
    import lorm.training
    import lorm.viz.video

    for module, name in (
        (lorm.training, "train"), (lorm.evaluation.runner, "run_episode"),
        (lorm.demo, "run_demo"), (lorm.experiments, "run_experiment"),
        (lorm.evaluation.engine, "evaluate_engine"), (lorm.reference.record, "record_reference"),
        (lorm.reference.commanded, "record_reference_grid"), (lorm.viz.video, "render_still"),
        (lorm.export, "export_run"), (lorm.export_onnx, "export_onnx"),
    ):  # fmt: skip
        monkeypatch.setattr(module, name, work)
    return tmp_path


@pytest.fixture(scope="session")
def tiny_policy_files():
    """The metadata of a shipped policy (for a policy whose archive is corrupt)."""
    from lorm.policies import shipped_policies

    return shipped_policies()["fast-plain"].with_suffix(".json").read_text()


def _files(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*")}


def _assert_one_clear_line(rc, err: str, out: str, needle: str) -> None:
    lines = [line for line in err.splitlines() if line.strip()]
    assert rc not in (0, None), (rc, err)
    assert "Traceback" not in err, err
    assert len(lines) == 1, err
    assert "error:" in lines[0] and needle in lines[0], lines[0]
    assert out == "", out


@pytest.mark.parametrize(
    "argv, needle", CLI_CASES, ids=lambda v: " ".join(v) if isinstance(v, list) else None
)
def test_bad_command_line(argv, needle, empty_cwd, capsys):
    before = _files(empty_cwd)
    argv = [str(empty_cwd / "CORRUPT.zip") if a == "CORRUPT" else a for a in argv]
    rc = main(argv)
    captured = capsys.readouterr()
    _assert_one_clear_line(rc, captured.err, captured.out, needle)
    assert rc == 2
    assert _files(empty_cwd) == before, "a bad input wrote files"
    line = captured.err.strip()
    options = [a.split("=")[0] for a in argv if a.startswith("--")]
    # the line names the option to change, as written (or the stray value argparse found, or the
    # positional that is wrong: a policy that does not exist)
    named = any(option in line for option in options) or "unrecognized arguments" in line
    named = named or any(f"'{a}'" in line for a in argv[1:] if not a.startswith("-"))
    if options and (argv, needle) not in OPTION_NOT_NAMED:
        assert named, line


# Bad inputs whose one line does not yet name the option (a known defect, kept visible: strict,
# so that the case fails here once its message names the option and must leave this list).
OPTION_NOT_NAMED = [
    # 'fast-plain: the speed loop needs a commanded policy ...': lorm.export.rewrite_policy checks
    # the policy's task, inside the work, and the CLI prefixes the policy's name
    (["export", "fast-plain", "--speed-loop", "--out", "x.zip"], "needs a commanded policy"),
]


@pytest.mark.parametrize("argv, needle", OPTION_NOT_NAMED)
def test_bad_command_line_that_does_not_name_its_option_yet(argv, needle, empty_cwd, capsys):
    assert (argv, needle) in CLI_CASES
    assert main(argv) == 2
    line = capsys.readouterr().err.strip()
    assert needle in line and not any(a in line for a in argv if a.startswith("--")), line


@pytest.mark.parametrize("name, text, needle", CONFIG_CASES)
def test_bad_config_file(name, text, needle, empty_cwd, capsys):
    path = empty_cwd / name
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    before = _files(empty_cwd)
    rc = main(["train", "--config", name, "--out", "run"])
    captured = capsys.readouterr()
    _assert_one_clear_line(rc, captured.err, captured.out, needle)
    assert _files(empty_cwd) == before, "a bad config file wrote files"


@pytest.mark.parametrize("make, needle", API_CASES)
def test_bad_python_api_value(make, needle):
    with pytest.raises(ValueError) as info:
        make()
    assert needle in str(info.value) and "\n" not in str(info.value), str(info.value)


def test_corrupt_run_config_on_resume(empty_cwd, capsys):
    (empty_cwd / "run").mkdir()
    (empty_cwd / "run" / "config.json").write_text("{not json")
    before = _files(empty_cwd)
    rc = main(["train", "--out", "run", "--resume"])
    captured = capsys.readouterr()
    _assert_one_clear_line(rc, captured.err, captured.out, "--resume: the run's")
    assert _files(empty_cwd) == before
    (empty_cwd / "run" / "config.json").write_text(json.dumps([1, 2]))
    assert main(["train", "--out", "run", "--resume"]) == 2
    assert "no 'env' and 'train' tables" in capsys.readouterr().err


def test_an_unexpected_exception_is_a_bug_report(monkeypatch, capsys):
    import lorm.robot.info

    def broken(servo):
        raise KeyError("oops")

    monkeypatch.setattr(lorm.robot.info, "robot_info", broken)
    assert main(["info"]) == 1
    err = capsys.readouterr().err
    assert "Traceback" in err and "this is a bug in lorm" in err


def test_an_unreadable_file_is_one_line(empty_cwd, capsys):
    cfg = empty_cwd / "c.yaml"
    cfg.write_text("env: {}\n")
    if os.geteuid() == 0:
        pytest.skip("root reads every file")
    cfg.chmod(0)
    assert main(["train", "--config", "c.yaml", "--out", "run"]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_bad_input_in_a_real_process(tmp_path):
    """The console script's path: exit code 2 and one line, from a fresh interpreter."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    code = (
        "import sys; from lorm.cli import main\n"
        "for argv in (['eval', 'fast-plain', '--steps', '0'], ['train', '--out', 'r', '--noise', 'nan'],"
        " ['render-pose', '--out', 'x.gif']):\n"
        "    print(main(argv), file=sys.stderr)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=300)  # fmt: skip
    lines = proc.stderr.strip().splitlines()
    assert lines[1::2] == ["2", "2", "2"], proc.stderr
    assert all("error:" in line for line in lines[0::2]) and "Traceback" not in proc.stderr
    assert list(tmp_path.iterdir()) == []


def test_env_step_refuses_bad_actions():
    env = gym.make("lorm/DarwinOP-v0")
    env.reset(seed=0)
    for action in (np.full(12, nan), np.zeros(11), 3.0, ["a"] * 12, np.zeros((2, 12)), [None] * 12,
                   np.full(12, -inf), np.zeros(12, complex)):  # fmt: skip
        with pytest.raises(ValueError):
            env.step(action)
    obs, *_ = env.step(np.full(12, 1e300))  # huge but finite: clipped to the joint ranges
    assert np.all(np.isfinite(obs))
