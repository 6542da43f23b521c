"""Map lines, outlines and vectors end to end (`--preset hdmapnet`, `bevfusion-map`, `--vectors`).

On a synthetic nuScenes dataroot, against an independent implementation from
the map expansion JSON with shapely (union, boundary, clipping) and numpy
(distances of cell centres):

- hdmapnet labels: the ped_crossing and boundary bits are set exactly where a
  cell centre lies within half the line width (0.75 m, or --line-width) of
  the outline of the union of the crossings / of road_segment + lane; the
  divider bit is that of the map's dividers (none on today's synthetic map).
- vectors: per class, the elements cover exactly the expected outline (or
  line) clipped to the view, closed elements are rings inside the view,
  tokens name the records, every file validates against
  schemas/vectors.schema.json; --vector-points N gives N points equally spaced
  by arc length with the ends kept; --jobs 1 and --jobs 2 write the same bytes.
- bevfusion-map (lidar view) vectors outline drivable_area etc. the same way.
- where filters (is_intersection) on labels and vectors.
- when present, the bevfusion-reference fixture's real-schema map (every line and polygon
  layer): hdmapnet labels and vectors, dividers included. Outlines are compared within a
  few mm: bevforge snaps the union to 1 mm, the expectation closes slivers by a 1 mm
  morphological closing.
- shards: each sample has a vectors.json member equal to the PNG layout's
  file, and python/bevforge_data returns them.
Exit 77 without torch or shapely."""
import hashlib
import json
import math
import os
import pathlib
import sys
import tempfile

import jsonschema
import numpy as np
from PIL import Image

try:
    import torch  # noqa: F401
    from shapely.geometry import LineString, MultiLineString, Polygon, box
    from shapely.ops import unary_union
except ImportError as e:
    print(f"skipped: {e.name} is not installed (scripts/install-deps.sh)")
    sys.exit(77)

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "python"))
sys.path.insert(0, str(ROOT / "tests"))
from bevforge_data import ShardDataset, read_vectors  # noqa: E402
from e2e_common import run, tree_digest  # noqa: E402

VERSION = "v1.0-mini"  # the synthetic dataroot's; the fixture's is set in main()
FIXTURES = pathlib.Path(os.environ.get("BEV_FIXTURES_DIR", ROOT.parent / "shared" / "fixtures"))
SCHEMA = json.loads((ROOT / "schemas/vectors.schema.json").read_text())


def table(data, name):
    return json.loads((data / VERSION / f"{name}.json").read_text())


def quat_to_matrix(q):
    w, x, y, z = (v / math.sqrt(sum(c * c for c in q)) for v in q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def frames(data, frame):
    """sample token -> (location, yaw, (x, y)) of the ego or LIDAR_TOP frame at the keyframe."""
    by = lambda rows: {r["token"]: r for r in rows}  # noqa: E731
    poses, calib, sensors = by(table(data, "ego_pose")), by(table(data, "calibrated_sensor")), by(table(data, "sensor"))
    samples, scenes, logs = by(table(data, "sample")), by(table(data, "scene")), by(table(data, "log"))
    out = {}
    for sd in table(data, "sample_data"):
        cs = calib[sd["calibrated_sensor_token"]]
        if sensors[cs["sensor_token"]]["channel"] != "LIDAR_TOP" or not sd["is_key_frame"]:
            continue
        pose = poses[sd["ego_pose_token"]]
        r, t = quat_to_matrix(pose["rotation"]), np.array(pose["translation"])
        if frame == "lidar":
            t = t + r @ np.array(cs["translation"])
            r = r @ quat_to_matrix(cs["rotation"])
        location = logs[scenes[samples[sd["sample_token"]]["scene_token"]]["log_token"]]["location"]
        out[sd["sample_token"]] = (location, math.atan2(r[1, 0], r[0, 0]), t[:2])
    return out


class MapFile:
    def __init__(self, path):
        m = json.loads(path.read_text())
        nodes = {n["token"]: (n["x"], n["y"]) for n in m["node"]}
        polygons = {p["token"]: Polygon([nodes[t] for t in p["exterior_node_tokens"]],
                                        [[nodes[t] for t in h["node_tokens"]] for h in p["holes"]])
                    for p in m["polygon"]}
        lines = {l["token"]: [nodes[t] for t in l["node_tokens"]] for l in m.get("line", [])}
        self.polygons, self.lines = {}, {}
        for layer in ("drivable_area", "road_segment", "lane", "ped_crossing", "walkway", "stop_line",
                      "carpark_area"):
            found = []
            for rec in m.get(layer, []):
                for t in rec.get("polygon_tokens", [rec.get("polygon_token")]):
                    found.append((rec["token"], polygons[t]))
            self.polygons[layer] = found
        for layer in ("road_divider", "lane_divider"):
            self.lines[layer] = [(rec["token"], lines[rec["line_token"]]) for rec in m.get(layer, [])
                                 if lines[rec["line_token"]]]


def to_frame(points, yaw, origin):
    c, s = math.cos(yaw), math.sin(yaw)
    p = np.asarray(points, dtype=float) - origin
    return np.stack([c * p[:, 0] + s * p[:, 1], -s * p[:, 0] + c * p[:, 1]], axis=1)


def outline(map_file, layers, yaw, origin):
    """The boundary of the union of the layers' valid polygons, in the frame."""
    parts = []
    for layer in layers:
        for _, poly in map_file.polygons[layer]:
            if poly.is_valid:
                parts.append(Polygon(to_frame(poly.exterior.coords, yaw, origin),
                                     [to_frame(h.coords, yaw, origin) for h in poly.interiors]))
    if not parts:
        return MultiLineString()
    # A morphological closing by 1 mm (mitred, so corners stay): real maps' T-junctions leave
    # micron-wide slivers in an exact union, which bevforge closes by snapping to 1 mm.
    closed = unary_union([p.buffer(1e-3, join_style=2) for p in parts]).buffer(-1e-3, join_style=2)
    return closed.boundary


def dividers(map_file, yaw, origin):
    lines = [LineString(to_frame(pts, yaw, origin)) if len(pts) > 1 else None
             for layer in ("road_divider", "lane_divider") for _, pts in map_file.lines[layer]]
    return MultiLineString([l for l in lines if l is not None])


def segments_of(geometry):
    segs = []
    for g in getattr(geometry, "geoms", [geometry]):
        if g.is_empty or g.geom_type not in ("LineString", "LinearRing"):
            continue
        c = np.asarray(g.coords)
        segs.extend(zip(c[:-1], c[1:]))
    return np.array(segs).reshape(-1, 2, 2)


def distance_to(segs, px, py):
    """Distance of every point to the nearest segment (numpy, by hand)."""
    d = np.full(px.shape, np.inf)
    for (ax, ay), (bx, by) in segs:
        dx, dy = bx - ax, by - ay
        l2 = dx * dx + dy * dy
        t = np.clip(((px - ax) * dx + (py - ay) * dy) / l2, 0, 1) if l2 > 0 else 0
        d = np.minimum(d, np.hypot(ax + t * dx - px, ay + t * dy - py))
    return d


def lines_only(geometry):
    return [g for g in getattr(geometry, "geoms", [geometry]) if g.geom_type in ("LineString", "LinearRing")
            and g.length > 0]


def check_elements(got, expected, view_box, what):
    """Our elements of one class against shapely's expected geometry clipped to the view."""
    want = lines_only(expected.intersection(view_box))
    got_lines = [LineString(e["points"]) for e in got]
    got_len, want_len = sum(l.length for l in got_lines), sum(l.length for l in want)
    # Outlines are unions snap-rounded to 1 mm (geom/polyline.h: real maps' T-junctions would
    # leave micron-wide slivers): within a few mm of shapely's exact union.
    assert abs(got_len - want_len) < 5e-3 * max(1, len(want)), f"{what}: length {got_len} != {want_len}"
    if want:
        ours, theirs = MultiLineString(got_lines), MultiLineString(want)
        assert ours.hausdorff_distance(theirs) < 5e-3, f"{what}: {ours.hausdorff_distance(theirs)}"
    for e in got:
        if e["closed"]:
            assert e["points"][0] == e["points"][-1], what
            assert view_box.buffer(1e-6).contains(LineString(e["points"])), f"{what}: closed ring leaves the view"
    return len(want)


def label_bits(path, nx, ny):
    value = np.array(Image.open(path), dtype=np.uint16)
    assert value.shape == (nx, ny), value.shape
    return value


def check_hdmapnet(data, out, width, maps):
    labels_json = json.loads((out / "labels.json").read_text())
    assert labels_json["preset"] == "hdmapnet" and labels_json["view"]["nx"] == 400
    assert [l["sources"].get("width_m") for l in labels_json["layers"]] == [width] * 3
    assert "vectors=as clipped" in labels_json["options"]
    x0, x1, y0, y1, res = -30.0, 30.0, -15.0, 15.0, 0.15
    view_box = box(x0, y0, x1, y1)
    ci = x0 + (np.arange(400) + 0.5) * res
    cj = y0 + (np.arange(200) + 0.5) * res
    px, py = np.meshgrid(ci, cj, indexing="ij")
    poses = frames(data, "ego")
    counts = {"divider": 0, "ped_crossing": 0, "boundary": 0, "cells": 0}
    for token, (location, yaw, origin) in poses.items():
        map_file = maps[location]
        bits = label_bits(out / f"{token}.png", 400, 200)
        doc = json.loads((out / f"{token}.vectors.json").read_text())
        jsonschema.validate(doc, SCHEMA)
        assert doc["key"] == token and doc["classes"] == ["divider", "ped_crossing", "boundary"]
        expected = {"divider": dividers(map_file, yaw, origin),
                    "ped_crossing": outline(map_file, ["ped_crossing"], yaw, origin),
                    "boundary": outline(map_file, ["road_segment", "lane"], yaw, origin)}
        records = {name: {t for layer in layers for t, _ in map_file.polygons[layer]}
                   for name, layers in (("ped_crossing", ["ped_crossing"]), ("boundary", ["road_segment", "lane"]))}
        records["divider"] = {t for layer in map_file.lines for t, _ in map_file.lines[layer]}
        for k, name in enumerate(doc["classes"]):
            got = [e for e in doc["elements"] if e["class"] == name]
            assert all(e["class_index"] == k for e in got)
            assert all(set(e["tokens"]) <= records[name] and e["tokens"] for e in got), name
            n = check_elements(got, expected[name], view_box, f"{token} {name}")
            if name in counts:
                counts[name] += n
            # The raster: centre within width / 2 of the (whole) outline.
            near = box(x0 - 2, y0 - 2, x1 + 2, y1 + 2)
            segs = segments_of(expected[name].intersection(near))
            d = distance_to(segs, px, py) if len(segs) else np.full(px.shape, np.inf)
            want = d <= width / 2
            have = ((bits >> k) & 1).astype(bool)
            tie = np.abs(d - width / 2) < 5e-3  # within the outlines' 1 mm snapping
            assert np.array_equal(want[~tie], have[~tie]), \
                f"{token} {name}: {int((want != have)[~tie].sum())} cells differ"
            counts["cells"] += int(have.sum())
    # The synthetic map must exercise both outline classes.
    assert counts["ped_crossing"] > 0 and counts["boundary"] > 0 and counts["cells"] > 0, counts
    return counts


def check_resampled(out_clipped, out_points, n):
    for path in sorted(out_points.glob("*.vectors.json")):
        doc = json.loads(path.read_text())
        base = json.loads((out_clipped / path.name).read_text())
        assert doc["points_per_element"] == n
        assert len(doc["elements"]) == len(base["elements"])
        for e, b in zip(doc["elements"], base["elements"]):
            assert len(e["points"]) == n and e["class"] == b["class"] and e["closed"] == b["closed"]
            line = LineString(b["points"])  # closed ones already repeat their start
            assert np.allclose(e["points"][0], b["points"][0], atol=2e-6)
            assert np.allclose(e["points"][-1], b["points"][-1], atol=2e-6)
            # Arc positions along the original: equal steps of length / (n - 1).
            along = np.array([line.project(LineString([p, p]).centroid) for p in e["points"][1:-1]])
            steps = np.diff(np.concatenate([[0.0], along, [line.length]]))
            if not b["closed"]:
                assert np.allclose(steps, line.length / (n - 1), atol=1e-4), steps


def check_bevfusion(data, out, maps):
    poses = frames(data, "lidar")
    view_box = box(-50, -50, 50, 50)
    outlined = 0
    for sample in ShardDataset(out / "shards", return_meta=True):
        token = sample["meta"]["sample_token"] if "sample_token" in sample["meta"] else sample["meta"]["key"]
        location, yaw, origin = poses[token]
        vectors = sample["vectors"]
        for name in ("drivable_area", "ped_crossing", "walkway", "carpark_area"):
            got = [{"points": e["points"].tolist(), "closed": e["closed"]} for e in vectors if e["class"] == name]
            outlined += check_elements(got, outline(maps[location], [name], yaw, origin), view_box,
                                       f"{token} {name}")
        assert not [e for e in vectors if e["class"] == "divider"] or any(maps[location].lines.values())
    assert outlined > 0


def check_where(data, tmp, common):
    """A class file filtering road_segment on is_intersection: the junction layer is the
    cells inside the intersection records' polygons only (shapely), its vectors their outline."""
    from shapely import vectorized
    classes = tmp / "junction.json"
    classes.write_text(json.dumps({"format": "bevforge-layer-set-v1", "name": "junction", "dataset": "nuscenes",
                                   "layers": [{"name": "junction", "map_polygons": ["road_segment"],
                                               "where": {"is_intersection": True}},
                                              {"name": "stretch", "map_polygons": ["road_segment"],
                                               "where": {"is_intersection": False}},
                                              {"name": "road", "map_polygons": ["road_segment"]}]}))
    out = tmp / "junction"
    run(*common, "--out", out, "--view", "ego", "--extent", "-30,30,-30,30", "--resolution", "0.5",
        "--classes", classes, "--vectors")
    assert json.loads((out / "labels.json").read_text())["layers"][0]["sources"]["where"] == \
        {"is_intersection": [True]}
    raw = {p.stem: json.loads(p.read_text()) for p in (data / "maps/expansion").glob("*.json")}
    centres = -30 + (np.arange(120) + 0.5) * 0.5
    px, py = np.meshgrid(centres, centres, indexing="ij")
    junction_cells = road_cells = 0
    for token, (location, yaw, origin) in frames(data, "ego").items():
        m = raw[location]
        nodes = {n["token"]: (n["x"], n["y"]) for n in m["node"]}
        polys = {p["token"]: p for p in m["polygon"]}
        def poly(rec):  # noqa: E306
            p = polys[rec["polygon_token"]]
            return Polygon(to_frame([nodes[t] for t in p["exterior_node_tokens"]], yaw, origin),
                           [to_frame([nodes[t] for t in h["node_tokens"]], yaw, origin) for h in p["holes"]])
        junctions = [poly(r) for r in m["road_segment"] if r.get("is_intersection") is True]
        stretches = [poly(r) for r in m["road_segment"] if r.get("is_intersection") is False]
        roads = [poly(r) for r in m["road_segment"]]
        bits = label_bits(out / f"{token}.png", 120, 120)
        for k, shapes in ((0, junctions), (1, stretches), (2, roads)):
            want = np.zeros(px.shape, dtype=bool)
            for shape in shapes:
                want |= vectorized.contains(shape, px, py)
            assert np.array_equal(want, ((bits >> k) & 1).astype(bool)), f"{token} layer {k}"
        junction_cells += int((bits & 1).sum())
        road_cells += int(((bits >> 2) & 1).sum())
        doc = json.loads((out / f"{token}.vectors.json").read_text())
        wanted = unary_union(junctions).boundary if junctions else MultiLineString()
        check_elements([e for e in doc["elements"] if e["class"] == "junction"], wanted,
                       box(-30, -30, 30, 30), f"{token} junction")
    # (Today's synthetic road segments are all intersections: the stretch layer is
    # empty and the junction layer the whole road, both by the records' fields.)
    assert 0 < junction_cells <= road_cells, (junction_cells, road_cells)


def check_fixture(tmp):
    """The BEVFusion reference dataroot (a real-schema map with every line and polygon layer):
    hdmapnet labels and vectors, dividers included, against shapely + numpy."""
    global VERSION
    data = FIXTURES / "bevfusion-reference" / "dataroot"
    if not data.is_dir():
        print("fixture bevfusion-reference absent: skipped that part")
        return
    saved, VERSION = VERSION, "v1.0-trainval"
    try:
        maps = {p.stem: MapFile(p) for p in (data / "maps/expansion").glob("*.json")}
        out = tmp / "fixture"
        run("generate", "nuscenes", "--dataroot", data, "--version", VERSION, "--quiet", "--out", out,
            "--preset", "hdmapnet", "--vectors")
        counts = check_hdmapnet(data, out, 0.75, maps)
        assert counts["divider"] > 0, counts
        print(f"fixture: {counts}")
    finally:
        VERSION = saved


def main():
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        data = tmp / "data"
        run("synth", "nuscenes", data, "--scenes", 1, "--samples", 3, "--seed", 7)
        maps = {p.stem: MapFile(p) for p in (data / "maps/expansion").glob("*.json")}
        common = ["generate", "nuscenes", "--dataroot", data, "--version", VERSION, "--quiet"]
        out1, out2 = tmp / "hd1", tmp / "hd2"
        run(*common, "--out", out1, "--preset", "hdmapnet", "--vectors", "--format", "png,shards", "--jobs", 1)
        run(*common, "--out", out2, "--preset", "hdmapnet", "--vectors", "--format", "png,shards", "--jobs", 2)
        assert tree_digest(out1) == tree_digest(out2), "output depends on --jobs"
        check_hdmapnet(data, out1, 0.75, maps)
        # Shards: the member equals the PNG layout's file; the reader returns it.
        n = 0
        for sample in ShardDataset(out1 / "shards", return_meta=True):
            key = sample["meta"]["key"] if "key" in sample["meta"] else sample["meta"]["sample_token"]
            want = read_vectors(out1 / f"{key}.vectors.json")
            assert len(want) == len(sample["vectors"])
            for a, b in zip(sample["vectors"], want):
                assert a["class"] == b["class"] and a["tokens"] == b["tokens"] and a["closed"] == b["closed"]
                assert torch.equal(a["points"], b["points"])
                assert a["points"].dtype == torch.float32 and a["points"].shape[1] == 2
            n += 1
        assert n == 3
        # Another width, recorded and drawn.
        out3 = tmp / "hd3"
        run(*common, "--out", out3, "--preset", "hdmapnet", "--vectors", "--line-width", 0.3)
        check_hdmapnet(data, out3, 0.3, maps)
        # Resampled to 12 points.
        out4 = tmp / "hd4"
        run(*common, "--out", out4, "--preset", "hdmapnet", "--vectors", "--vector-points", 12)
        check_resampled(out1, out4, 12)
        # A rerun into a finished directory changes nothing.
        before = tree_digest(out1)
        run(*common, "--out", out1, "--preset", "hdmapnet", "--vectors", "--format", "png,shards")
        assert tree_digest(out1) == before
        # bevfusion-map in the lidar frame, shards only.
        out5 = tmp / "bf"
        run(*common, "--out", out5, "--preset", "bevfusion-map", "--vectors", "--format", "shards")
        check_bevfusion(data, out5, maps)
        check_where(data, tmp, common)
        check_fixture(tmp)
        # Refused: vectors on a camera view, points without vectors, a width with no line layer,
        # outlines under the reference protocol.
        for extra in (["--vectors"], ["--preset", "hdmapnet", "--vector-points", "5"],
                      ["--preset", "pon", "--line-width", "0.5"], ["--preset", "hdmapnet", "--vectors",
                                                                   "--vector-points", "1"],
                      ["--preset", "hdmapnet", "--view", "camera", "--compat", "roddick"]):
            proc = run(*common, "--out", tmp / "bad", *extra, check=False)
            assert proc.returncode == 1, (extra, proc.returncode, proc.stderr)
            assert not (tmp / "bad").exists() or not any((tmp / "bad").glob("*.png")), extra
    print("ok")


if __name__ == "__main__":
    main()
