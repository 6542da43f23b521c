"""`bevforge synth nuscenes` writes the lane-level map layers (road_segment, road_block, lane,
stop_line, road_divider, lane_divider) consistent with its drivable area, checked here with
shapely on the written map expansion JSON alone (not with bevforge's reader or the generator's
geometry): segments are valid, disjoint and tile the drivable area; blocks and lanes lie in
their road segments; dividers lie inside the drivable area and off the crossings; stop lines
lie on the drivable area next to the crossing they name. Then `generate --preset
bevfusion-map` must draw non-empty divider and stop_line layers from them, also for a
map expansion 1.0 file (no version key, no lane graph tables)."""
import json
import pathlib
import shutil
import sys
import tempfile

import numpy as np
from shapely.geometry import LineString, Polygon
from shapely.ops import unary_union

from e2e_common import run

LOCATIONS = ("boston-seaport", "singapore-onenorth")


def load_map(path):
    m = json.loads(path.read_text())
    nodes = {n["token"]: (n["x"], n["y"]) for n in m["node"]}
    polygons = {p["token"]: Polygon([nodes[t] for t in p["exterior_node_tokens"]],
                                    [[nodes[t] for t in h["node_tokens"]] for h in p["holes"]])
                for p in m["polygon"]}
    lines = {l["token"]: LineString([nodes[t] for t in l["node_tokens"]]) for l in m["line"]}
    return m, polygons, lines


def check_location(path, version):
    m, polygons, lines = load_map(path)
    assert ("version" in m) == (version != "1.0"), path
    assert ("lane_connector" in m) == (version != "1.0"), path
    drivable = unary_union([polygons[t] for r in m["drivable_area"] for t in r["polygon_tokens"]
                            if polygons[t].is_valid])
    segments = {r["token"]: polygons[r["polygon_token"]] for r in m["road_segment"]}
    for layer in ("road_segment", "road_block", "lane", "stop_line"):
        assert len(m[layer]) > 50, (layer, len(m[layer]))
        for r in m[layer]:
            assert polygons[r["polygon_token"]].is_valid, (layer, r["token"])
    assert len(m["road_divider"]) > 50 and len(m["lane_divider"]) > 50
    # Road segments: inside the drivable area, pairwise disjoint, covering it.
    segment_union = unary_union(list(segments.values()))
    assert sum(s.area for s in segments.values()) <= segment_union.area * (1 + 1e-6)
    assert segment_union.difference(drivable).area < 1e-3 * drivable.area
    assert segment_union.area >= 0.995 * drivable.area, (segment_union.area, drivable.area)
    kinds = {r["is_intersection"] for r in m["road_segment"]}
    assert kinds == {True, False}, kinds
    da_tokens = {r["token"] for r in m["drivable_area"]}
    assert all(r["drivable_area_token"] in da_tokens for r in m["road_segment"])
    # Blocks and lanes inside their segment (lanes: some non-intersection segment).
    for r in m["road_block"]:
        seg = segments[r["road_segment_token"]]
        assert polygons[r["polygon_token"]].difference(seg).area < 1e-3, r["token"]
    stretches = unary_union([segments[r["token"]] for r in m["road_segment"]
                             if not r["is_intersection"]]).buffer(1e-6)
    lane_area = 0.0
    for r in m["lane"]:
        assert r["lane_type"] == "CAR"
        lane = polygons[r["polygon_token"]]
        assert lane.difference(stretches).area < 1e-3, r["token"]
        lane_area += lane.area
    # Dividers inside the drivable area and off the crossings; every divider
    # references a real line.
    crossings = {r["token"]: polygons[r["polygon_token"]] for r in m["ped_crossing"]}
    crossing_union = unary_union([c for c in crossings.values() if c.is_valid])
    grown = drivable.buffer(1e-6)
    divider_length = 0.0
    for layer in ("road_divider", "lane_divider"):
        for r in m[layer]:
            line = lines[r["line_token"]]
            assert line.difference(grown).length < 1e-6, (layer, r["token"])
            assert not line.intersects(crossing_union), (layer, r["token"])
            divider_length += line.length
    for r in m["road_divider"]:
        assert r["road_segment_token"] in segments
    line_nodes = {l["token"]: l["node_tokens"] for l in m["line"]}
    for r in m["lane_divider"]:
        assert [s["node_token"] for s in r["lane_divider_segments"]] == line_nodes[r["line_token"]]
    # Stop lines: on the drivable area, off the crossings, within 2 m of a crossing
    # (the named one for PED_CROSSING); types as in the real maps.
    types = set()
    blocks = {r["token"] for r in m["road_block"]}
    for r in m["stop_line"]:
        stop = polygons[r["polygon_token"]]
        types.add(r["stop_line_type"])
        assert stop.difference(grown).area < 1e-6, r["token"]
        assert stop.intersection(crossing_union).area < 1e-6, r["token"]
        assert r["road_block_token"] in blocks, r["token"]
        if r["stop_line_type"] == "PED_CROSSING":
            assert len(r["ped_crossing_tokens"]) == 1
            assert stop.distance(crossings[r["ped_crossing_tokens"][0]]) < 2.0, r["token"]
        else:
            assert stop.distance(crossing_union) < 2.0, r["token"]
    assert types <= {"PED_CROSSING", "TRAFFIC_LIGHT", "STOP_SIGN", "TURN_STOP", "YIELD"}
    assert len(types) >= 2, types
    return len(m["polygon"]), divider_length, lane_area / drivable.area


def check_bevfusion_labels(data, out):
    """Every sample's divider and stop_line cells, and how many of them the label also marks
    drivable (the lines and stop lines lie on the road)."""
    from PIL import Image
    run("generate", "nuscenes", "--dataroot", data, "--version", "v1.0-mini", "--out", out,
        "--preset", "bevfusion-map", "--quiet")
    meta = json.loads((out / "labels.json").read_text())
    bit = {layer["name"]: layer["bit"] for layer in meta["layers"]}
    totals = {"divider": 0, "stop_line": 0}
    on_road = dict(totals)
    pngs = sorted(out.glob("*.png"))
    assert pngs
    for path in pngs:
        value = np.array(Image.open(path), dtype=np.uint16).astype(np.uint32)
        drivable = (value >> bit["drivable_area"]) & 1 == 1
        for name in totals:
            layer = (value >> bit[name]) & 1 == 1
            totals[name] += int(layer.sum())
            on_road[name] += int((layer & drivable).sum())
    for name, cells in totals.items():
        assert cells > 0, f"{name}: no cell set in {len(pngs)} labels"
        assert on_road[name] >= 0.95 * cells, (name, on_road[name], cells)
    return len(pngs), totals


def main():
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="bevforge-synth-map-"))
    try:
        for version in ("1.3", "1.0"):
            data = tmp / f"data-{version}"
            run("synth", "nuscenes", data, "--scenes", 2, "--samples", 2, "--seed", 5,
                "--map-version", version)
            for location in LOCATIONS:
                n, length, lane_share = check_location(data / "maps" / "expansion" / f"{location}.json",
                                                       version)
                print(f"map {version} {location}: {n} polygons, dividers {length:.0f} m, "
                      f"lanes {100 * lane_share:.0f} % of the drivable area")
            samples, cells = check_bevfusion_labels(data, tmp / f"labels-{version}")
            print(f"bevfusion-map on map {version}: {samples} samples, cells {cells}")
        return 0
    finally:
        shutil.rmtree(tmp)


if __name__ == "__main__":
    sys.exit(main())
