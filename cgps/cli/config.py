"""The robot's configuration from the command line: ``--config FILE`` then ``--set NAME=VALUE``.

One mechanism for ``cgps run`` and ``cgps reproduce``: the controller's
configuration (cgps.robot.controller.ControllerConfig, a tree of frozen
dataclasses) starts from its defaults, or from a file (a ``results.json``,
whose ``config.controller`` it takes, or a TOML file with the same
settings, at its top or under ``[controller]``), and each ``--set`` then
changes one field, typed by the field (``--set gp.size=36``).  A name that
is not a field is refused with the list of the valid ones.
"""

from __future__ import annotations

import argparse
from typing import Any

from ..common import ConfigError, field_names, from_dict, load_config, override


def add_options(parser: argparse.ArgumentParser) -> None:
    """``--config FILE`` and ``--set NAME=VALUE`` (repeatable) on a command's parser."""
    g = parser.add_argument_group("configuration (the controller's settings)")
    g.add_argument("--config", metavar="FILE", default=None,
                   help="settings from a results.json (its config) or a TOML file")
    g.add_argument("--set", metavar="NAME=VALUE", action="append", default=[], dest="settings",
                   help="change one setting, e.g. --set gp.size=36 (repeatable; "
                        "--set help lists the names)")


def controller_section(d: dict[str, Any]) -> dict[str, Any]:
    """The controller's settings in what ``load_config`` read (results.json or TOML)."""
    if "controller" in d:
        if not isinstance(d["controller"], dict):
            raise ConfigError("the config's 'controller' is not a table of settings")
        return d["controller"]
    return d


def resolve(args: argparse.Namespace, base=None, cls=None):
    """The ControllerConfig (or ``cls``) that ``--config`` and ``--set`` describe (``base`` or defaults first)."""
    from ..robot.controller import ControllerConfig

    cls = cls or (type(base) if base is not None else ControllerConfig)
    if "help" in args.settings:
        raise ConfigError("settings: " + ", ".join(field_names(cls)))
    cfg = base if base is not None else cls()
    if args.config:
        cfg = from_dict(cls, controller_section(load_config(args.config)))
    return override(cfg, args.settings)


def given(args: argparse.Namespace) -> bool:
    """Whether the command line names any setting (to refuse it on a resume that fixes them)."""
    return bool(args.config or args.settings)


def override_only(args: argparse.Namespace, base=None, cls=None):
    """``base`` (or the defaults of ``cls``) changed by ``--set``; ``--config`` already read by the caller."""
    from ..robot.controller import ControllerConfig

    cls = cls or (type(base) if base is not None else ControllerConfig)
    if "help" in args.settings:
        raise ConfigError("settings: " + ", ".join(field_names(cls)))
    return override(base if base is not None else cls(), args.settings)
