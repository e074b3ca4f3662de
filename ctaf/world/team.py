"""Parse ``--team`` specifications such as ``legged:4,wheeled:2,flying:1``; compare teams."""

from __future__ import annotations

import re

from ctaf.capability.model import ROBOT_TYPES
from ctaf.errors import InputError
from ctaf.validation import check_limit

_ITEM = re.compile(r"^([A-Za-z]+)(?::(\S+))?$")


def parse_team(spec: str, source: str = "--team") -> list[dict]:
    """Turn a team spec into ``[[robots]]`` tables with default capabilities.

    Each comma-separated item is ``TYPE[:COUNT]`` (COUNT defaults to 1). Robots are
    numbered per type in the order given: ``legged:2,wheeled:1`` gives ``legged1``,
    ``legged2``, ``wheeled1``. A type may appear more than once; numbering continues.

    Args:
        spec: the specification, e.g. ``"legged:4,wheeled:2,flying:1"``.
        source: what to name as the error's source (the CLI option by default).

    Returns:
        A list of robot dicts ``{"id": ..., "type": ..., "start_s": 0.0}``.

    Raises:
        InputError: on an empty spec, an unknown type or a count that is not a
            positive integer.
    """
    if not isinstance(spec, str) or not spec.strip():
        raise InputError(source, "team", "empty team spec (expected e.g. legged:4,wheeled:2)")
    robots: list[dict] = []
    counters: dict[str, int] = {}
    for position, raw in enumerate(spec.split(",")):
        item = raw.strip()
        field = f"item {position + 1}"
        if not item:
            raise InputError(source, field, f"empty item in {spec!r}")
        match = _ITEM.match(item)
        if not match:
            raise InputError(source, field, f"{item!r} is not TYPE:COUNT")
        rtype, count_text = match.group(1).lower(), match.group(2)
        if rtype not in ROBOT_TYPES:
            raise InputError(source, field, f"unknown robot type {match.group(1)!r} "
                             f"(known: {', '.join(ROBOT_TYPES)})")
        if count_text is None:
            count = 1
        elif count_text.isascii() and count_text.isdigit() and len(count_text) <= 30 \
                and int(count_text) > 0:
            count = int(count_text)
        else:
            raise InputError(source, field, f"count {count_text!r} must be a positive integer")
        check_limit("robots", len(robots) + count, source, "team")
        for _ in range(count):
            counters[rtype] = counters.get(rtype, 0) + 1
            robots.append({"id": f"{rtype}{counters[rtype]}", "type": rtype, "start_s": 0.0})
    return robots


def team_counts(types) -> tuple[tuple[str, int], ...]:
    """The team as a multiset of robot types: sorted ``(type, count)`` pairs.

    ``types`` is an iterable of type names or of objects with a ``type``
    attribute (robot specs). Two teams are the same formation when these agree,
    whatever the order their robots are listed in.
    """
    counts: dict[str, int] = {}
    for t in types:
        name = t if isinstance(t, str) else t.type
        counts[name] = counts.get(name, 0) + 1
    return tuple(sorted(counts.items()))


def spec_key(spec: str, source: str = "--team") -> tuple[tuple[str, int], ...]:
    """:func:`team_counts` of a team spec (validated with :func:`parse_team`)."""
    return team_counts(r["type"] for r in parse_team(spec, source))


def team_spec(types) -> str:
    """A canonical spec for a team, e.g. ``legged:1,wheeled:1`` (types sorted)."""
    return ",".join(f"{t}:{n}" for t, n in team_counts(types))
