"""Build frozen dataclasses from parsed YAML, rejecting anything that does not fit.

Every error names the file and the dotted key (``corridor.yaml: demand.routes.main.rates[3]:
must be >= 0``) so a user can fix it without reading code. Field-level constraints live in
the dataclass field's metadata (``check``), cross-field ones in a ``validate`` method that
returns an error message or None.
"""

from __future__ import annotations

import dataclasses
import math
import re
import types
import typing
from pathlib import Path
from typing import Any, Callable

import yaml

from .errors import UserError


class ConfigError(UserError):
    """A configuration file does not describe a valid configuration."""


Check = Callable[[Any], "str | None"]


def positive(value: float) -> str | None:
    return None if value > 0 else "must be > 0"


def non_negative(value: float) -> str | None:
    return None if value >= 0 else "must be >= 0"


def non_empty(value) -> str | None:
    return None if len(value) > 0 else "must not be empty"


def each(check: Check) -> Check:
    """Apply ``check`` to every element of a list (the message names the first offender)."""

    def run(values):
        for i, v in enumerate(values):
            msg = check(v)
            if msg:
                return f"[{i}] {msg}"
        return None

    return run


def all_of(*checks: Check) -> Check:
    def run(value):
        for check in checks:
            msg = check(value)
            if msg:
                return msg
        return None

    return run


def field(default=dataclasses.MISSING, *, check: Check | None = None, doc: str = ""):
    """A dataclass field with an optional validation ``check`` and documentation."""
    meta = {"check": check, "doc": doc}
    if isinstance(default, (list, dict)):
        value = default
        return dataclasses.field(default_factory=lambda: type(value)(value), metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def at_most(limit: float, why: str = "") -> Check:
    """An upper bound: a value above it is a typo or would run out of time or memory."""
    return lambda value: None if value <= limit else f"must be <= {limit:.15g}{why}"


def between(low: float, high: float, unit: str = "") -> Check:
    """A closed range: below ``low`` a value would stall a simulation (a 1e-9 m edge, a
    1e-9 s step), above ``high`` it is a typo."""
    return lambda value: None if low <= value <= high else f"must be in [{low:.15g}, {high:.15g}]{unit}"


def zero_or(check: Check) -> Check:
    """0 (the feature is off), or a value that passes ``check``."""
    return lambda value: None if value == 0 else check(value)


# What SUMO accepts in an id (no spaces, quotes, '&', '<', '>', ',', ';', '|', '\\') and
# nothing a file name or an XML attribute would need escaped; ':' starts internal ids.
SUMO_ID = re.compile(r"[A-Za-z0-9_.#+-][A-Za-z0-9_.#+:-]*")


def sumo_id(value: str) -> str | None:
    if SUMO_ID.fullmatch(value):
        return None
    return f"{value!r} is not a valid SUMO id (letters, digits and _ . # + - :, not starting with ':')"


class _StrictLoader(yaml.SafeLoader):
    """SafeLoader that refuses a key given twice in one mapping (PyYAML keeps the last)."""

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            if isinstance(key, typing.Hashable) and key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {key!r}", key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep)


def read_yaml(path: Path) -> Any:
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc.strerror}") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not a UTF-8 text file (byte {exc.start})") from None
    if "\0" in text:
        raise ConfigError(f"{path}: not a text file (it holds NUL bytes)")
    try:
        return yaml.load(text, Loader=_StrictLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" (line {mark.line + 1})" if mark else ""
        problem = getattr(exc, "problem", None)
        raise ConfigError(f"{path}: not valid YAML{where}{': ' + problem if problem else ''}") from None
    except RecursionError:
        raise ConfigError(f"{path}: not valid YAML: nested too deeply") from None


def find_yaml(name_or_path: str | Path, folder: Path, what: str) -> Path:
    """A YAML file given by path, or a built-in one by name (``folder/<name>.yaml``)."""
    path = Path(name_or_path)
    if path.suffix in (".yaml", ".yml"):
        if not path.is_file():
            raise ConfigError(f"{path}: no such {what} file")
        return path
    candidate = folder / f"{name_or_path}.yaml"
    if not candidate.is_file():
        known = ", ".join(sorted(p.stem for p in folder.glob("*.yaml"))) or "none"
        raise ConfigError(f"unknown {what} {str(name_or_path)!r} (built-in: {known})")
    return candidate


def build(cls: type, data: Any, source: str, key: str = "") -> Any:
    """Return ``cls`` built from ``data``; raise ConfigError naming ``source`` and the key."""
    return _convert(cls, data, source, key)


def _fail(source: str, key: str, message: str) -> typing.NoReturn:
    raise ConfigError(f"{source}: {key or '<top level>'}: {message}")


def _join(key: str, sub: str) -> str:
    return f"{key}.{sub}" if key else sub


def _convert(tp: Any, value: Any, source: str, key: str) -> Any:
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        options = [a for a in typing.get_args(tp) if a is not type(None)]
        if value is None:
            return None
        return _convert(options[0], value, source, key)
    if dataclasses.is_dataclass(tp):
        return _build_dataclass(tp, value, source, key)
    if origin is list:
        if not isinstance(value, list):
            _fail(source, key, f"must be a list, got {type(value).__name__}")
        (item,) = typing.get_args(tp)
        return tuple(_convert(item, v, source, f"{key}[{i}]") for i, v in enumerate(value))
    if origin is dict:
        if not isinstance(value, dict):
            _fail(source, key, f"must be a mapping, got {type(value).__name__}")
        _, item = typing.get_args(tp)
        return {str(k): _convert(item, v, source, _join(key, str(k))) for k, v in value.items()}
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            _fail(source, key, f"must be a number, got {value!r}")
        if not math.isfinite(value):
            _fail(source, key, f"must be a finite number, got {value!r}")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            _fail(source, key, f"must be an integer, got {value!r}")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            _fail(source, key, f"must be true or false, got {value!r}")
        return value
    if tp is str:
        if not isinstance(value, str):
            _fail(source, key, f"must be a string, got {value!r}")
        return value
    raise TypeError(f"schema cannot convert to {tp!r}")


def _build_dataclass(cls: type, value: Any, source: str, key: str) -> Any:
    if value is None:
        value = {}
    if not isinstance(value, dict):
        _fail(source, key, f"must be a mapping, got {type(value).__name__}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(map(str, value)) - set(fields))
    if unknown:
        _fail(source, _join(key, unknown[0]), f"unknown key (allowed: {', '.join(fields)})")
    kwargs, missing = {}, []
    for name, f in fields.items():
        sub = _join(key, name)
        if name not in value:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                missing.append(sub)
            continue
        converted = _convert(hints[name], value[name], source, sub)
        check = f.metadata.get("check")
        if check is not None and converted is not None:
            msg = check(converted)
            if msg:
                if msg.startswith("["):
                    sub, msg = sub + msg.split(" ", 1)[0], msg.split(" ", 1)[1]
                _fail(source, sub, msg)
        kwargs[name] = converted
    if missing:  # after the given keys, so that a bad value is named before what is absent
        _fail(source, missing[0], "is required")
    obj = cls(**kwargs)
    validate = getattr(obj, "validate", None)
    if validate is not None:
        problem = validate()
        if problem:
            where, _, msg = problem.partition(": ")
            _fail(source, _join(key, where), msg)
    return obj
