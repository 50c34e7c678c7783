"""Typed, validated configuration built from YAML mappings.

Configurations are frozen dataclasses (their defaults are the dissertation's values, cited in
each class). :func:`build` turns a nested mapping into such a dataclass, rejecting unknown keys
and wrong types with the full key path; :func:`to_dict` is its inverse, used to write the fully
resolved ``config.yaml`` of a run; :func:`apply_overrides` applies ``key.path=value`` strings as
given to ``testbed run --set``.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import re
import types
import typing
from collections.abc import Mapping, Sequence
from typing import Any, TypeVar

import yaml

from algorithms.errors import TestbedError

__all__ = ["ConfigError", "apply_overrides", "build", "describe", "load_yaml_spec",
           "check_name", "read_yaml_mapping", "resolve_named", "to_dict"]

T = TypeVar("T")


#: a number as text, as YAML 1.1 leaves ``1e12`` or ``-2.5E-3`` (exponent without a dot)
_FLOAT_TEXT = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+")


class ConfigError(TestbedError, ValueError):
    """A scenario or configuration value is unknown, missing or of the wrong type."""


def check_name(name: object) -> str:
    """A scenario's or sweep's name, which becomes a folder name under ``runs/``.

    Letters, digits, ``.``, ``_`` and ``-``, starting with a letter or digit: never a path
    (``../../x``) or a hidden name.
    """
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]*", name):
        raise ConfigError(f"name: expected letters, digits, '.', '_' or '-' (a folder name), "
                          f"got {name!r}")
    return name


def _type_name(tp: Any) -> str:
    origin = typing.get_origin(tp)
    if origin is typing.Literal:
        return " | ".join(repr(a) for a in typing.get_args(tp))
    if origin in (typing.Union, types.UnionType):
        return " | ".join(_type_name(a) for a in typing.get_args(tp))
    if origin is not None:
        args = ", ".join(_type_name(a) for a in typing.get_args(tp))
        return f"{getattr(origin, '__name__', str(origin))}[{args}]"
    if tp is type(None):
        return "null"
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        return " | ".join(repr(m.value) for m in tp)
    return getattr(tp, "__name__", str(tp))


def _same_form(tp: Any, value: Any) -> bool:
    """Whether ``value`` has the form of ``tp`` (a mapping for a dataclass, a list for a list).

    A union whose value has the form of exactly one member reports that member's error.
    """
    origin = typing.get_origin(tp)
    if isinstance(value, Mapping):
        return (dataclasses.is_dataclass(tp) and isinstance(tp, type)) or \
            origin in (dict, Mapping)
    if isinstance(value, (list, tuple)):
        return origin in (tuple, list, Sequence)
    return False


def _convert(tp: Any, value: Any, path: str, base: Any = None) -> Any:
    """``value`` as type ``tp``; a mapping for a dataclass updates ``base`` when it is one."""
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if tp is Any:
        return value
    if dataclasses.is_dataclass(tp) and isinstance(tp, type):
        presets = getattr(tp, "presets", None)
        if isinstance(value, str) and presets is not None:
            named = presets()
            if value not in named:
                raise ConfigError(f"{path}: unknown {tp.__name__} preset {value!r}; available: "
                                  f"{sorted(named)} (or a mapping of its fields)")
            return named[value]
        if not isinstance(value, Mapping):
            raise ConfigError(f"{path or '<root>'}: expected a mapping for {tp.__name__}, got "
                              f"{type(value).__name__} {value!r}")
        return build(tp, value, path, base if isinstance(base, tp) else None)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        shaped = []  # the members whose form the value has: their own error says more
        for a in args:
            if a is type(None):
                continue
            try:
                return _convert(a, value, path, base)
            except ConfigError as exc:
                if _same_form(a, value):
                    shaped.append(exc)
        if len(shaped) == 1:
            raise shaped[0]
        raise ConfigError(f"{path}: expected {_type_name(tp)}, got {value!r}")
    if origin is typing.Literal:
        if value not in args:
            raise ConfigError(f"{path}: expected one of {list(args)}, got {value!r}")
        return value
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        try:
            return tp(value)
        except ValueError:
            raise ConfigError(f"{path}: expected one of {[m.value for m in tp]}, got "
                              f"{value!r}") from None
    if origin in (tuple, list, Sequence):
        if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
            raise ConfigError(f"{path}: expected a list ({_type_name(tp)}), got {value!r}")
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(value) != len(args):
                raise ConfigError(f"{path}: expected {len(args)} items ({_type_name(tp)}), got "
                                  f"{len(value)}")
            return tuple(_convert(a, v, f"{path}[{i}]") for i, (a, v) in
                         enumerate(zip(args, value)))
        item = args[0] if args else Any
        out = [_convert(item, v, f"{path}[{i}]") for i, v in enumerate(value)]
        return tuple(out) if origin is tuple else out
    if origin in (dict, Mapping):
        if not isinstance(value, Mapping):
            raise ConfigError(f"{path}: expected a mapping, got {value!r}")
        kt, vt = args if args else (Any, Any)
        return {_convert(kt, k, f"{path}.<key>"): _convert(vt, v, f"{path}.{k}")
                for k, v in value.items()}
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{path}: expected true or false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{path}: expected an integer, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, str) and _FLOAT_TEXT.fullmatch(value.strip()):
            value = float(value)  # YAML 1.1 reads 1e12 (no dot) as a string
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{path}: expected a number, got {value!r}")
        if math.isnan(value):
            raise ConfigError(f"{path}: expected a number, got NaN")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{path}: expected a string, got {value!r}")
        return value
    raise ConfigError(f"{path}: unsupported configuration type {_type_name(tp)}")


def build(cls: type[T], data: Mapping[str, Any] | None, path: str = "",
          base: Any = None) -> T:
    """Build dataclass ``cls`` from a mapping, validating every key and value.

    A dataclass with a ``presets()`` class method (name -> instance) may also be given by
    name, e.g. ``camera: ardrone2`` for :class:`sim.sensors.CameraPreset`.

    Keys the mapping leaves out keep their values in ``base`` (an instance of ``cls``) when it
    is given, else the field's default. A nested mapping updates the nested default the same
    way: with ``segmentation: SegmentationParams = field(default_factory=lambda:
    SegmentationParams(words=50))``, the mapping ``{"segmentation": {"neighbours": 1}}`` gives
    ``words=50, neighbours=1``, not the class's own ``words``.

    Raises
    ------
    ConfigError
        Naming the key path, e.g. ``config.camera.width: expected an integer, got '640'``.
    """
    data = {} if data is None else data
    if not isinstance(data, Mapping):
        raise ConfigError(f"{path or '<root>'}: expected a mapping, got {data!r}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = [k for k in data if k not in fields]
    if unknown:
        where = f"{path}." if path else ""
        raise ConfigError(f"{where}{unknown[0]}: unknown key; {cls.__name__} accepts "
                          f"{sorted(fields)}")
    kwargs = {}
    for name, f in fields.items():
        sub = f"{path}.{name}" if path else name
        if name in data:
            default = getattr(base, name) if base is not None else _default(f)
            kwargs[name] = _convert(hints[name], data[name], sub, default)
        elif base is not None:
            kwargs[name] = getattr(base, name)
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise ConfigError(f"{sub}: required key is missing ({_type_name(hints[name])})")
    try:
        return cls(**kwargs)
    except (ValueError, TypeError) as exc:
        text = str(exc)
        own = f"{cls.__name__}."  # a field's own check ("Params.rate: ..."): name its key path
        if path and text.startswith(own):
            raise ConfigError(f"{path}.{text.removeprefix(own)}") from None
        raise ConfigError(f"{path or cls.__name__}: {text}") from None


def _default(f: dataclasses.Field) -> Any:
    """A field's default value (a fresh one from its factory), None without one."""
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return None


def to_dict(obj: Any) -> Any:
    """Plain YAML-serialisable form of a (nested) configuration dataclass."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, enum.Enum):
        return obj.value
    if isinstance(obj, (list, tuple)):
        return [to_dict(v) for v in obj]
    if isinstance(obj, Mapping):
        return {k: to_dict(v) for k, v in obj.items()}
    return obj


def apply_overrides(data: Mapping[str, Any], overrides: Sequence[str]) -> dict[str, Any]:
    """Apply ``key.path=value`` overrides (values parsed as YAML) to a nested mapping copy.

    Examples
    --------
    >>> apply_overrides({"camera": {"width": 640}}, ["camera.width=320", "seed=3"])
    {'camera': {'width': 320}, 'seed': 3}
    """
    out: dict[str, Any] = yaml.safe_load(yaml.safe_dump(dict(data))) or {}
    for item in overrides:
        if "=" not in item:
            raise ConfigError(f"--set {item!r}: expected key.path=value")
        key, raw = item.split("=", 1)
        parts = [p for p in key.strip().split(".") if p]
        if not parts:
            raise ConfigError(f"--set {item!r}: empty key")
        try:
            value = yaml.safe_load(raw)
        except yaml.YAMLError as exc:
            raise ConfigError(f"--set {item!r}: value is not valid YAML ({exc})") from None
        node = out
        for i, p in enumerate(parts[:-1]):
            nxt = node.get(p)
            if nxt is None:
                nxt = node[p] = {}
            elif not isinstance(nxt, dict):
                raise ConfigError(f"--set {item!r}: {'.'.join(parts[:i + 1])} is not a mapping")
            node = nxt
        node[parts[-1]] = value
    return out


def describe(cls: type, prefix: str = "") -> list[tuple[str, str, Any]]:
    """Flattened ``(key.path, type, default)`` rows of a configuration dataclass."""
    rows: list[tuple[str, str, Any]] = []
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        key = f"{prefix}{f.name}"
        tp = hints[f.name]
        if dataclasses.is_dataclass(tp):
            rows.extend(describe(tp, key + "."))
            continue
        if f.default is not dataclasses.MISSING:
            default = f.default
        elif f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
        else:
            default = "<required>"
        rows.append((key, _type_name(tp), to_dict(default)))
    return rows


def read_yaml_mapping(path: Any, what: str, *, empty_ok: bool = False) -> dict[str, Any]:
    """The top-level mapping of the YAML file ``path`` (a ``what`` file), or a ConfigError.

    Every way a user's file can be wrong gets one line naming it: absent, a folder, unreadable,
    not UTF-8 text (a binary file), not valid YAML, or not a mapping at the top level. An empty
    file is an empty mapping when ``empty_ok``.
    """
    from pathlib import Path

    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such {what} file") from None
    except IsADirectoryError:
        raise ConfigError(f"{path}: is a folder; expected a {what} file (YAML)") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a text file; expected a {what} file (YAML, "
                          "UTF-8)") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot be read ({exc.strerror})") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        detail = " ".join(str(exc).split())
        raise ConfigError(f"{path}: not valid YAML ({detail})") from None
    if data is None and empty_ok:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping (key: value lines) at the top level of "
                          f"the {what} file, got {type(data).__name__}")
    return dict(data)


def load_yaml_spec(cls: type[T], path: Any, what: str) -> T:
    """Read a YAML file whose top level builds ``cls`` (a scenario or sweep file).

    ``source`` defaults to the path. Errors name the file (:func:`read_yaml_mapping`) or the
    key path of a wrong value.
    """
    data = read_yaml_mapping(path, what)
    data.setdefault("source", str(path))
    try:
        return build(cls, data)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None


def resolve_named(name_or_file: str, library: Any, load: Any, what: str) -> Any:
    """A library entry by name (``library()`` -> dict), or a file by path (``load(path)``)."""
    import os

    if name_or_file.endswith((".yaml", ".yml")) or os.sep in name_or_file:
        return load(name_or_file)
    lib = library()
    if name_or_file not in lib:
        raise ConfigError(f"no {what} named {name_or_file!r}; available: {sorted(lib)} (or "
                          "give a path to a .yaml file)")
    return lib[name_or_file]
