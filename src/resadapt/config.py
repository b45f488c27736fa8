"""Frozen-dataclass configs with dotted-key overrides.

A robot's config is a tree of frozen dataclasses.
``apply_overrides(config, {"payload.mass": "10"})`` returns a new config with that leaf
replaced, the string parsed according to the field's type.
Unknown keys and unparsable values raise :class:`~resadapt.errors.ConfigError` /
:class:`~resadapt.errors.UnknownChoiceError` naming the valid choices.

Conventions understood by the parser:

- ``float`` accepts ``inf``; ``bool`` accepts true/false/1/0/yes/no/on/off.
- ``tuple[float, ...]`` parses ``0.05,0,0``.
- ``tuple[tuple[float, float], ...]`` parses ``0.9:5,5.4:10`` (pairs separated by commas).
- ``typing.Literal[...]`` fields only accept their literal values.
- A nested dataclass with a ``SCALAR_FIELD`` class attribute can be set as a whole:
  ``mass_scale=2`` sets ``mass_scale.<SCALAR_FIELD>``; ``mass_scale.torso=4`` sets one field.
- A field's ``metadata["help"]`` is shown by ``resadapt scenarios``.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from collections.abc import Iterator, Mapping
from typing import Any

from resadapt.errors import ConfigError, UnknownChoiceError

_TRUE = {"true", "1", "yes", "on"}
_FALSE = {"false", "0", "no", "off"}


def _resolved_hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def parse_value(text: str, annotation: Any, key: str) -> Any:
    """Parse ``text`` into a value of type ``annotation``; raise ConfigError naming ``key``."""
    if not isinstance(text, str):
        return _coerce(text, annotation, key)
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    try:
        if annotation is float:
            value = float(text)
            if math.isnan(value):
                raise ValueError("nan")
            return value
        if annotation is int:
            return int(text)
        if annotation is bool:
            low = text.strip().lower()
            if low in _TRUE:
                return True
            if low in _FALSE:
                return False
            raise ValueError(text)
        if annotation is str:
            return text
        if origin is typing.Literal:
            if text in args:
                return text
            raise ConfigError(
                f"bad value {text!r} for {key}; valid: {', '.join(map(str, args))}"
            )
        if origin is tuple:
            parts = [p for p in text.split(",") if p.strip()] if text.strip() else []
            if len(args) == 2 and args[1] is Ellipsis:
                inner = args[0]
                if typing.get_origin(inner) is tuple:
                    pairs = []
                    for part in parts:
                        fields = part.split(":")
                        inner_args = typing.get_args(inner)
                        if len(fields) != len(inner_args):
                            raise ValueError(part)
                        pairs.append(tuple(
                            parse_value(f, a, key)
                            for f, a in zip(fields, inner_args, strict=True)
                        ))
                    return tuple(pairs)
                return tuple(parse_value(p, inner, key) for p in parts)
            if len(parts) != len(args):
                raise ValueError(text)
            return tuple(parse_value(p, a, key) for p, a in zip(parts, args, strict=True))
        if origin is typing.Union or str(origin) == "types.UnionType":
            non_none = [a for a in args if a is not type(None)]
            if text.strip().lower() in {"none", "null", ""} and len(non_none) < len(args):
                return None
            return parse_value(text, non_none[0], key)
    except ConfigError:
        raise
    except (ValueError, TypeError):
        pass
    else:
        raise ConfigError(f"cannot set {key}: unsupported field type {annotation!r}")
    raise ConfigError(f"bad value {text!r} for {key}; expected {_type_name(annotation)}")


def _coerce(value: Any, annotation: Any, key: str) -> Any:
    """Accept already-typed values (from TOML or Python), checking them by round-tripping."""
    if isinstance(value, (list, tuple)):
        origin = typing.get_origin(annotation)
        if origin is tuple:
            args = typing.get_args(annotation)
            inner = args[0] if len(args) == 2 and args[1] is Ellipsis else None
            if inner is not None:
                return tuple(_coerce(v, inner, key) for v in value)
            if len(value) != len(args):
                raise ConfigError(
                    f"bad value {value!r} for {key}; expected {len(args)} entries"
                )
            return tuple(_coerce(v, a, key) for v, a in zip(value, args, strict=True))
    if annotation is float and isinstance(value, (int, float)) and not isinstance(value, bool):
        if math.isnan(value):
            raise ConfigError(f"bad value {value!r} for {key}; expected a number")
        return float(value)
    if annotation is int and isinstance(value, int) and not isinstance(value, bool):
        return value
    if annotation is bool and isinstance(value, bool):
        return value
    return parse_value(str(value), annotation, key)


def _type_name(annotation: Any) -> str:
    if annotation is float:
        return "a number (inf allowed)"
    if annotation is int:
        return "an integer"
    if annotation is bool:
        return "true or false"
    if typing.get_origin(annotation) is tuple:
        return "a comma-separated list"
    return str(annotation)


def leaf_keys(config: Any, prefix: str = "") -> Iterator[tuple[str, Any, str]]:
    """Yield ``(dotted_key, value, help)`` for every settable leaf of ``config``."""
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        key = f"{prefix}{f.name}"
        if dataclasses.is_dataclass(value):
            yield from leaf_keys(value, key + ".")
        else:
            yield key, value, f.metadata.get("help", "")


def _set(node: Any, parts: list[str], text: Any, full_key: str, valid: list[str]) -> Any:
    if not dataclasses.is_dataclass(node):
        raise UnknownChoiceError("key", full_key, valid)
    names = {f.name for f in dataclasses.fields(node)}
    head = parts[0]
    if head not in names:
        raise UnknownChoiceError("key", full_key, valid)
    hints = _resolved_hints(type(node))
    child = getattr(node, head)
    if len(parts) == 1:
        if dataclasses.is_dataclass(child):
            scalar = getattr(type(child), "SCALAR_FIELD", None)
            if scalar is None:
                raise UnknownChoiceError("key", full_key, valid)
            # Setting the whole group: the scalar field takes the value, the others reset.
            fresh = type(child)()
            return dataclasses.replace(
                node, **{head: _set(fresh, [scalar], text, full_key, valid)}
            )
        value = parse_value(text, hints[head], full_key)
        check = getattr(type(node), "validate_" + head, None)  # inherited validators too
        if check is not None:
            check(value, full_key)
        return dataclasses.replace(node, **{head: value})
    return dataclasses.replace(node, **{head: _set(child, parts[1:], text, full_key, valid)})


def settable_keys(config: Any) -> list[str]:
    keys = [k for k, _, _ in leaf_keys(config)]
    groups = _scalar_groups(config)
    return sorted(set(keys) | set(groups))


def _scalar_groups(config: Any, prefix: str = "") -> list[str]:
    out = []
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if dataclasses.is_dataclass(value):
            if getattr(type(value), "SCALAR_FIELD", None):
                out.append(prefix + f.name)
            out.extend(_scalar_groups(value, prefix + f.name + "."))
    return out


def apply_overrides(config: Any, overrides: Mapping[str, Any]) -> Any:
    """Return ``config`` with each dotted ``key -> value`` applied, in order, then checked as a
    whole (:func:`check_config`)."""
    valid = settable_keys(config)
    for key, text in overrides.items():
        config = _set(config, key.split("."), text, key, valid)
    check_config(config)
    return config


def check_config(config: Any, prefix: str = "") -> None:
    """Run every node's ``check(prefix)`` method, children first.

    A field's own ``validate_<name>`` sees one value; ``check`` is where rules between fields
    go (a minimum below its maximum, tuples of matching length), judged once every override is
    in, so the order of ``--set`` items does not matter.
    """
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if dataclasses.is_dataclass(value):
            check_config(value, f"{prefix}{f.name}.")
    check = getattr(config, "check", None)
    if callable(check):
        check(prefix)


def parse_set_arguments(items: list[str] | None) -> dict[str, str]:
    """Turn ``["a.b=1", "c=x"]`` into an ordered dict; a malformed item raises ConfigError."""
    out: dict[str, str] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"bad --set {item!r}; expected KEY=VALUE, e.g. payload.mass=10")
        out[key.strip()] = value.strip()
    return out


def to_dict(config: Any) -> dict[str, Any]:
    """A JSON-friendly nested dict of the config (inf kept as the string 'inf')."""

    def clean(v: Any) -> Any:
        if isinstance(v, float) and math.isinf(v):
            return "inf" if v > 0 else "-inf"
        if isinstance(v, (list, tuple)):
            return [clean(x) for x in v]
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        return v

    return clean(dataclasses.asdict(config))
