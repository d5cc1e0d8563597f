"""Property-based tests: random and adversarial values (NaN, inf, huge, wrong types and shapes)
thrown at the config builders, the command line and ``env.step``. Each gives a valid result or
one clear ``ValueError`` line (exit code 2 on the command line), never another exception, a
traceback or a NaN in an observation."""

from __future__ import annotations

import dataclasses
import math

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import lorm.envs  # noqa: F401  (registers lorm/DarwinOP-v0)
from lorm.envs.config import (
    CommandConfig,
    LormConfig,
    PushConfig,
    RandomizationConfig,
    RewardWeights,
    config_from_dict,
)
from lorm.terrain import TerrainConfig
from lorm.training import TrainConfig, get_preset

FAST = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])

# Adversarial scalars: special floats, huge and tiny numbers, wrong types.
SCALARS = st.one_of(
    st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1e308, 1e-308, 0, -1, 2**64, True]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.text(max_size=5),
    st.none(),
    st.booleans(),
)
VALUES = st.one_of(
    SCALARS,
    st.lists(SCALARS, max_size=4),
    st.dictionaries(st.text(max_size=4), SCALARS, max_size=2),
)


def _fields(cls) -> list[str]:
    return [f.name for f in dataclasses.fields(cls)]


def _one_value_error(build, given: dict | None = None) -> object | None:
    """Run ``build``: a result, or None after one single-line ValueError (any other exception
    fails the test) that names one of the keys of ``given`` (the fields it was given, nested
    tables' keys included), the option or field a user must change."""
    try:
        return build()
    except ValueError as exc:
        message = str(exc)
        assert message and "\n" not in message, repr(exc)
        if given:
            assert any(key in message for key in _keys(given)), (message, given)
        return None


ALSO_NAMED = {"name": "terrain"}  # TerrainConfig.name's errors say "unknown terrain ..."


def _keys(table: dict) -> list[str]:
    keys = []
    for key, value in table.items():
        keys += [str(key), *([ALSO_NAMED[key]] if key in ALSO_NAMED else [])]
        if isinstance(value, dict):
            keys += _keys(value)
    return keys


def assert_holds_what_was_given(cfg, table: dict, path: str = "") -> None:
    """An accepted table is taken as given: each field of ``cfg`` named in ``table`` holds its
    value (a list as a tuple, a nested table field by field); an unknown key is never accepted."""
    for key, value in table.items():
        where = f"{path}{key}"
        assert key in _fields(type(cfg)), f"unknown key {where!r} accepted"
        held = getattr(cfg, key)
        if isinstance(value, dict) and dataclasses.is_dataclass(held):
            assert_holds_what_was_given(held, value, f"{where}.")
        elif isinstance(value, list):
            assert held == tuple(value) or held == value, (where, value, held)
        else:
            assert held == value, (where, value, held)  # (a NaN taken in is never equal)
            if isinstance(value, float):
                assert math.isfinite(value), (where, value)  # an inf taken in


def _tables(cls, extra_values=VALUES):
    """Random tables of some of ``cls``'s fields (plus an unknown key now and then)."""
    keys = st.sampled_from([*_fields(cls), "bogus"])
    return st.dictionaries(keys, extra_values, max_size=4)


NESTED = {"terrain": TerrainConfig, "pushes": PushConfig, "command": CommandConfig,
          "randomization": RandomizationConfig, "rewards": RewardWeights}  # fmt: skip


@FAST
@example(top={"target_speed": 0.2}, nested={"pushes": {"force_x": 5.0}, "terrain": {"seed": 3}})
@example(top={"target_speed": math.nan}, nested={"command": {"zero_prob": math.inf}})
@example(top={"bogus": 1}, nested={"rewards": {"bogus": 0.5}})
@given(
    top=_tables(LormConfig),
    nested=st.dictionaries(
        st.sampled_from(list(NESTED)),
        st.one_of(*(_tables(cls) for cls in NESTED.values()), VALUES),
        max_size=3,
    ),
)
def test_config_from_dict_is_valid_or_one_value_error(top, nested):
    table = {**top, **nested}
    cfg = _one_value_error(lambda: config_from_dict(table), table)
    if cfg is not None:
        assert isinstance(cfg, LormConfig)
        assert_holds_what_was_given(cfg, table)
        assert math.isfinite(cfg.target_speed) and math.isfinite(cfg.action_noise_std)
        assert all(isinstance(getattr(cfg, n), cls) for n, cls in NESTED.items())


@FAST
@given(cls=st.sampled_from([TerrainConfig, PushConfig, CommandConfig, RandomizationConfig]),
       data=st.data())  # fmt: skip
def test_nested_configs_are_valid_or_one_value_error(cls, data):
    table = data.draw(_tables(cls).map(lambda t: {k: v for k, v in t.items() if k != "bogus"}))
    cfg = _one_value_error(lambda: cls(**table), table)
    if cfg is not None:
        assert_holds_what_was_given(cfg, table)


@FAST
@given(_tables(TrainConfig))
def test_training_configs_are_valid_or_one_value_error(overrides):
    cfg = _one_value_error(lambda: get_preset("fast", **overrides), overrides)
    if cfg is not None:
        assert_holds_what_was_given(cfg, overrides)
        assert 0 < cfg.gamma <= 1 and 0 <= cfg.gae_lambda <= 1 and 0 < cfg.clip_range <= 1
        assert 0 <= cfg.ent_coef <= 1 and math.isfinite(cfg.learning_rate)


@FAST
@given(st.sampled_from(["target_speed", "l_max", "action_noise_std", "seed", "terrain", "task"]),
       VALUES)  # fmt: skip
def test_gym_make_kwargs_are_valid_or_one_value_error(name, value):
    # Only the config is built here (making the env would build a model for each example).
    from lorm.envs.config import replace_config

    cfg = _one_value_error(lambda: replace_config(LormConfig(), **{name: value}), {name: value})
    if cfg is not None:
        assert_holds_what_was_given(cfg, {name: value})


# --- the command line ---------------------------------------------------------------------------
class _Reached(BaseException):
    """The command line accepted its input and started the work (stubbed)."""


FLAG_VALUES = st.one_of(
    st.sampled_from(["nan", "inf", "-inf", "1e309", "-1", "0", "0.5", "1", "3", "abc", "", "1e3",
                     "plain", "uneven", "slopes", "x.mp4", "x.png", "run", "--", "-5.5", "999999"]),
    st.from_regex(r"-?[0-9]{1,4}(\.[0-9]{1,3})?", fullmatch=True),
)  # fmt: skip
COMMANDS = {
    "train": ["--out", "--total-steps", "--seed", "--num-envs", "--task", "--target-speed", "--noise",
              "--l-max", "--w-imitation", "--push", "--push-axes", "--terrain", "--angle",
              "--amplitude", "--terrain-seed", "--max-episode-steps", "--checkpoint-every"],
    "eval": ["--steps", "--seed", "--task", "--target-speed", "--noise", "--push", "--push-fixed",
             "--terrain", "--angle", "--amplitude", "--mass-scale", "--friction", "--kp-scale",
             "--video", "--plots", "--servo", "--symmetry"],
    "render-pose": ["--out", "--x", "--width", "--height", "--terrain", "--angle", "--amplitude"],
    "experiment": ["--seeds", "--total-steps", "--eval-steps", "--num-envs", "--out"],
}  # fmt: skip
FIXED = {"eval": ["fast-plain"], "experiment": ["run", "table4-symmetry"], "train": [],
         "render-pose": []}  # fmt: skip


@st.composite
def argvs(draw):
    command = draw(st.sampled_from(list(COMMANDS)))
    argv = [command, *FIXED[command]]
    for _ in range(draw(st.integers(0, 4))):
        argv.append(draw(st.sampled_from(COMMANDS[command])))
        argv += draw(st.lists(FLAG_VALUES, min_size=0, max_size=2))
    return argv


# Where the work of each subcommand starts, past the validation of its input: (module, name).
WORK = (
    ("lorm.training", "train"), ("lorm.evaluation.runner", "run_episode"),
    ("lorm.experiments", "run_experiment"), ("lorm.experiments.report", "write_report"),
    ("lorm.viz.video", "render_still"), ("lorm.robot.model", "build_model"),
    ("lorm.robot.info", "robot_info"), ("lorm.demo", "run_demo"),
    ("lorm.evaluation.engine", "evaluate_engine"), ("lorm.reference.record", "record_reference"),
    ("lorm.reference.commanded", "record_reference_grid"),
    ("lorm.viz.plots", "plot_reference_cycle"), ("lorm.viz.plots", "write_all_plots"),
    ("lorm.export", "export_run"), ("lorm.export", "refresh_regression"),
    ("lorm.export", "rewrite_policy"),
    ("lorm.export_onnx", "export_onnx"), ("lorm.viz.viewer", "PolicyScene"),
    ("lorm.viz.viewer", "RolloutScene"), ("lorm.viz.viewer", "LiveViewer"),
)  # fmt: skip


def _offline_getaddrinfo(real):
    """socket.getaddrinfo without the network: numeric and local names only (lorm view's --host
    check would otherwise ask DNS about random text)."""
    import socket

    def lookup(host, port, *args, **kwargs):
        if host in ("localhost", "") or all(c in "0123456789.:abcdefABCDEF" for c in str(host)):
            try:
                return real(host or None, port, *args, flags=socket.AI_NUMERICHOST, **kwargs)
            except (socket.gaierror, UnicodeError):
                if host != "localhost":
                    raise
                return real("127.0.0.1", port, *args, **kwargs)
        raise socket.gaierror(socket.EAI_NONAME, "Name or service not known")

    return lookup


@pytest.fixture(scope="module")
def cli_up_to_validation(tmp_path_factory):
    """(main(), its working folder): main() with the work of every subcommand replaced by
    _Reached, the shipped policy loaded once, run in an empty folder that must stay empty."""
    import functools
    import importlib
    import socket

    import lorm.cli
    import lorm.policies
    from lorm.cli import main

    def reached(*args, **kwargs):
        raise _Reached

    mp = pytest.MonkeyPatch()
    # every module imported before any is patched: lorm.robot.info binds lorm.robot.model's
    # build_model at import, and imported under the patch it kept the stub for later test files
    modules = [importlib.import_module(module) for module, _ in WORK]
    for module, (_, name) in zip(modules, WORK, strict=True):
        mp.setattr(module, name, reached)
    mp.setattr(lorm.policies, "load_policy", functools.lru_cache(lorm.policies.load_policy))
    mp.setattr(socket, "getaddrinfo", _offline_getaddrinfo(socket.getaddrinfo))
    parser = lorm.cli.build_parser()  # one parser for every call (building it is the slow part)
    mp.setattr(lorm.cli, "build_parser", lambda: parser)
    folder = tmp_path_factory.mktemp("cli")
    mp.chdir(folder)
    yield main, folder
    mp.undo()


@pytest.fixture(scope="module")
def stubbed_cli(cli_up_to_validation):
    """main() with the work replaced by _Reached and the shipped policy loaded once."""
    return cli_up_to_validation[0]


@settings(max_examples=40, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])  # fmt: skip
@given(argv=argvs())
def test_the_command_line_accepts_or_refuses_in_one_line(argv, stubbed_cli, capsys):
    try:
        rc = stubbed_cli(argv)
    except _Reached:
        capsys.readouterr()
        return
    err = capsys.readouterr().err
    assert "Traceback" not in err, (argv, err)
    assert rc == 2, (argv, rc, err)
    lines = [line for line in err.splitlines() if line.strip() and "warning:" not in line]
    assert len(lines) == 1 and "error:" in lines[0], (argv, err)


def _subcommands():
    from lorm.cli import build_parser
    from lorm.cli_reference import subcommands

    return {name: parser for name, (parser, _) in subcommands(build_parser()).items()}


SUBCOMMANDS = _subcommands()
# Every option that takes a value, of every subcommand, from the parser itself.
OPTIONS = [
    (name, action)
    for name, parser in SUBCOMMANDS.items()
    for action in parser._actions
    if action.option_strings and action.nargs != 0 and action.help != "==SUPPRESS=="
]
# Valid values for the positional arguments without choices (those with choices are drawn).
POSITIONAL = {"policy": "fast-plain", "source": "fast-plain", "name": "table4-symmetry"}
ADVERSARIAL = st.one_of(
    st.sampled_from(["nan", "NaN", "inf", "-inf", "+inf", "1e309", "-1e309", "1e308", "-1", "-0",
                     "0", "-5.5", "1e18", "99999999999999999999", "", " ", "abc", "None", "True",
                     "[1, 2]", "{}", "0x10", "1_000", "½", "-", "x.png", "x.zip", "run"]),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-(2**80), 2**80).map(str),
    st.text(max_size=8),
)  # fmt: skip


# The options a subcommand requires, with a valid value, and the positionals that go together
# (experiment list / report take no NAME, run / table need one; view needs a POLICY or --rollout):
# an option's value is tried on a command line that is valid without it, so that a refusal is the
# value's, not a missing --out's. (Keyed by the command, or the command and its first positional.)
REQUIRED = {"train": ["--out", "run"], "render-pose": ["--out", "x.png"],
            "export": ["--out", "x.zip"], ("experiment", "report"): ["--shipped"]}  # fmt: skip
NAMELESS = {("experiment", "list"), ("experiment", "report")}


def _positionals(command: str, pick: int) -> list[str]:
    argv = []
    for action in SUBCOMMANDS[command]._actions:
        if action.option_strings:
            continue
        if action.choices:
            argv.append(list(action.choices)[pick % len(action.choices)])
        elif action.nargs != "?" or (command, argv[-1] if argv else None) not in NAMELESS:
            argv.append(POSITIONAL[action.dest])
    return argv


def _base(command: str, pick: int, option: str) -> tuple[list[str], bool]:
    """A command line of ``command`` without ``option``, and whether it is valid as it stands
    (not when ``option`` is the one it requires)."""
    positionals = _positionals(command, pick)
    key = (command, positionals[0]) if positionals else command
    required = REQUIRED.get(key, REQUIRED.get(command, []))
    if option in required:
        return [command, *positionals], False
    return [command, *positionals, *required], True


def _given(action, values: list[str]) -> list[str]:
    """``values`` cut or repeated to what the option takes."""
    n = action.nargs
    count = 1 if n in (None, "?") else n if isinstance(n, int) else len(values)
    return [values[k % len(values)] for k in range(count)]


@pytest.mark.parametrize(
    ("command", "action"), OPTIONS, ids=[f"{c} {a.option_strings[0]}" for c, a in OPTIONS]
)
@settings(max_examples=4, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])  # fmt: skip
@example(values=["nan"], pick=0)
@example(values=["inf"], pick=1)
@example(values=["-inf"], pick=2)
@example(values=["1e309"], pick=3)
@example(values=["-1"], pick=0)
@example(values=[""], pick=1)
@example(values=["abc"], pick=2)
@given(values=st.lists(ADVERSARIAL, min_size=1, max_size=3), pick=st.integers(0, 11))
def test_every_option_of_every_subcommand_refuses_bad_values_in_one_line(
    command, action, values, pick, cli_up_to_validation, capsys
):
    """Adversarial values for each option that takes one, through main() up to the validation:
    accepted (the stubbed work is reached, or a listing is printed) or refused with exit code 2
    in exactly one line that names the option; never a traceback, and nothing is written. What an
    option of numbers accepts is a finite number (a seed: an integer >= 0)."""
    main, folder = cli_up_to_validation
    base, valid = _base(command, pick, action.option_strings[0])
    if valid:
        try:  # the command line without the option is valid (reaches the work or lists)
            assert main(base) in (None, 0), base
        except _Reached:
            pass
        capsys.readouterr()
    argv = [*base, action.option_strings[0], *_given(action, values)]
    try:
        rc = main(argv)
    except _Reached:
        rc = None
    out, err = capsys.readouterr()
    assert "Traceback" not in err, (argv, err)
    assert list(folder.iterdir()) == [], (argv, "wrote", list(folder.iterdir()))
    given = _given(action, values)
    if rc in (None, 0):  # valid input: the work (stubbed) would start, or --help / a listing
        if _takes_numbers(action):
            numbers = [float(v) for v in given]  # it parsed them, so they are numbers
            assert all(math.isfinite(x) for x in numbers), (argv, "accepted")
            if action.dest in ("seed", "seeds"):
                assert all(x >= 0 and x == int(x) for x in numbers), (argv, "accepted")
        return
    lines = [line for line in err.splitlines() if line.strip()]
    assert rc == 2, (argv, rc, err)
    assert len(lines) == 1 and lines[0].startswith("lorm: error: "), (argv, err)


def _takes_numbers(action) -> bool:
    """Whether the option's values are numbers: argparse's int / float, or lorm.cli.common's
    checked ``integer(...)`` / ``number(...)`` types."""
    return action.type in (int, float) or getattr(action.type, "__name__", "") in (
        "integer",
        "number",
    )


# --- env.step -----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def env():
    e = gym.make("lorm/DarwinOP-v0")
    yield e
    e.close()


ACTIONS = st.one_of(
    st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), min_size=12, max_size=12),
    st.lists(st.floats(-1e6, 1e6), min_size=12, max_size=12),
    st.lists(st.floats(-1, 1), min_size=0, max_size=14),
    st.lists(SCALARS, min_size=12, max_size=12),
    SCALARS,
)


def _action_by_hand(action) -> str:
    """'valid', 'invalid' or 'either' for an action, from the rule in plain Python."""
    if not isinstance(action, list | tuple) or len(action) != 12:
        return "invalid"
    if any(x is None or isinstance(x, str) for x in action):
        return "invalid"
    if any(isinstance(x, float) and not math.isfinite(x) for x in action):
        return "invalid"
    if all(isinstance(x, int | float) and not isinstance(x, bool) for x in action) and all(
        -(2**63) <= x < 2**63 for x in action if isinstance(x, int)
    ):
        return "valid"
    return "either"


def test_the_action_rule_by_hand():
    assert _action_by_hand([0.5] * 12) == _action_by_hand([1] * 11 + [1e6]) == "valid"
    assert _action_by_hand([0.5] * 11) == _action_by_hand(3.0) == "invalid"
    assert _action_by_hand([0.5] * 11 + [math.nan]) == "invalid"
    assert _action_by_hand([0.5] * 11 + [None]) == _action_by_hand([0.5] * 11 + ["a"]) == "invalid"
    assert _action_by_hand([True] * 12) == _action_by_hand([0.5] * 11 + [2**64]) == "either"


@settings(max_examples=40, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])  # fmt: skip
@example(actions=[[0] * 12, [1] * 6 + [-1] * 6], seed=0)  # integers are numbers
@example(actions=[[1e6] * 12, [0.5] * 11 + [math.nan], [0.1] * 13], seed=1)
@given(actions=st.lists(ACTIONS, min_size=1, max_size=3), seed=st.integers(0, 2**16))
def test_env_step_is_finite_or_one_value_error(actions, seed, env):
    """An action of 12 finite real numbers (Python ints within int64, or floats) is stepped and
    gives a finite observation and reward; one that is not 12 values, or holds a NaN, an inf, a
    string or None, is refused with a ValueError. (Booleans and ints beyond int64 mixed with
    floats: either, in one line.)"""
    obs, _ = env.reset(seed=seed)
    assert np.all(np.isfinite(obs))
    for action in actions:
        verdict = _action_by_hand(action)
        try:
            result = env.step(action)
        except ValueError as exc:
            assert str(exc) and "\n" not in str(exc), repr(exc)
            assert verdict != "valid", (action, "refused", str(exc))
            continue
        assert verdict != "invalid", (action, "accepted")
        obs, reward, terminated, truncated, info = result
        assert obs.shape == env.observation_space.shape
        assert np.all(np.isfinite(obs)), (action, obs)
        assert math.isfinite(reward)
        if terminated or truncated:
            break
