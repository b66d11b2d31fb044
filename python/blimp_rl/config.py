"""Configurations: a TOML file or a dict over the defaults, validated by the
Rust loader with the CLI's messages (a bad field raises ``ValueError``)."""

from __future__ import annotations

import json
import os
from typing import Any, Mapping, Optional, Tuple, Union

from blimp_rl import _native

ConfigLike = Union[None, str, "os.PathLike[str]", Mapping[str, Any]]


def config_arguments(config: ConfigLike) -> Tuple[Optional[str], Optional[str]]:
    """The ``(path, json)`` pair the native classes take for ``config``."""
    if config is None:
        return None, None
    if isinstance(config, (str, os.PathLike)):
        return os.fspath(config), None
    if isinstance(config, Mapping):
        return None, json.dumps(config)
    raise TypeError(
        f"config must be a TOML file's path or a dict, not {type(config).__name__}"
    )


def check_config(config: ConfigLike) -> str:
    """Validate ``config`` and return it in full as documented TOML."""
    path, text = config_arguments(config)
    return _native.check_config(path=path, json=text)


def default_config_toml() -> str:
    """The default configuration as documented TOML (``blimp config``)."""
    return _native.default_config_toml()


def default_control_period_s() -> float:
    """Seconds between two decisions by default (``[learn] control_period_s``)."""
    return _native.default_control_period_s()
