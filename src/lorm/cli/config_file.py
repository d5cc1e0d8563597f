"""The TOML/YAML config files of ``lorm train --config``: ``[env]`` and ``[train]`` tables (every key
a field of :class:`lorm.envs.LormConfig` or :class:`lorm.training.TrainConfig`), optionally over a
``base`` file, table by table."""

from __future__ import annotations

from pathlib import Path

from lorm.cli.common import CliError, one_line


def read_config_file(path: str | Path, *, _chain: tuple[Path, ...] = ()) -> dict:
    """The ``env`` and ``train`` tables of a TOML/YAML config file. A file may start from another,
    ``base = "OTHER.toml"`` (a path relative to the file): its tables are merged over the base's,
    key by key and table by table (an array, e.g. the terrains, replaces the base's whole)."""
    p = Path(path)
    if not p.is_file():
        raise CliError(f"--config: config file {path!r} not found (or not a file)")
    import tomllib

    import yaml

    kind = "TOML" if p.suffix == ".toml" else "YAML"
    try:
        text = p.read_text(encoding="utf-8")
        data = tomllib.loads(text) if kind == "TOML" else yaml.safe_load(text)
    except UnicodeDecodeError:
        raise CliError(f"--config: config file {p} is not {kind} text") from None
    except (tomllib.TOMLDecodeError, yaml.YAMLError) as exc:
        raise CliError(f"--config: config file {p} is not valid {kind}: {one_line(exc)}") from None
    if not isinstance(data, dict):
        raise CliError(
            f"--config: config file {p} must hold a mapping with 'env' and/or 'train' sections"
        )
    unknown = set(data) - {"base", "env", "train"}
    if unknown:
        raise CliError(
            f"--config: config file {p} has unknown sections {sorted(map(str, unknown))}; "
            "valid: base, env, train"
        )
    base = data.pop("base", None)
    for section, value in data.items():
        if value is not None and not isinstance(value, dict):
            raise CliError(
                f"--config: section {section!r} of {p} must be a table of options; got {value!r}"
            )
    tables = {k: v or {} for k, v in data.items()}
    if base is None:
        return tables
    if not isinstance(base, str) or not base:
        raise CliError(f"--config: base in config file {p} must name a config file; got {base!r}")
    chain = (*_chain, p)
    base_path = p.parent / base
    if not base_path.is_file():
        raise CliError(f"--config: base {base!r} of config file {p} not found (no {base_path})")
    if any(base_path.samefile(q) for q in chain):
        raise CliError(
            f"--config: base {base!r} of config file {p} is a cycle: "
            + " -> ".join(map(str, (*chain, base_path)))
        )
    return _merged(read_config_file(base_path, _chain=chain), tables)


def _merged(base: dict, over: dict) -> dict:
    """``over``'s keys replace ``base``'s; a table in both is merged the same way."""
    out = dict(base)
    for key, value in over.items():
        both = isinstance(value, dict) and isinstance(base.get(key), dict)
        out[key] = _merged(base[key], value) if both else value
    return out
