"""Refusing a key that a schema does not declare, which Hydra's ``+key=value`` can append."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import fields, is_dataclass

from omegaconf import DictConfig, OmegaConf


class ConfigSchemaError(ValueError):
    """A config holds a key its schema does not declare."""


def check_no_unknown_keys(cfg: DictConfig, where: str = "") -> None:
    """Refuse a key that a typed node of ``cfg`` does not declare.

    Hydra's ``+key=value`` appends a key even to a typed node; every other way of adding
    one fails at composition. Interpolations are checked where they point, Hydra's own
    ``hydra`` node (which it adds to a multirun's config) not at all.

    Raises
    ------
    ConfigSchemaError
        ``<full key>: Key '<key>' not in '<schema>'``, the wording of OmegaConf's own error.
    """
    schema = OmegaConf.get_type(cfg)
    declared = {f.name for f in fields(schema)} if is_dataclass(schema) else None
    for key in cfg:
        if not where and key == "hydra":
            continue
        full_key = f"{where}.{key}" if where else str(key)
        if declared is not None and key not in declared:
            raise ConfigSchemaError(f"{full_key}: Key '{key}' not in '{schema.__name__}'")
        if OmegaConf.is_interpolation(cfg, key):
            continue
        child = cfg[key]
        if isinstance(child, Mapping):
            check_no_unknown_keys(child, full_key)
