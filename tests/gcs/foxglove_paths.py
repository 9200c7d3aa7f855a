"""What a Foxglove layout uses, and whether a recording has it: the topics, frames and message paths of
``docs/foxglove/astrl-layout.json`` and a resolver for the part of Foxglove's message path syntax the layout
uses (``/topic{field=="text"}.field[index].field``: topic, equality filters on a string or a number, fields,
array indices)."""

from __future__ import annotations

import json
import re
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

LAYOUT = Path(__file__).resolve().parents[2] / "docs" / "foxglove" / "astrl-layout.json"

_PATH = re.compile(r"^(?P<topic>/[A-Za-z0-9_/]+)(?P<filters>(?:\{[^}]*\})*)"
                   r"(?P<fields>(?:\.[A-Za-z_]\w*(?:\[\d+\])*)*)$")
_FILTER = re.compile(r'^\{(?P<field>[A-Za-z_]\w*)==(?:"(?P<text>[^"]*)"|(?P<number>-?\d+(?:\.\d+)?))\}$')
_STEP = re.compile(r"\.([A-Za-z_]\w*)|\[(\d+)\]")


@dataclass(frozen=True)
class MessagePath:
    topic: str
    filters: tuple[tuple[str, object], ...]
    steps: tuple[str | int, ...]


def parse(path: str) -> MessagePath:
    """One message path; ValueError if it is outside the syntax above."""
    m = _PATH.match(path)
    if m is None:
        raise ValueError(f"not a message path this resolver reads: {path!r}")
    filters = []
    for part in re.findall(r"\{[^}]*\}", m["filters"]):
        f = _FILTER.match(part)
        if f is None:
            raise ValueError(f"unsupported filter {part!r} in {path!r}")
        value: object = f["text"] if f["text"] is not None else float(f["number"])
        filters.append((f["field"], value))
    steps: list[str | int] = [name if name else int(index) for name, index in _STEP.findall(m["fields"])]
    return MessagePath(m["topic"], tuple(filters), tuple(steps))


def _matches(obj: Mapping[str, Any], filters: Sequence[tuple[str, object]]) -> bool:
    return all(field in obj and obj[field] == value for field, value in filters)


def values(path: MessagePath, messages: Sequence[Mapping[str, Any]]) -> list[Any]:
    """The value at ``path`` in every message that passes its filters; KeyError/IndexError/TypeError naming the
    step where a matching message lacks it."""
    out = []
    for obj in messages:
        if not _matches(obj, path.filters):
            continue
        v: Any = obj
        for step in path.steps:
            if isinstance(step, int):
                if not isinstance(v, list):
                    raise TypeError(f"{path}: [{step}] on a {type(v).__name__}")
                if step >= len(v):
                    raise IndexError(f"{path}: index {step} past the array's {len(v)}")
                v = v[step]
            else:
                if not isinstance(v, Mapping) or step not in v:
                    raise KeyError(f"{path}: no field {step!r}")
                v = v[step]
        out.append(v)
    return out


def load_layout(path: Path = LAYOUT) -> dict[str, Any]:
    doc: dict[str, Any] = json.loads(path.read_text())
    return doc


def leaves(node: object) -> Iterator[str]:
    """The panel ids of a layout tree (``{"first", "second", "direction", ...}`` nodes, strings at the leaves)."""
    if isinstance(node, str):
        yield node
        return
    assert isinstance(node, dict) and node.get("direction") in ("row", "column"), node
    yield from leaves(node["first"])
    yield from leaves(node["second"])


def plot_paths(doc: Mapping[str, Any]) -> list[str]:
    return [p["value"] for pid, cfg in doc["configById"].items() if pid.startswith("Plot!") for p in cfg["paths"]]


def topic_uses(doc: Mapping[str, Any]) -> dict[str, str]:
    """topic -> the schema the panel that names it expects (3D, Map and Log panels)."""
    uses: dict[str, str] = {}
    for pid, cfg in doc["configById"].items():
        if pid.startswith("3D!"):
            for topic in cfg.get("topics", {}):
                uses[topic] = "foxglove.PoseInFrame"
        elif pid.startswith("map!"):
            uses[cfg["followTopic"]] = "foxglove.LocationFix"
        elif pid.startswith("RosOut!"):
            uses[cfg["topicToRender"]] = "foxglove.Log"
    return uses


def frames(doc: Mapping[str, Any]) -> set[str]:
    """The coordinate frames the 3D panel names (followed, or listed under ``transforms``)."""
    out: set[str] = set()
    for pid, cfg in doc["configById"].items():
        if pid.startswith("3D!"):
            out.add(cfg["followTf"])
            out |= {k.removeprefix("frame:") for k in cfg.get("transforms", {})}
            out |= {layer["frameId"] for layer in cfg.get("layers", {}).values() if "frameId" in layer}
    return out
