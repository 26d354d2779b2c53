"""Command-line flags generated from a config dataclass, so every key has a flag.

``add_config_flags(parser, PackConfig, "pack", helps)`` adds ``--volume-fraction``
for the field ``volume_fraction`` (tuples take several values, booleans get
``--x/--no-x``); ``config_from_args`` reads ``--config FILE.toml`` (its
``[section]`` table) and applies the flags that were given on top.
"""

from __future__ import annotations

import argparse
import dataclasses
import types
import typing
from typing import Any, Literal

from ..config import from_mapping, load_toml, override, section as config_section


def _base(tp: Any) -> Any:
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return args[0]
    return tp


def add_config_flags(parser: argparse.ArgumentParser, cls: type, helps: dict[str, str],
                     metavars: dict[str, tuple[str, ...]] | None = None) -> None:
    """Add one flag per field of ``cls``; ``metavars`` names the values of tuple fields."""
    metavars = metavars or {}
    hints = typing.get_type_hints(cls)
    defaults = {f.name: f.default for f in dataclasses.fields(cls)}
    group = parser.add_argument_group("configuration keys (also settable in the config file)")
    for name, tp in hints.items():
        flag = "--" + name.replace("_", "-")
        tp = _base(tp)
        origin = typing.get_origin(tp)
        default = defaults[name]
        help_text = helps.get(name, "")
        if default is not None and default is not dataclasses.MISSING:
            shown = " ".join(map(str, default)) if isinstance(default, tuple) else default
            help_text += f" [default: {shown}]"
        kw: dict[str, Any] = dict(dest=name, default=None, help=help_text)
        if tp is bool:
            group.add_argument(flag, action=argparse.BooleanOptionalAction, **kw)
        elif origin is Literal:
            group.add_argument(flag, choices=typing.get_args(tp), **kw)
        elif origin is tuple:
            args = typing.get_args(tp)
            n = "+" if (len(args) == 2 and args[1] is Ellipsis) else len(args)
            meta = metavars.get(name, name.upper() if n == "+" else tuple(f"{name.upper()}{i + 1}" for i in range(n)))
            group.add_argument(flag, nargs=n, type=args[0], metavar=meta, **kw)
        else:
            group.add_argument(flag, type=tp, metavar=name.upper(), **kw)


def config_from_args(cls: type, name: str, args: argparse.Namespace, allowed_tables: tuple[str, ...]) -> Any:
    """The ``[name]`` table of ``args.config`` (if given) overridden by the flags given."""
    data = {}
    if getattr(args, "config", None):
        data = config_section(load_toml(args.config), name, allowed_tables)
    cfg = from_mapping(cls, data, name)
    values = {f.name: getattr(args, f.name, None) for f in dataclasses.fields(cls)}
    values = {k: (tuple(v) if isinstance(v, list) else v) for k, v in values.items()}
    return override(cfg, name, **values)
