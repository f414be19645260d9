"""The value types and errors of the campaign schema: numbers, grids, distributions, messages.

`SpecError` is the one-line error of a campaign file; `shorten` and `excerpt` keep a message to
one line. The annotated types (`Positive`, `Integer`, ...) are strict (a string is never read as
a number, a bool never as an integer), `grid_or_distribution` checks a design variable without
expanding it, and `error_message` words a pydantic error for a user.
"""

from __future__ import annotations

import math
from typing import Annotated, Any

from pydantic import AfterValidator, BaseModel, BeforeValidator, ConfigDict, Field, Strict

from vbi_mc.campaign import sampling

LIMITS = {
    # what a campaign may ask for at most: past these the run could not finish on any machine
    "grid_values": 10_000,        # values of one grid variable (speeds, dx, a parameter)
    "cases": 1_000_000,           # design cases (grid cells x parameter sets x models)
    "passages": 10_000_000,       # cases x track profiles
    "n_passenger": 40,            # articulated cars of a KTX
    "coaches": 60,                # coaches of a conventional train
    "axles": 2_000,               # axles of a moving-force train
    "elements": 2_000,            # beam elements of an inline bridge
    "tracks": 8,
    "points": 100,
    "histories": 1_000,
    "details": 100,
    "list": 100_000,              # any other list in the file
}

EXCERPT = 60   # characters of a value quoted in a message
MESSAGE = 300  # characters of a message after the file name


class SpecError(ValueError):
    """A campaign file error (reported in one line; the CLI exits with status 2)."""


def shorten(message, width=MESSAGE):
    """One line of at most ``width`` characters."""
    line = " ".join(str(message).split())
    return line if len(line) <= width else line[:width - 1] + "…"


def excerpt(value, width=EXCERPT):
    """A short repr of a value for messages (long lists and strings are cut)."""
    text = repr(value)
    if len(text) <= width:
        return text
    if isinstance(value, (list, tuple)):
        return f"{text[:width - 16]}… ({len(value)} items)"
    return text[:width - 1] + "…"


# ----------------------------------------------------------------------------- value types


def _integral(v):
    # TOML writes 3.0 for an integer sometimes; accept it, but never a bool or 2.7
    if isinstance(v, float) and v.is_integer() and math.isfinite(v):
        return int(v)
    return v


Number = Annotated[float, Strict(), Field(allow_inf_nan=False)]
Positive = Annotated[float, Strict(), Field(gt=0, allow_inf_nan=False)]
NonNegative = Annotated[float, Strict(), Field(ge=0, allow_inf_nan=False)]
Integer = Annotated[int, BeforeValidator(_integral), Strict()]
Text = Annotated[str, Strict(), Field(max_length=2_000)]


def bounded_list(item, low=0, high=LIMITS["list"]):
    return Annotated[list[item], Field(min_length=low, max_length=high)]


class Table(BaseModel):
    """A TOML table: unknown keys are refused, types are strict."""

    model_config = ConfigDict(extra="forbid", frozen=True)


def percent_hint(value):
    """What a damping ratio written in percent means as the fraction the file wants."""
    if 1 <= value <= 100:
        return (f": a damping ratio is a fraction of critical damping ({value:g} % is "
                f"{value / 100:g})")
    return ""


def _below_one(v):
    if v >= 1:
        raise ValueError(f"must be < 1{percent_hint(v)}")
    return v


DampingRatio = Annotated[float, Strict(), Field(ge=0.0, allow_inf_nan=False),
                         AfterValidator(_below_one)]


def number_list(v, where, low=-math.inf, high=math.inf, allow_none=False, hint=None):
    """The finite numbers of ``v`` in ``low .. high``; ``hint(x)`` adds to an out-of-range
    message."""
    out = []
    for i, x in enumerate(v):
        if allow_none and x == "none":
            continue
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
            raise ValueError(f"item {i} = {excerpt(x)} is not a finite number"
                             + (" or 'none'" if allow_none else ""))
        if not low <= x <= high:
            raise ValueError(f"item {i} = {x!r} is outside {low:g} .. {high:g}"
                             + (hint(x) if hint else ""))
        out.append(float(x))
    return out


def _distribution_params(spec):
    for k, v in spec.items():
        if k == "dist":
            if not isinstance(v, str):
                raise ValueError(f"dist = {excerpt(v)} must be the name of a scipy.stats "
                                 "distribution")
            continue
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ValueError(f"parameter {k} = {excerpt(v)} must be a finite number")


def grid_or_distribution(low, high, unit="", allow_none=False, hint=None):
    """A design variable: a number, a list, ``{start, stop, step}`` or ``{dist = ..., ...}``.

    The value is checked (types, range, the size of a range) and kept as written, so that the
    campaign's hash follows the file. ``hint(x)`` adds to the message of a value out of range.
    """

    def check(v):
        if isinstance(v, bool):
            raise ValueError("must be a number, a list, {start, stop, step} or "
                             "{dist = ..., ...}")
        if isinstance(v, (int, float)):
            number_list([v], "", low, high, hint=hint)
            return v
        if isinstance(v, list):
            if not v:
                raise ValueError("must list at least one value")
            number_list(v, "", low, high, allow_none, hint)   # a bad entry before the count
            if len(v) > LIMITS["grid_values"]:
                raise ValueError(f"{len(v)} values: at most {LIMITS['grid_values']}")
            if allow_none and all(x == "none" for x in v):
                return v
            return v
        if isinstance(v, dict) and "dist" in v:
            _distribution_params(v)
            dist = sampling.distribution(v, "distribution")
            lo, hi = dist.ppf([1e-9, 1 - 1e-9])   # practical range: draws beyond are never seen
            if lo < low or hi > high:
                raise ValueError(f"the distribution must lie in {low:g} .. {high:g}{unit} (its "
                                 f"1e-9 and 1-1e-9 quantiles are {lo:.4g} and {hi:.4g})"
                                 + (hint(float(dist.ppf(0.5))) if hint else ""))
            return v
        if isinstance(v, dict) and set(v) == {"start", "stop", "step"}:
            start, stop, step = number_list([v["start"], v["stop"], v["step"]], "",
                                             -math.inf, math.inf)
            if not step > 0 or stop < start:
                raise ValueError("need step > 0 and stop >= start")
            n = math.floor((stop - start) / step + 1e-9) + 1
            if n > LIMITS["grid_values"]:
                raise ValueError(f"the range has {n:.3g} values: at most "
                                 f"{LIMITS['grid_values']} (raise step)")
            number_list([start, start + (n - 1) * step], "", low, high, hint=hint)
            return v
        raise ValueError("must be a number, a list, {start, stop, step} or {dist = ..., ...}")

    return Annotated[Any, AfterValidator(check)]


def grid_size(v):
    """Number of grid values of a design variable (0 for a distribution), without expanding it."""
    if isinstance(v, dict) and "dist" in v:
        return 0
    if isinstance(v, dict):
        return math.floor((float(v["stop"]) - float(v["start"])) / float(v["step"]) + 1e-9) + 1
    return len(v) if isinstance(v, list) else 1


def _number(x):
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _first_non_number(items):
    """"; item i = … is not a number" for a list of numbers with a stray entry (too long to
    show in the excerpt), else ""."""
    if not isinstance(items, list) or not items or not _number(items[0]):
        return ""
    for i, x in enumerate(items):
        if not _number(x):
            return f"; item {i} = {excerpt(x)} is not a finite number either"
    return ""


def error_message(err):
    """A pydantic error's complaint in the words of the campaign reference."""
    kind = err["type"]
    ctx = err.get("ctx") or {}
    if kind == "missing":
        return "is missing"
    if kind == "extra_forbidden":
        return "is not a key here"
    if kind in ("float_type", "int_type", "float_parsing", "int_from_float"):
        return "must be " + ("an integer" if kind.startswith("int") else "a number")
    if kind == "string_type":
        return "must be a string"
    if kind in ("list_type", "tuple_type"):
        return "must be a list"
    if kind in ("dict_type", "model_type", "model_attributes_type"):
        return "must be a table"
    if kind == "finite_number":
        return "must be a finite number"
    if kind == "literal_error":
        return f"allowed {ctx.get('expected', '')}"
    bounds = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<",
              "less_than_equal": "<="}
    if kind in bounds:
        value = next(iter(ctx.values()))
        return f"must be {bounds[kind]} {value:g}" if isinstance(value, (int, float)) else \
            err["msg"]
    if kind in ("too_short", "too_long"):
        return (f"has {ctx.get('actual_length')} items: allowed "
                f"{'at least' if kind == 'too_short' else 'at most'} "
                f"{ctx.get('min_length', ctx.get('max_length'))}"
                + _first_non_number(err.get("input")))
    if kind == "string_too_short":
        return "must not be empty"
    if kind == "string_pattern_mismatch":
        return "letters, digits and _ only" if "A-Za-z0-9_" in ctx.get("pattern", "") else \
            "must not be blank"
    if kind == "value_error":
        return str(err["msg"]).removeprefix("Value error, ")
    if kind == "bool_type":
        return "must be true or false"
    return str(err["msg"])
