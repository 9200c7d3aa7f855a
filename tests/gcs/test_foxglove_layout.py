"""The Foxglove layout in the repo (docs/foxglove/astrl-layout.json) opens our recordings as they are: every
topic, frame and message path it uses resolves in a real recording of our vehicle (flown here, recorded by
``gcs.recorder``) to values of the kind its panel needs. That resolution is what keeps the layout honest."""

from __future__ import annotations

import asyncio
import math
from pathlib import Path
from typing import Any

import pytest
from mcap.reader import make_reader

from gcs.client import Vehicle
from gcs.recorder import Recorder, read_topics
from tests.gcs import foxglove_paths as fp
from tests.interop.conftest import vehicle_process  # noqa: F401  (fixture)

PANELS = {"3D", "map", "Plot", "RosOut"}


def test_layout_tree_and_configs_agree() -> None:
    doc = fp.load_layout()
    assert set(doc) >= {"configById", "layout", "globalVariables", "userNodes", "playbackConfig"}
    ids = list(fp.leaves(doc["layout"]))
    assert sorted(ids) == sorted(doc["configById"]) and len(ids) == len(set(ids))  # every panel placed once
    assert {i.split("!")[0] for i in ids} == PANELS
    titles = " ".join(cfg.get("title", "") for cfg in doc["configById"].values())
    for what in ("Position error", "U1", "sigma", "Wind"):
        assert what in titles
    for path in fp.plot_paths(doc):
        fp.parse(path)  # every plotted path is in the syntax the resolver checks


def test_the_resolver_rejects_what_a_recording_lacks() -> None:
    msgs: list[dict[str, Any]] = [{"name": "CTL", "data": [1.0, 2.0]}, {"name": "other", "data": [9.0]}]
    ok = fp.parse('/mavlink/DEBUG_FLOAT_ARRAY{name=="CTL"}.data[1]')
    assert ok.filters == (("name", "CTL"),) and ok.steps == ("data", 1)
    assert fp.values(ok, msgs) == [2.0]
    with pytest.raises(IndexError):
        fp.values(fp.parse('/t{name=="CTL"}.data[2]'), msgs)
    with pytest.raises(KeyError):
        fp.values(fp.parse("/t.nodata"), msgs)
    assert fp.values(fp.parse('/t{name=="nope"}.data[0]'), msgs) == []  # no match: the test below fails it
    with pytest.raises(ValueError):
        fp.parse("/t.data[1:3]")  # slices: outside what the layout may use


async def _fly(port: int, path: Path) -> None:
    with Recorder(path) as rec:
        v = await asyncio.wait_for(Vehicle.connect(f"udpin://127.0.0.1:{port}", recorder=rec), 20)
        try:
            await asyncio.wait_for(v.arm(), 10)
            await asyncio.wait_for(v.takeoff(1.0), 10)
            await asyncio.wait_for(v.gust(2.0, 3.0, 225.0, 10.0), 10)
            await asyncio.sleep(3.0)  # 12 s of vehicle time at --speed 4
        finally:
            await v.close()


@pytest.mark.timeout(120)
def test_every_path_of_the_layout_resolves_in_a_real_recording(vehicle_process, tmp_path: Path) -> None:  # noqa: ANN001, F811
    vp = vehicle_process()
    path = tmp_path / "flight.mcap"
    asyncio.run(asyncio.wait_for(_fly(vp.port, path), 100))
    doc = fp.load_layout()
    topics = read_topics(path)
    with open(path, "rb") as f:
        schemas = {ch.topic: summary_schema.name for summary in [make_reader(f).get_summary()]
                   if summary is not None for ch in summary.channels.values()
                   for summary_schema in [summary.schemas[ch.schema_id]]}

    for mp in map(fp.parse, fp.plot_paths(doc)):
        assert topics.get(mp.topic), f"{mp.topic} not in the recording"
        found = fp.values(mp, [obj for _, _, obj in topics[mp.topic]])
        numbers = [x for x in found if isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)]
        assert numbers, f"{mp} gives no number in the recording"
        assert len(numbers) > 10, f"{mp}: only {len(numbers)} samples"
    for topic, schema in fp.topic_uses(doc).items():
        assert topics.get(topic), f"{topic} (a {schema} panel's) not in the recording"
        assert schemas[topic] == schema
    child_frames = {obj["child_frame_id"] for _, _, obj in topics["/gcs/tf"]}
    parent_frames = {obj["parent_frame_id"] for _, _, obj in topics["/gcs/tf"]}
    assert fp.frames(doc) <= child_frames | parent_frames, fp.frames(doc)

    # what the panels would show is there: the gust in the wind plot, the vehicle's texts in the Log panel
    wind = [math.hypot(o["wind_x"], o["wind_y"]) for _, _, o in topics["/mavlink/WIND_COV"]]
    assert max(wind) > 1.9
    messages = [o["message"] for _, _, o in topics["/gcs/log"]]
    assert "Armed" in messages and any(m.startswith("Takeoff") for m in messages)
    assert all(o["name"] == "sysid1/compid1" for _, _, o in topics["/gcs/log"])
