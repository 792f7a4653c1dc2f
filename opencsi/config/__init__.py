"""The config layer: TOML files -> frozen, validated dataclasses, and back.

- :mod:`~opencsi.config.tables`: the tables (``[robot]``, ``[floor]``, ``[survey]``, ``[radio]``,
  ``[channel]``, ``[follower]``) and the parser (``load_config``, ``parse_config``);
- :mod:`~opencsi.config.schema`: how a key is declared once (default, unit, range);
- :mod:`~opencsi.config.toml_io`: a resolved config written back out (JSON provenance, ``config show``);
- :mod:`~opencsi.config.doc`: ``docs/config.md`` generated from the tables.

It sits above :mod:`opencsi.core` and below the registry: it may import ``opencsi.core`` and
``opencsi.errors``, never a backend, the registry or a command.
"""

from opencsi.config.tables import (
    BACKENDS,
    ENV_BACKEND,
    AmbientConfig,
    ChannelConfig,
    Config,
    FloorConfig,
    FollowerConfig,
    LineConfig,
    RadioConfig,
    RobotConfig,
    SurveyConfig,
    load_config,
    parse_config,
)
from opencsi.config.toml_io import config_to_dict, dumps_toml

__all__ = [
    "BACKENDS",
    "ENV_BACKEND",
    "AmbientConfig",
    "ChannelConfig",
    "Config",
    "FloorConfig",
    "FollowerConfig",
    "LineConfig",
    "RadioConfig",
    "RobotConfig",
    "SurveyConfig",
    "config_to_dict",
    "dumps_toml",
    "load_config",
    "parse_config",
]
