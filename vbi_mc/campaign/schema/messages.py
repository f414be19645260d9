"""A validation error of a campaign file turned into one line: the key, the value, what is allowed.

`validate` checks a parsed file against `CampaignFile` and raises `SpecError` with the first
mistake, named as a TOML user writes it (``[[fatigue.detail]] #2 curve``), unknown keys listed
with the allowed ones.
"""

from __future__ import annotations

import difflib
import typing

from pydantic import BaseModel, ValidationError

from vbi_mc.campaign.schema.tables import CampaignFile
from vbi_mc.campaign.schema.values import SpecError, error_message, excerpt, shorten


def _path(loc, data, missing=False):
    """The parts of an error location that are keys or indices of the file (union tags out)."""
    path, node = [], data
    for i, part in enumerate(loc):
        if isinstance(node, dict) and isinstance(part, str) and part in node:
            path.append(part)
            node = node[part]
        elif isinstance(node, list) and isinstance(part, int) and 0 <= part < len(node):
            path.append(part)
            node = node[part]
        elif missing and i == len(loc) - 1 and isinstance(part, str):
            path.append(part)
    return path


def _key(path, data, whole_table=False):
    """A TOML-style name: ``[table.sub] key``, ``[[fatigue.detail]] #2 curve``."""
    head, array, node, i = [], None, data, 0
    stop = len(path) if whole_table else len(path) - 1
    while i < stop:
        child = node.get(path[i]) if isinstance(node, dict) else None
        if isinstance(child, dict):
            head.append(path[i])
            node, i = child, i + 1
        elif (isinstance(child, list) and i + 1 < stop and isinstance(path[i + 1], int)
              and all(isinstance(c, dict) for c in child)):
            head.append(path[i])
            array, node, i = path[i + 1] + 1, child[path[i + 1]], i + 2
        else:
            break
    table = ""
    if head:
        table = f"[[{'.'.join(head)}]] #{array}" if array else f"[{'.'.join(head)}]"
    key = ""
    for part in path[i:]:
        key += f"[{part}]" if isinstance(part, int) else ("." if key else "") + str(part)
    return f"{table} {key}".strip()


def _unknown_keys(errors, data):
    """All unknown keys of the first table that has some, as one message."""
    extra = [e for e in errors if e["type"] == "extra_forbidden"]
    if not extra:
        return None
    parent = extra[0]["loc"][:-1]
    names = sorted(str(e["loc"][-1]) for e in extra if e["loc"][:-1] == parent)
    model = CampaignFile
    for part in parent:
        fields = getattr(model, "model_fields", {})
        if part not in fields:
            model = None
            break
        model = model_of(fields[part].annotation)
    allowed = sorted(getattr(model, "model_fields", {})) if model else []
    if not parent:
        allowed = sorted(CampaignFile.model_fields)
    # the suggestion goes before the allowed list, which a long table's message may cut
    hint = _suggestion(names, allowed)
    names = [n[:30] for n in names]
    if not parent:
        return f"unknown table(s) {names}{hint}; allowed: {', '.join(allowed)}"
    where = _key(_path(parent, data), data, whole_table=True)
    text = f"{where}: unknown key(s) {names}{hint}"
    return text + (f"; allowed: {', '.join(allowed)}" if allowed else "")


def _suggestion(names, allowed):
    """' (did you mean 'x'?)' for the unknown names that look like an allowed one."""
    pairs = [(n, difflib.get_close_matches(n, allowed, n=1, cutoff=0.6)) for n in names]
    pairs = [(n, m[0]) for n, m in pairs if m]
    if not pairs:
        return ""
    if len(names) == 1:
        return f" (did you mean {pairs[0][1]!r}?)"
    return " (did you mean " + ", ".join(f"{m!r} for {n[:30]!r}" for n, m in pairs) + "?)"


def model_of(annotation):
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in typing.get_args(annotation):
        found = model_of(arg)
        if found is not None:
            return found
    return None


def _is_table(loc):
    """Whether a location is a table of the schema (a model), not a value inside one."""
    model = CampaignFile
    for part in loc:
        if isinstance(part, int):
            continue
        fields = getattr(model, "model_fields", None)
        if fields is None or part not in fields:
            return False
        model = model_of(fields[part].annotation)
    return model is not None


def describe(exc: ValidationError, data) -> str:
    """One line for the first mistake of a validation error (without the file name)."""
    errors = exc.errors()
    unknown = _unknown_keys(errors, data)
    if unknown and errors[0]["type"] == "extra_forbidden":
        return unknown
    # a union gives one error per alternative: the most specific (deepest) says most
    first_loc = errors[0]["loc"][:1]
    same = [e for e in errors if e["loc"][:1] == first_loc]
    err = max(same, key=lambda e: (e["type"] == "value_error", len(e["loc"])))
    table_error = err["type"] == "value_error" and _is_table(err["loc"])
    key = _key(_path(err["loc"], data, err["type"] == "missing"), data, table_error)
    if err["type"] == "missing":
        if _is_table(err["loc"]):
            return f"the table [{'.'.join(map(str, err['loc']))}] is missing"
        return f"{key} is missing"
    if _is_table(err["loc"]) and err["type"] in ("model_type", "dict_type"):
        return f"[{key}] must be a table, not {excerpt(err.get('input'))}"
    if err["type"] == "value_error" and err["loc"] == ():
        return error_message(err)
    if table_error:
        return f"{key}: {error_message(err)}"
    return f"{key} = {excerpt(err.get('input'))}: {error_message(err)}"


def validate(data, path) -> CampaignFile:
    """The parsed campaign file as a `CampaignFile`, or `SpecError` with one line."""
    if not isinstance(data, dict):
        raise SpecError(f"{path}: not a campaign file")
    try:
        return CampaignFile.model_validate(data)
    except ValidationError as exc:
        raise SpecError(f"{path}: {shorten(describe(exc, data))}") from None
    except (TypeError, ValueError) as exc:   # a check that failed outside pydantic's wrapping
        raise SpecError(f"{path}: {str(exc)[:300]}") from None
