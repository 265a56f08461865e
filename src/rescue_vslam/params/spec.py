"""How a configuration key is declared: once, as a field of a frozen dataclass, with its type
(the field's annotation), its range or allowed values, its default and a one-line meaning::

    @dataclass(frozen=True)
    class Config(Section):
        min_conf: float = key(0.25, "Detections below this confidence are dropped", lo=0, hi=1)

The declaration is the documentation (as a ``.cfg`` of dynamic_reconfigure is): the defaults
files config/*.yaml are written from it (:func:`render_yaml`) and every value is checked
against it whenever such an object is made (``Section.__post_init__``), so an object always
holds valid, typed values. A bad value is an :class:`InputError` that carries the key.

Types: ``bool``, ``int``, ``float`` (an int is taken as a float), ``str``, ``List[...]`` of one
of them (a lone item is taken as a list of one) and ``Optional[...]`` of any of these (null
allowed; for a string "" is null too). Limits: ``lo``/``hi`` (numbers and number items;
``lo_open``/``hi_open`` exclude the bound), ``length``/``min_length`` (lists), ``nonempty``
(strings and string items), ``pattern`` (strings: a regular expression the whole string must
match, described in words by ``pattern_doc``) and ``path`` (strings: ``~`` expanded).
"""

import dataclasses
import difflib
import math
import os
import re
import textwrap
import typing
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Type, TypeVar

import yaml

from rescue_vslam.errors import InputError

_SPEC = "rescue_vslam.params.spec"
_ITEM_TYPES = (bool, int, float, str)
_NAMES = {bool: ("true or false", "true/false values"), int: ("an integer", "integers"),
          float: ("a number", "numbers"), str: ("a string", "strings")}
YAML_WIDTH = 96


@dataclasses.dataclass(frozen=True)
class Spec:
    """One declared key (made by :func:`key`; name and type come from its field)."""

    default: Any
    doc: str
    lo: Optional[float] = None
    hi: Optional[float] = None
    lo_open: bool = False
    hi_open: bool = False
    length: Optional[int] = None
    min_length: int = 0
    nonempty: bool = False
    pattern: str = ""
    pattern_doc: str = ""
    path: bool = False
    note: str = ""
    group: str = ""
    name: str = ""
    item: type = object          # bool, int, float or str (of the value, or of its items)
    is_list: bool = False
    optional: bool = False

    def bind(self, name: str, annotation: Any) -> "Spec":
        optional = False
        args = typing.get_args(annotation)
        if typing.get_origin(annotation) is typing.Union and type(None) in args:
            rest = [a for a in args if a is not type(None)]
            if len(rest) != 1:
                raise TypeError("key %s: Optional of one type only, got %r" % (name, annotation))
            optional, annotation = True, rest[0]
        is_list = typing.get_origin(annotation) is list
        item = typing.get_args(annotation)[0] if is_list else annotation
        if item not in _ITEM_TYPES:
            raise TypeError("key %s: unsupported type %r" % (name, annotation))
        return dataclasses.replace(self, name=name, item=item, is_list=is_list, optional=optional)

    # checking ---------------------------------------------------------------------------

    def check(self, value: Any) -> Any:
        """The value as the key's type (ints as floats, ``~`` expanded, a lone item as a list);
        anything outside the declared range is an InputError that carries the key."""
        if value is None or (self.optional and self.item is str and not self.is_list
                             and value == ""):
            if self.optional:
                return None
            raise self.error(value)
        if not self.is_list:
            return self._check_item(value, value)
        items = list(value) if isinstance(value, (list, tuple)) else [value]
        if (len(items) < self.min_length
                or (self.length is not None and len(items) != self.length)):
            raise self.error(value)
        return [self._check_item(v, value) for v in items]

    def _check_item(self, v: Any, value: Any) -> Any:
        t = self.item
        if t is bool:
            ok = isinstance(v, bool)
        elif t is str:
            ok = (isinstance(v, str) and (v != "" or not self.nonempty)
                  and (not self.pattern or re.fullmatch(self.pattern, v) is not None))
        else:
            ok = (isinstance(v, (int, float)) and not isinstance(v, bool)
                  and (t is float or isinstance(v, int)))
            if ok and t is float:
                v = _as_float(v)
                ok = v is not None and math.isfinite(v)
            ok = ok and self._in_range(v)
        if not ok:
            raise self.error(value)
        if t is str and self.path:
            return os.path.expanduser(v)
        return v

    def _in_range(self, v: float) -> bool:
        if self.lo is not None and (v < self.lo or (self.lo_open and v == self.lo)):
            return False
        return self.hi is None or not (v > self.hi or (self.hi_open and v == self.hi))

    def error(self, value: Any) -> InputError:
        problem = "must be %s, got %r" % (self.describe(), value)
        return InputError("config key '%s': %s" % (self.name, problem), key=self.name,
                          problem=problem)

    # describing -------------------------------------------------------------------------

    def range_text(self) -> str:
        lo, hi = self.lo, self.hi
        if lo is not None and hi is not None:
            return " in %s%g, %g%s" % ("(" if self.lo_open else "[", lo, hi,
                                       ")" if self.hi_open else "]")
        if lo is not None:
            return " %s %g" % (">" if self.lo_open else ">=", lo)
        if hi is not None:
            return " %s %g" % ("<" if self.hi_open else "<=", hi)
        return ""

    def describe(self) -> str:
        """The allowed values in words: ``an integer >= 1``, ``null or a list of 2 numbers``."""
        one, many = _NAMES[self.item]
        if self.item is str:
            if self.path:
                one, many = "a path", "paths"
            elif self.pattern:
                one, many = "a string of " + self.pattern_doc, "strings of " + self.pattern_doc
            elif self.nonempty:
                one, many = "a non-empty string", "non-empty strings"
        if self.is_list:
            if self.length is not None:
                text = "a list of %d %s" % (self.length, many)
            elif self.min_length:
                text = "a list of at least %d %s" % (self.min_length, many)
                if self.min_length == 1:
                    text = "a non-empty list of %s" % many
            else:
                text = "a list of %s" % many
        else:
            text = one
        text += self.range_text()
        return "null or " + text if self.optional else text


def _as_float(v: Any) -> Optional[float]:
    try:
        return float(v)
    except OverflowError:   # an int beyond any float
        return None


def key(default: Any, doc: str, **limits: Any) -> Any:
    """Declare a key as a dataclass field: its default, its one-line meaning, its limits
    (``lo``, ``hi``, ``lo_open``, ``hi_open``, ``length``, ``min_length``, ``nonempty``,
    ``pattern`` with ``pattern_doc``, ``path``) and, for the YAML, ``note`` (more explanation) and ``group`` (a heading)."""
    spec = Spec(default, doc, **limits)
    if isinstance(default, list):
        return dataclasses.field(default_factory=lambda: list(default), metadata={_SPEC: spec})
    return dataclasses.field(default=default, metadata={_SPEC: spec})


S = TypeVar("S", bound="Section")


def unknown_key(name: str, known: Sequence[str], where: str = "") -> InputError:
    """The error for a key that is not declared (with the closest known one, if any)."""
    close = difflib.get_close_matches(name, known, n=1)
    hint = "did you mean '%s'?" % close[0] if close else "known: %s" % ", ".join(known)
    problem = "unknown config key '%s'%s (%s)" % (name, " in " + where if where else "", hint)
    return InputError(problem, key=name, problem=problem)


class Section:
    """Base of the typed configuration objects: frozen dataclasses whose fields are ``key``s.
    Making one checks (and converts) every value; ``replace`` makes a checked copy."""

    @classmethod
    def specs(cls) -> Tuple[Spec, ...]:
        specs = cls.__dict__.get("_specs")
        if specs is None:
            hints = typing.get_type_hints(cls)
            specs = tuple(f.metadata[_SPEC].bind(f.name, hints[f.name])
                          for f in dataclasses.fields(cls))
            setattr(cls, "_specs", specs)
        return specs

    @classmethod
    def keys(cls) -> Tuple[str, ...]:
        return tuple(s.name for s in cls.specs())

    @classmethod
    def spec(cls, name: str) -> Spec:
        for s in cls.specs():
            if s.name == name:
                return s
        raise unknown_key(name, cls.keys())

    @classmethod
    def defaults(cls) -> Dict[str, Any]:
        """The declared defaults (what the defaults file holds)."""
        return {s.name: _copy(s.default) for s in cls.specs()}

    @classmethod
    def from_mapping(cls: Type[S], values: Mapping[str, Any], source: str = "",
                     origins: Optional[Mapping[str, str]] = None) -> S:
        """The object of a complete mapping (from ``source``); an unknown or missing key or a
        bad value is an InputError carrying the key (a bad value's message names its file
        where ``origins``, key -> file, says where it came from)."""
        known = cls.keys()
        origins = origins or {}
        where = " in " + source if source else ""
        for name in sorted(values):
            if name not in known:
                raise unknown_key(name, known, origins.get(name, source))
        for name in known:
            if name not in values:
                raise InputError("config key '%s' missing%s" % (name, where), key=name)
        try:
            return cls(**values)  # type: ignore[call-arg]
        except InputError as exc:
            where = origins.get(exc.key or "")
            if not where:
                raise
            raise InputError("config key '%s' in %s: %s" % (exc.key, where, exc.problem),
                             key=exc.key, problem=exc.problem) from None

    def __post_init__(self) -> None:
        for s in self.specs():
            object.__setattr__(self, s.name, s.check(getattr(self, s.name)))

    def as_dict(self) -> Dict[str, Any]:
        return {s.name: _copy(getattr(self, s.name)) for s in self.specs()}

    def replace(self: S, **changes: Any) -> S:
        """A checked copy with ``changes``; an unknown key is an InputError."""
        known = self.keys()
        for name in sorted(changes):
            if name not in known:
                raise unknown_key(name, known)
        return dataclasses.replace(self, **changes)  # type: ignore[type-var]


def _copy(value: Any) -> Any:
    return list(value) if isinstance(value, list) else value


# the defaults files --------------------------------------------------------------------------

def yaml_value(value: Any) -> str:
    """One value as YAML flow text (``null``, ``0.25``, ``'0'``, ``[0.0, 1.0]``)."""
    text = yaml.safe_dump(value, default_flow_style=True, width=10 ** 6).rstrip("\n")
    return text[:-4].rstrip("\n") if text.endswith("\n...") else text


def _comment(text: str, indent: str) -> List[str]:
    width = YAML_WIDTH - len(indent) - 2
    return [indent + "# " + line for line in textwrap.wrap(text, width)]


def render_section(cls: Type[Section], indent: str = "") -> List[str]:
    """The YAML lines of one section: per key its meaning (and note) as a comment, then
    ``key: default  # allowed values``; a group heading where a key starts one."""
    lines: List[str] = []
    for s in cls.specs():
        if s.group:
            lines += ([""] if lines else []) + [indent + "# --- %s ---" % s.group]
        lines += _comment(s.doc + (". " + s.note if s.note else ""), indent)
        text = "%s%s: %s" % (indent, s.name, yaml_value(s.default))
        lines.append("%-27s # %s" % (text, s.describe()))
    return lines


def render_yaml(header: str, sections: Sequence[Tuple[Optional[str], Type[Section]]]) -> str:
    """A whole defaults file: ``header`` as comment, then each section (a top-level mapping
    ``name:`` holding its keys, or with name None the keys at the top level)."""
    lines = ["# " + line if line else "#" for line in header.strip("\n").split("\n")]
    for name, cls in sections:
        lines.append("")
        if name is None:
            lines += render_section(cls)
        else:
            lines += [name + ":"] + render_section(cls, "  ")
    return "\n".join(lines) + "\n"
