"""A small declarative schema for scene files.

Every key a scene may hold is declared once, with its type, range, default and
one line of documentation; validation and the key tables of docs/scenes.md both come
from these declarations, so a key cannot be accepted without being documented.
Unknown keys are errors that list the valid ones (a misspelt key that is
silently ignored is the classic scene-file bug).
"""
import math
from dataclasses import dataclass, field

REQUIRED = object()


class SceneError(ValueError):
    """A scene file is invalid; the message names the file, the key and the way out."""


@dataclass(frozen=True)
class Field:
    """One scene key.

    kind: 'float', 'int', 'bool', 'str', 'vec3', 'vec4', 'choice' or 'list' (of `item`).
    low/high bound numbers (and each vec3 component); open_low excludes `low`.
    tested: the (low, high) range the property tests draw this key from and find
    stable (test/stability/test_properties.py); None: run at its default only."""
    kind: str
    doc: str
    default: object = REQUIRED
    low: float = None
    high: float = None
    open_low: bool = False
    choices: tuple = ()
    item: 'Section' = None
    nullable: bool = False
    tested: tuple = None

    def describe_range(self):
        if self.kind == 'choice':
            return ' | '.join(self.choices)
        if self.low is None and self.high is None:
            return ''
        lo = '(-inf' if self.low is None else f"{'(' if self.open_low else '['}{self.low:g}"
        hi = 'inf)' if self.high is None else f'{self.high:g}]'
        return f'{lo}, {hi}'

    def describe_tested(self):
        return '' if self.tested is None else f'[{self.tested[0]:g}, {self.tested[1]:g}]'


@dataclass(frozen=True)
class Section:
    """A mapping of named keys: Fields or nested Sections."""
    doc: str
    keys: dict = field(default_factory=dict)
    optional: bool = False


class Params(dict):
    """A validated block: a dict whose keys also read as attributes."""

    def __getattr__(self, name):
        try:
            return self[name]
        except KeyError:
            raise AttributeError(name) from None


def _fail(source, where, message):
    raise SceneError(f'{source}: {where}: {message}')


def _number(value, spec, source, where, integer):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or (integer and not isinstance(value, int)):
        _fail(source, where, f"expected {'an integer' if integer else 'a number'}, got {value!r}")
    if not math.isfinite(value):
        _fail(source, where, f'expected a finite number, got {value!r}')
    too_low = spec.low is not None and (value <= spec.low if spec.open_low else value < spec.low)
    too_high = spec.high is not None and value > spec.high
    if too_low or too_high:
        _fail(source, where, f'{value!r} is out of range {spec.describe_range()}')
    return int(value) if integer else float(value)


def check_field(value, spec, source, where):
    """Validate one value against its Field; return the normalised value."""
    if value is None and spec.nullable:
        return None
    if spec.kind in ('float', 'int'):
        return _number(value, spec, source, where, spec.kind == 'int')
    if spec.kind == 'bool':
        if not isinstance(value, bool):
            _fail(source, where, f'expected true or false, got {value!r}')
        return value
    if spec.kind == 'str':
        if not isinstance(value, str) or not value:
            _fail(source, where, f'expected a non-empty string, got {value!r}')
        return value
    if spec.kind == 'choice':
        if value not in spec.choices:
            _fail(source, where, f"{value!r} is not one of: {', '.join(spec.choices)}")
        return value
    if spec.kind in ('vec3', 'vec4'):
        size = int(spec.kind[-1])
        if not isinstance(value, (list, tuple)) or len(value) != size:
            _fail(source, where, f"expected a list of {size} numbers {'[x, y, z]' if size == 3 else '[w, x, y, z]'}, "
                  f'got {value!r}')
        return tuple(_number(v, spec, source, f'{where}[{k}]', False) for k, v in enumerate(value))
    if spec.kind == 'list':
        if not isinstance(value, list):
            _fail(source, where, f'expected a list, got {value!r}')
        return [check_section(v, spec.item, source, f'{where}[{k}]') for k, v in enumerate(value)]
    raise AssertionError(f'unknown field kind {spec.kind}')


def check_section(data, section, source, where):
    """Validate a mapping against a Section; fill defaults; return Params."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        _fail(source, where, f'expected a mapping of keys, got {data!r}')
    unknown = [k for k in data if k not in section.keys]
    if unknown:
        _fail(source, f'{where}.{unknown[0]}' if where else unknown[0],
              f"unknown key; valid keys here: {', '.join(section.keys)}")
    out = Params()
    for name, spec in section.keys.items():
        path = f'{where}.{name}' if where else name
        if isinstance(spec, Section):
            if name in data or not spec.optional:
                out[name] = check_section(data.get(name), spec, source, path)
            else:
                out[name] = None
            continue
        if name not in data:
            if spec.default is REQUIRED:
                _fail(source, path, f'missing required key ({spec.doc})')
            out[name] = spec.default
            continue
        out[name] = check_field(data[name], spec, source, path)
    return out


def read_yaml(path, what, shipped):
    """The YAML mapping in `path`, a `what` (e.g. 'scene file'); SceneError for a missing file (naming where
    the `shipped` ones are) or one that is not YAML."""
    import os

    import yaml
    if not os.path.isfile(path):
        raise SceneError(f'{path}: no such {what}; the shipped ones are in {shipped}')
    with open(path, encoding='utf-8') as f:
        try:
            return yaml.safe_load(f)
        except yaml.YAMLError as exc:
            raise SceneError(f'{path}: not valid YAML: {exc}') from None
