"""Hypothesis strategies for a declared configuration key (rescue_vslam.params.spec.Spec):
values inside its declared type and range, and values outside them."""

import math
import os
import re

from hypothesis import HealthCheck, settings, strategies as st

# numbers far enough from the bounds that nothing rounds across them
BIG = 1e9


def key_settings(examples):
    """The settings of a test drawing a key's values: no deadline (2 shared cores), and no
    data_too_large health check: hypothesis caps its first examples at 10 x the size of the
    simplest one, and a one_of of many kinds of values (null simplest) now and then overruns
    that cap 20 times before it has 10 examples; no value here is large (lists <= 9 items)."""
    return settings(max_examples=examples, deadline=None,
                    suppress_health_check=[HealthCheck.data_too_large])


def _int_bounds(spec):
    lo = hi = None
    if spec.lo is not None:
        lo = math.floor(spec.lo) + 1 if spec.lo_open else math.ceil(spec.lo)
    if spec.hi is not None:
        hi = math.ceil(spec.hi) - 1 if spec.hi_open else math.floor(spec.hi)
    return lo, hi


def inside_item(spec):
    if spec.item is bool:
        return st.booleans()
    if spec.item is str:
        if spec.pattern:
            return st.from_regex(spec.pattern, fullmatch=True)
        return st.text(min_size=1 if spec.nonempty else 0, max_size=20)
    lo, hi = _int_bounds(spec)
    ints = st.integers(min_value=lo, max_value=hi)
    if spec.item is int:
        return ints
    floats = st.floats(min_value=spec.lo, max_value=spec.hi, exclude_min=spec.lo_open,
                       exclude_max=spec.hi_open, allow_nan=False, allow_infinity=False)
    return floats | ints if lo is None or hi is None or lo <= hi else floats


def inside(spec):
    """Values the key must accept."""
    if spec.is_list:
        low = spec.length if spec.length is not None else spec.min_length
        high = spec.length if spec.length is not None else spec.min_length + 4
        base = st.lists(inside_item(spec), min_size=low, max_size=high)
    else:
        base = inside_item(spec)
    return st.none() | base if spec.optional else base


def _out_of_range(spec):
    """Numbers of the right type beyond a declared bound (nothing where there is no bound)."""
    options = []
    for bound, below, is_open in ((spec.lo, True, spec.lo_open), (spec.hi, False, spec.hi_open)):
        if bound is None:
            continue
        if spec.item is int:
            edge = (math.ceil(bound) - 1 if below else math.floor(bound) + 1)
            if is_open:
                edge = math.floor(bound) if below else math.ceil(bound)
            options.append(st.integers(max_value=edge) if below else st.integers(min_value=edge))
        else:
            sign = -1.0 if below else 1.0
            options.append(st.floats(min_value=1e-9, max_value=BIG).map(
                lambda d, b=bound, s=sign: b + s * d))
            if is_open:
                options.append(st.just(float(bound)))
    return options


def outside_item(spec, ros=False):
    """Values that are not a valid item (never a valid lone item either)."""
    options = _out_of_range(spec)
    if spec.item is bool:
        options += [st.integers(), st.text(max_size=5), st.floats(allow_nan=True)]
    elif spec.item is str:
        options += [st.booleans(), st.floats(allow_nan=True), st.dictionaries(st.text(), st.text())]
        if not ros:   # the ROS layer takes an int for a string key as text (roslaunch's guess)
            options.append(st.integers())
        if spec.nonempty:
            options.append(st.just(""))
        if spec.pattern:   # strings that do not match it (nor "": null for optional keys)
            options.append(st.text(min_size=1, max_size=70).filter(
                lambda v: re.fullmatch(spec.pattern, v) is None))
    else:
        options += [st.booleans(), st.text(max_size=5), st.just(float("nan")),
                    st.just(float("inf")), st.just(-float("inf"))]
        if spec.item is int:
            options.append(st.floats(min_value=-BIG, max_value=BIG).filter(
                lambda v: v != int(v)))
    return st.one_of(options)


def outside(spec, ros=False):
    """Values the key must reject."""
    options = [] if spec.optional else [st.none()]
    if spec.is_list:
        item = inside_item(spec)
        if spec.length is not None:
            options.append(st.integers(0, spec.length + 2).filter(lambda n: n != spec.length)
                           .flatmap(lambda n: st.lists(item, min_size=n, max_size=n)))
        elif spec.min_length:
            options.append(st.lists(item, max_size=spec.min_length - 1))
        bad = outside_item(spec, ros).filter(lambda v: v is not None)
        # a bad item among good ones, in a list of a valid length
        size = max(spec.length or 0, spec.min_length, 1)
        options.append(st.tuples(st.lists(item, min_size=size - 1, max_size=size - 1), bad,
                                 st.integers(0, size - 1)).map(
            lambda t: t[0][:t[2]] + [t[1]] + t[0][t[2]:]))
        if spec.length is None:
            options.append(bad)   # a lone bad item
    else:
        options.append(outside_item(spec, ros))
    if spec.optional:   # "" is null for an optional string; never a value outside
        return st.one_of(options).filter(lambda v: v != "" or spec.item is not str)
    return st.one_of(options)


def as_loaded(spec, value):
    """What the loader makes of an accepted ``value`` (ints as floats, "" as null, ~ expanded,
    a lone item as a list of one)."""
    if value is None or (spec.optional and value == "" and spec.item is str):
        return None
    if spec.is_list:
        items = list(value) if isinstance(value, (list, tuple)) else [value]
        return [as_loaded(spec.__class__(None, "", item=spec.item, path=spec.path), v)
                for v in items]
    if spec.item is float:
        return float(value)
    if spec.item is str and spec.path:
        return os.path.expanduser(value)
    return value
