"""Configs as dataclasses, their command lines derived from them.

Every setting is a dataclass field declared once, with its default and its help string in the field's
metadata (option() writes it; sim2d, which may not import land, writes the same dict by hand):

    num_samples: int = option(8192, "N, sampled action sequences", rule=flags.at_least(1))

parse(Config, argv) builds the argparse parser from the dataclass (a field that is itself a dataclass
becomes an argument group of its fields, with a prefix if it names one), checks every field (check())
and returns the config; argv(config) is the command line that gives it back, which the orchestrators
print for each stage they run. Our own helper over argparse rather than tyro (a new dependency) or
draccus (lerobot's: its `--planner.num_samples=8192` and `--sim=true` would change the commands users
already type).

Metadata keys: help; rule (a land/flags.py (test, what) pair, for a value not None); choices; flag (the
option's name, e.g. "--no-fused-kernels" for a bool that defaults to True); metavar; required;
exclusive (a group name: at most one of its options, exactly one if one of them is required);
cli=False (not an option: set by the script); prefix and title (for a nested dataclass field).
"""

import argparse
import dataclasses
import typing
from dataclasses import MISSING, fields, is_dataclass

from . import flags


def option(default=MISSING, help: str = "", **metadata):
    """A dataclass field with its help (and any metadata key above); a list default is copied per instance."""
    metadata["help"] = help
    if isinstance(default, list):
        return dataclasses.field(default_factory=lambda: list(default), metadata=metadata)
    return dataclasses.field(default=default, metadata=metadata)


def nested(cls, title: str = "", prefix: str = "", default=None):
    """A field holding another config (by default cls(); `default` gives other defaults, e.g. a study's
    smaller N), its options in a group titled `title` (default: cls's docstring), named prefix + field."""
    make = (lambda: dataclasses.replace(default)) if default is not None else cls
    return dataclasses.field(default_factory=make, metadata={"title": title, "prefix": prefix})


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """The module docstring as written; each option's default after its help."""

    def _get_help_string(self, action):
        text = action.help or ""
        default = action.default
        unset = default is None or isinstance(default, bool) or default in ([], "", argparse.SUPPRESS)
        if "%(default)" not in text and not unset and action.option_strings:
            text += f" (default: {' '.join(map(str, default)) if isinstance(default, list) else default})"
        return text


def _base(t):
    """int for int, int | None, list[int] ..., and whether it is a list."""
    args = [a for a in typing.get_args(t) if a is not type(None)]
    if typing.get_origin(t) is list:
        return (args[0] if args else str), True
    if len(args) == 1:  # X | None
        return _base(args[0])
    return t, False


class Option(typing.NamedTuple):
    field: dataclasses.Field
    dest: str  # the argparse dest: the nested configs' prefixes + the field's name
    flag: str
    value: object
    type: type


def _walk(config, prefix: str = ""):
    """Every Option of a config instance, nested configs' included, in order; ("group", title) and
    ("end",) around a nested config's options."""
    hints = typing.get_type_hints(type(config))
    for f in fields(config):
        m, value = f.metadata, getattr(config, f.name)
        if is_dataclass(hints[f.name]):
            yield "group", m.get("title") or hints[f.name].__doc__
            yield from _walk(value, prefix + m.get("prefix", ""))
            yield ("end",)
        elif m.get("cli", True) and "help" in m:
            dest = prefix + f.name
            yield Option(f, dest, m.get("flag") or "--" + dest.replace("_", "-"), value, hints[f.name])


def options(config) -> list[Option]:
    return [item for item in _walk(config) if isinstance(item, Option)]


def parser(cls, description: str = "") -> argparse.ArgumentParser:
    """The argparse parser of cls's options, their defaults those of cls()."""
    p = flags.Parser(description=description, formatter_class=HelpFormatter)
    required = {o.field.metadata["exclusive"] for o in options(cls()) if o.field.metadata.get("exclusive")
                and o.field.metadata.get("required")}
    groups, exclusive = [p], {}
    for item in _walk(cls()):
        if not isinstance(item, Option):
            if item[0] == "group":
                groups.append(p.add_argument_group(item[1]) if item[1] else groups[-1])
            else:
                groups.pop()
            continue
        f, dest, flag, default, hint = item
        m, where = f.metadata, groups[-1]
        if m.get("exclusive"):
            if m["exclusive"] not in exclusive:
                exclusive[m["exclusive"]] = where.add_mutually_exclusive_group(required=m["exclusive"] in required)
            where = exclusive[m["exclusive"]]
        kwargs = dict(dest=dest, help=m["help"], default=default)
        base, is_list = _base(hint)
        if base is bool:
            kwargs["action"] = "store_false" if default else "store_true"
        else:
            kwargs.update(type=base, metavar=m.get("metavar"), choices=m.get("choices"))
            if is_list:
                kwargs["nargs"] = "+"
            if m.get("required") and not m.get("exclusive"):
                kwargs["required"] = True
        where.add_argument(flag, **kwargs)
    return p


def _build(cls, values: dict, prefix: str = ""):
    hints, kwargs = typing.get_type_hints(cls), {}
    for f in fields(cls):
        if is_dataclass(hints[f.name]):
            kwargs[f.name] = _build(hints[f.name], values, prefix + f.metadata.get("prefix", ""))
        elif "help" in f.metadata and f.metadata.get("cli", True) and prefix + f.name in values:
            kwargs[f.name] = values[prefix + f.name]
    return cls(**kwargs)


def _given(value) -> bool:
    return value not in (None, False, "", [])


def check(config) -> None:
    """ValueError naming the option of the first value that is missing (required), breaks its rule or
    its choices, or shares an exclusive group with another; then each config's own validate() (checks
    across fields), nested configs' first. A config built in code gets the command line's checks."""
    groups = {}
    for f, _, flag, value, _ in options(config):
        m = f.metadata
        if m.get("exclusive"):
            groups.setdefault(m["exclusive"], []).append((flag, _given(value), m.get("required")))
        elif m.get("required") and not _given(value):
            raise ValueError(f"{flag} is required")
        for v in value if isinstance(value, list) else [value]:
            if m.get("rule") and v is not None and not m["rule"][0](v):
                raise ValueError(f"{flag} must be {m['rule'][1]}, not {v}")
            if m.get("choices") and v is not None and v not in m["choices"]:
                raise ValueError(f"{flag} must be one of {', '.join(map(str, m['choices']))}, not {v}")
    for members in groups.values():
        given = [flag for flag, is_given, _ in members if is_given]
        if len(given) > 1:
            raise ValueError(f"{' and '.join(given)} exclude each other")
        if not given and any(required for *_, required in members):
            raise ValueError(f"give one of {' or '.join(flag for flag, *_ in members)}")
    for f in fields(config):
        if is_dataclass(getattr(config, f.name)) and hasattr(getattr(config, f.name), "validate"):
            getattr(config, f.name).validate()
    if hasattr(config, "validate"):
        config.validate()


def parse(cls, argv=None, description: str = ""):
    """The config that a command line gives; argparse's one-line error (exit 2) for a bad one."""
    p = parser(cls, description)
    config = _build(cls, vars(p.parse_args(argv)))
    try:
        check(config)
    except ValueError as e:
        p.error(str(e))
    return config


def argv(config) -> list[str]:
    """The options that give `config`: those that differ from the defaults (type(config)()'s), for
    printing and re-running."""
    out, defaults = [], {o.dest: o.value for o in options(type(config)())}
    for _, dest, flag, value, _ in options(config):
        if value == defaults[dest]:
            continue
        if isinstance(value, bool):
            out.append(flag)
        elif isinstance(value, list):
            out += [flag, *map(str, value)]
        else:
            out += [flag, str(value)]
    return out
