"""`--compat bevfusion` (the bevfusion-map preset) against BEVFusion's map targets.

1. The reference: when ../shared/fixtures/bevfusion-reference is present, every
   cell of every sample equals the target BEVFusion's own LoadBEVSegmentation
   computed for it (fixtures' expected/*.png, made with the real devkit).
2. An independent implementation of the protocol in views-and-layers.md,
   written here with shapely 1.8 (over GEOS) and OpenCV as the devkit uses
   them, agrees bit for bit on hand-made maps built for the protocol's edge
   cases around each sample of a synthetic dataroot:
   - vertices at exact .5 canvas coordinates (rounding ties: half to even),
     reached by an exact 90-degree LiDAR mount and axis-aligned ego poses;
   - a drivable_area polygon whose hole a later polygon of the same record
     refills (fillPoly of holes with 0, per polygon, in record order);
   - an invalid (self-touching) polygon: kept for drivable_area, dropped for
     walkway;
   - a divider that leaves and re-enters the patch (a MultiLineString clip),
     a line of one node (skipped), lines far outside;
   - polygons crossing the patch edge, and samples with generic headings.
   It is also run on the reference dataroot, where it must equal the
   expected targets too (so the oracle itself is checked).
3. The protocol's guards: other views, boxes in the layer set, --fov cameras
   are refused as usage errors (exit 1) and nothing written.
Exit 77 without shapely or OpenCV."""
import json
import math
import os
import pathlib
import shutil
import sys
import tempfile

import io

import jsonschema
import numpy as np
from PIL import Image

try:
    import cv2
    from shapely import affinity
    from shapely.geometry import LineString, MultiPolygon, Polygon, box
except ImportError:
    print("skipped: python3-shapely / python3-opencv are not installed (scripts/install-deps.sh)")
    sys.exit(77)

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
from e2e_common import members_by_key, run  # noqa: E402

FIXTURES = pathlib.Path(os.environ.get("BEV_FIXTURES_DIR", ROOT.parent / "shared" / "fixtures"))
REFERENCE = FIXTURES / "bevfusion-reference"
CLASSES = {"drivable_area": ["drivable_area"], "ped_crossing": ["ped_crossing"],
           "walkway": ["walkway"], "stop_line": ["stop_line"],
           "carpark_area": ["carpark_area"], "divider": ["road_divider", "lane_divider"]}
POLYGON_LAYERS = ["drivable_area", "ped_crossing", "walkway", "stop_line", "carpark_area"]
LINE_LAYERS = ["road_divider", "lane_divider"]


# ---------------------------------------------------------------- the oracle

def rotation_matrix(q):
    """pyquaternion's Quaternion(q).rotation_matrix, which BEVFusion calls:
    normalised only when |q|^2 is 1e-14 or more from 1, then the lower-right
    3x3 of Q @ conj(Q)^T (each entry summed in order, in double)."""
    q = [float(v) for v in q]
    sum_of_squares = q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]
    if not abs(1.0 - sum_of_squares) < 1e-14:
        n = math.sqrt(sum_of_squares)
        q = [v / n for v in q]
    w, x, y, z = q
    qm = [[w, -x, -y, -z], [x, w, -z, y], [y, z, w, -x], [z, -y, x, w]]
    qb = [[w, -x, -y, -z], [x, w, z, -y], [y, -z, w, x], [z, y, -x, w]]
    r = np.zeros((3, 3))
    for i in range(1, 4):
        for j in range(1, 4):
            total = 0.0
            for k in range(4):
                total += qm[i][k] * qb[j][k]
            r[i - 1, j - 1] = total
    return r


def pose32(record):
    m = np.eye(4, dtype=np.float32)
    m[:3, :3] = rotation_matrix(record["rotation"])
    m[:3, 3] = record["translation"]
    return m


def patch_of(ego_pose, lidar_calibration):
    """Step 1: float32 lidar2global; the heading in double from its entries."""
    lidar2global = pose32(ego_pose) @ pose32(lidar_calibration)
    px, py = lidar2global[0, 3], lidar2global[1, 3]
    v = np.dot(lidar2global[:3, :3], np.array([1, 0, 0]))  # float32 x int64 -> float64
    yaw = np.arctan2(v[1], v[0])
    return px, py, yaw / np.pi * 180


class Map:
    def __init__(self, path):
        m = json.loads(pathlib.Path(path).read_text())
        nodes = {n["token"]: (n["x"], n["y"]) for n in m["node"]}
        polygons = {p["token"]: p for p in m["polygon"]}
        lines = {ln["token"]: ln for ln in m["line"]}

        def polygon(token):
            rec = polygons[token]
            holes = [[nodes[t] for t in h["node_tokens"]] for h in rec["holes"]]
            return Polygon([nodes[t] for t in rec["exterior_node_tokens"]], [h for h in holes if h])

        self.polygons = {}
        for layer in POLYGON_LAYERS:
            if layer == "drivable_area":  # every polygon of every record, valid or not
                self.polygons[layer] = [polygon(t) for r in m.get(layer, []) for t in r["polygon_tokens"]]
            else:  # only valid polygons
                self.polygons[layer] = [p for p in (polygon(r["polygon_token"]) for r in m.get(layer, []))
                                        if p.is_valid]
        self.lines = {}
        for layer in LINE_LAYERS:
            out = []
            for r in m.get(layer, []):
                pts = [nodes[t] for t in lines[r["line_token"]]["node_tokens"]]
                if len(pts) >= 2:
                    out.append(LineString(pts))
            self.lines[layer] = out


def to_canvas(geom, px, py, angle):
    """Step 4 after the first intersection: rotate back about the centre, move
    it to the origin, clip to the local box, shift by 50 and scale by 2."""
    g = affinity.rotate(geom, -angle, origin=(px, py), use_radians=False)
    g = affinity.affine_transform(g, [1.0, 0.0, 0.0, 1.0, -px, -py])
    if g.geom_type == "Polygon":
        g = MultiPolygon([g])
    g = g.intersection(box(-50.0, -50.0, 50.0, 50.0))
    if g.is_empty:
        return None
    g = affinity.affine_transform(g, [1.0, 0.0, 0.0, 1.0, 50.0, 50.0])
    return affinity.scale(g, xfact=2.0, yfact=2.0, origin=(0, 0))


def parts(geom, kind):
    if geom.geom_type == kind:
        return [geom]
    if hasattr(geom, "geoms"):
        return [p for g in geom.geoms for p in parts(g, kind)]
    return []


def oracle_masks(the_map, px, py, angle):
    """class name -> uint8 [200, 200] mask, rows = canvas v, columns = u."""
    patch = affinity.rotate(box(px - 50.0, py - 50.0, px + 50.0, py + 50.0), angle,
                            origin=(px, py), use_radians=False)
    layer_masks = {}
    for layer, polys in the_map.polygons.items():
        mask = np.zeros((200, 200), np.uint8)
        for p in polys:
            try:
                clipped = p.intersection(patch)
            except Exception:  # GEOS refuses some invalid polygons: the devkit raises; no target
                continue
            if clipped.is_empty:
                continue
            g = to_canvas(clipped, px, py, angle)
            if g is None:
                continue
            polygons = parts(g, "Polygon")
            if not polygons:
                continue
            cv2.fillPoly(mask, [np.array(q.exterior.coords).round().astype(np.int32) for q in polygons], 1)
            holes = [np.array(h.coords).round().astype(np.int32) for q in polygons for h in q.interiors]
            if holes:
                cv2.fillPoly(mask, holes, 0)
        layer_masks[layer] = mask
    for layer, lines in the_map.lines.items():
        mask = np.zeros((200, 200), np.uint8)
        for line in lines:
            clipped = line.intersection(patch)
            if clipped.is_empty:
                continue
            g = to_canvas(clipped, px, py, angle)
            if g is None:
                continue
            for part in parts(g, "LineString") + parts(g, "Point"):
                coords = np.asarray(list(part.coords), np.int32).reshape((-1, 2))
                cv2.polylines(mask, [coords], False, 1, 2)
        layer_masks[layer] = mask
    return {name: np.any([layer_masks[layer] for layer in layers], axis=0)
            for name, layers in CLASSES.items()}


def oracle_labels(dataroot, version):
    """sample token -> uint16 [200, 200]: bit k of [i, j] = class k at (u = i, v = j)."""
    table = lambda name: json.loads((pathlib.Path(dataroot) / version / f"{name}.json").read_text())  # noqa: E731
    by_token = lambda rows: {r["token"]: r for r in rows}  # noqa: E731
    ego_poses, calibrated = by_token(table("ego_pose")), by_token(table("calibrated_sensor"))
    sensors = by_token(table("sensor"))
    scenes, logs = by_token(table("scene")), by_token(table("log"))
    samples = by_token(table("sample"))
    maps = {}
    out = {}
    for sd in table("sample_data"):
        cal = calibrated[sd["calibrated_sensor_token"]]
        if not sd["is_key_frame"] or sensors[cal["sensor_token"]]["channel"] != "LIDAR_TOP":
            continue
        location = logs[scenes[samples[sd["sample_token"]]["scene_token"]]["log_token"]]["location"]
        if location not in maps:
            maps[location] = Map(pathlib.Path(dataroot) / "maps" / "expansion" / f"{location}.json")
        px, py, angle = patch_of(ego_poses[sd["ego_pose_token"]], cal)
        masks = oracle_masks(maps[location], px, py, angle)
        label = np.zeros((200, 200), np.uint16)
        for k, name in enumerate(CLASSES):
            label |= (masks[name].T.astype(np.uint16) << k)  # the transpose: [u, v]
        out[sd["sample_token"]] = label
    return out


# ------------------------------------------------------------ the edge cases

class MapWriter:
    """A map expansion 1.3 file built record by record."""

    def __init__(self):
        self.m = {"version": "1.3", "node": [], "line": [], "polygon": []}
        for layer in POLYGON_LAYERS + LINE_LAYERS:
            self.m[layer] = []
        self.n = 0

    def token(self, kind):
        self.n += 1
        return f"{kind}-{self.n:06d}"

    def nodes(self, points):
        tokens = []
        for x, y in points:
            t = self.token("node")
            self.m["node"].append({"token": t, "x": float(x), "y": float(y)})
            tokens.append(t)
        return tokens

    def polygon(self, exterior, holes=()):
        t = self.token("polygon")
        self.m["polygon"].append({"token": t, "exterior_node_tokens": self.nodes(exterior),
                                  "holes": [{"node_tokens": self.nodes(h)} for h in holes]})
        return t

    def add_polygons(self, layer, polygons):
        tokens = [self.polygon(*p) for p in polygons]
        if layer == "drivable_area":
            self.m[layer].append({"token": self.token(layer), "polygon_tokens": tokens})
        else:
            for t in tokens:
                self.m[layer].append({"token": self.token(layer), "polygon_token": t})

    def add_line(self, layer, points):
        t = self.token("line")
        self.m["line"].append({"token": t, "node_tokens": self.nodes(points)})
        self.m[layer].append({"token": self.token(layer), "line_token": t})


def square(cx, cy, h):
    return [(cx - h, cy - h), (cx + h, cy - h), (cx + h, cy + h), (cx - h, cy + h)]


def add_edge_cases(w, cx, cy):
    """Map elements around (cx, cy), every coordinate an odd multiple of 0.25 m
    from it where a tie is wanted (canvas coordinate k + 0.5)."""
    q = 0.25
    # A square with a hole, then (same record, later) a square inside the hole.
    w.add_polygons("drivable_area", [(square(cx, cy, 20 + q), [square(cx, cy, 10 + q)]),
                                     (square(cx + 1, cy - 1, 5 + q),)])
    # Crossing the patch edge (clipped), vertices at ties.
    w.add_polygons("drivable_area", [([(cx + 30 + q, cy - 60), (cx + 70, cy - 60), (cx + 70, cy + 60),
                                       (cx + 30 + q, cy + 60)],)])
    # Invalid (the ring touches itself): drawn for drivable_area, dropped for walkway.
    bowtie = [(cx - 40 + q, cy + 20 + q), (cx - 20 + q, cy + 20 + q), (cx - 30 + q, cy + 30 + q),
              (cx - 20 + q, cy + 40 + q), (cx - 40 + q, cy + 40 + q), (cx - 30 + q, cy + 30 + q)]
    w.add_polygons("drivable_area", [(bowtie,)])
    w.add_polygons("walkway", [(bowtie,), ([(cx - 45 + q, cy - 48 + q), (cx + 45 + q, cy - 48 + q),
                                           (cx + 45 + q, cy - 44 + q), (cx - 45 + q, cy - 44 + q)],)])
    w.add_polygons("ped_crossing", [([(cx + 12 + q, cy + 12 + q), (cx + 18 + q, cy + 12 + q),
                                      (cx + 15 + q, cy + 19 + q)],)])
    w.add_polygons("stop_line", [(square(cx - 12, cy - 12, 1 + q),)])
    w.add_polygons("carpark_area", [([(cx - 49 + q, cy - 20), (cx - 55, cy - 10), (cx - 49 + q, cy)],),
                                    (square(cx + 40 + q, cy + 40 + q, 15),)])
    # Leaves the patch and comes back: two parts.
    w.add_line("road_divider", [(cx - 30 + q, cy + 45 + q), (cx - 30 + q, cy + 70), (cx + 30 + q, cy + 70),
                                (cx + 30 + q, cy + 45 + q), (cx + 10, cy + 5)])
    w.add_line("road_divider", [(cx - 49.9, cy - 49.9), (cx + 49.9, cy + 49.9)])
    w.add_line("lane_divider", [(cx + 3.3, cy + 7.7), (cx + 3.3, cy - 33.3), (cx + 33.7, cy - 33.3)])
    w.add_line("lane_divider", [(cx, cy)])  # one node: skipped
    w.add_line("lane_divider", [(cx + 500, cy + 500), (cx + 600, cy + 500)])  # far outside


def edge_case_dataroot(tmp):
    data = tmp / "data"
    run("synth", "nuscenes", data, "--scenes", 1, "--samples", 4, "--seed", 11)
    version = "v1.0-mini"
    tdir = data / version
    load = lambda name: json.loads((tdir / f"{name}.json").read_text())  # noqa: E731
    save = lambda name, rows: (tdir / f"{name}.json").write_text(json.dumps(rows))  # noqa: E731
    sensors = {s["token"]: s["channel"] for s in load("sensor")}
    calibrated = load("calibrated_sensor")
    # An exact 90-degree LiDAR mount (cos snaps to 0 in the devkit's rotate)
    # with a translation float32 holds exactly.
    for c in calibrated:
        if sensors[c["sensor_token"]] == "LIDAR_TOP":
            c["rotation"] = [math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5)]
            c["translation"] = [0.5, 0.0, 1.75]
    save("calibrated_sensor", calibrated)
    lidar_cal = {c["token"] for c in calibrated if sensors[c["sensor_token"]] == "LIDAR_TOP"}
    keyframes = [sd for sd in load("sample_data") if sd["is_key_frame"] and sd["calibrated_sensor_token"] in lidar_cal]
    keyframes.sort(key=lambda sd: sd["timestamp"])
    poses = load("ego_pose")
    by_token = {p["token"]: p for p in poses}
    # The first two keyframes: axis-aligned ego poses at whole metres; the
    # others generic headings (the synthetic roads run along the axes).
    for n, sd in enumerate(keyframes):
        p = by_token[sd["ego_pose_token"]]
        if n < 2:
            p["rotation"] = [1.0, 0.0, 0.0, 0.0]
            p["translation"] = [600.0 + 300 * n, 1200.0, 0.0]
        else:
            yaw = math.radians(37.0 if n == 2 else -121.0)
            p["rotation"] = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
    save("ego_pose", poses)
    w = MapWriter()
    for sd in keyframes:
        p = by_token[sd["ego_pose_token"]]
        # Centred on the LiDAR: ego translation plus the mount's 0.5 m along ego x.
        r = rotation_matrix(p["rotation"])
        cx, cy = np.asarray(p["translation"][:2]) + 0.5 * r[:2, 0]
        add_edge_cases(w, float(cx), float(cy))
    location = json.loads((tdir / "log.json").read_text())[0]["location"]
    for f in (data / "maps" / "expansion").glob("*.json"):
        f.unlink()
    (data / "maps" / "expansion" / f"{location}.json").write_text(json.dumps(w.m))
    return data, version


# --------------------------------------------------------------------- tests

def generate(dataroot, version, out, *extra, check=True):
    return run("generate", "nuscenes", "--dataroot", dataroot, "--version", version, "--out", out,
               "--preset", "bevfusion-map", "--compat", "bevfusion", "--quiet", *extra, check=check)


def read_label(path):
    return np.array(Image.open(path)).astype(np.uint16)


def compare(name, expected, out):
    assert expected, f"{name}: no samples"
    for token, want in expected.items():
        got = read_label(out / f"{token}.png")
        assert got.shape == want.shape, (name, token, got.shape)
        assert not (got >> 6).any(), f"{name} {token}: INVALID or stray bits set"
        for k, cls in enumerate(CLASSES):
            a, b = (want >> k) & 1, (got >> k) & 1
            diff = int((a != b).sum())
            assert diff == 0, f"{name} {token} {cls}: {diff} cells differ ({int(a.sum())} expected set)"


def test_reference(tmp):
    if not REFERENCE.is_dir():
        print("skipped: the bevfusion-reference fixture is absent")
        return
    out = tmp / "ref"
    generate(REFERENCE / "dataroot", "v1.0-trainval", out)
    labels = json.loads((out / "labels.json").read_text())
    assert labels["semantics"] == "bevfusion", labels["semantics"]
    expected = {p.stem: read_label(p) for p in sorted((REFERENCE / "expected").glob("*.png"))}
    assert len(expected) == 4
    totals = [int(sum(((e >> k) & 1).sum() for e in expected.values())) for k in range(6)]
    # The fixture README's per-class counts: the expected files are what they claim.
    assert totals == [85029, 1874, 21235, 406, 35052, 9733], totals
    compare("reference", expected, out)
    # The oracle itself reproduces BEVFusion's output.
    oracle = oracle_labels(REFERENCE / "dataroot", "v1.0-trainval")
    for token, want in expected.items():
        assert np.array_equal(oracle[token], want), f"the oracle differs from BEVFusion on {token}"


def test_edge_cases(tmp):
    data, version = edge_case_dataroot(tmp)
    out = tmp / "edge"
    generate(data, version, out)
    expected = oracle_labels(data, version)
    assert len(expected) == 4
    # The cases are really there: ties, the refilled hole, the invalid polygon, two divider parts.
    first = next(iter(expected.values()))
    for k in range(6):
        assert ((first >> k) & 1).any(), f"class {k} empty in the first edge-case sample"
    compare("edge cases", expected, out)
    # Deterministic at any thread count; shards hold the same labels, and
    # their sample JSON (semantics "bevfusion") satisfies the schema.
    out1 = tmp / "edge-j1"
    generate(data, version, out1, "--jobs", 1, "--format", "png,shards")
    for token in expected:
        assert (out / f"{token}.png").read_bytes() == (out1 / f"{token}.png").read_bytes()
    members, keys, manifest = members_by_key(out1)
    assert sorted(keys) == sorted(expected), keys
    schema = json.loads((ROOT / "schemas/sample-metadata-v2.schema.json").read_text())
    for key in keys:
        label = np.array(Image.open(io.BytesIO(members[key]["labels.png"]))).astype(np.uint16)
        assert np.array_equal(label, expected[key]), key
        meta = json.loads(members[key]["json"])
        jsonschema.validate(meta, schema)
        assert meta["semantics"] == "bevfusion", meta["semantics"]


def test_refusals(tmp):
    data, version = tmp / "data", "v1.0-mini"
    if not data.exists():
        run("synth", "nuscenes", data, "--scenes", 1, "--samples", 1, "--seed", 3)
    classes = tmp / "boxes.json"
    classes.write_text(json.dumps({"format": "bevforge-layer-set-v1", "name": "with-boxes", "dataset": "nuscenes",
                                   "layers": [{"name": "drivable_area", "map_polygons": ["drivable_area"]},
                                              {"name": "car", "boxes": ["vehicle.car"]}]}))
    cases = [("--view", "ego"), ("--fov", "cameras"), ("--extent", "-50,50,-40,40"), ("--classes", classes)]
    for n, extra in enumerate(cases):
        out = tmp / f"refused{n}"
        proc = generate(data, version, out, *extra, check=False)
        assert proc.returncode == 1, (extra, proc.returncode, proc.stderr)
        assert "bevfusion" in proc.stderr, (extra, proc.stderr)
        assert not out.exists() or not any(out.iterdir()), (extra, list(out.iterdir()))
    proc = run("generate", "nuscenes", "--dataroot", data, "--version", version, "--out", tmp / "refused-cam",
               "--compat", "bevfusion", check=False)
    assert proc.returncode == 1 and "--view lidar" in proc.stderr, proc.stderr


def main():
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="bevfusion-compat-"))
    try:
        test_reference(tmp)
        test_edge_cases(tmp)
        test_refusals(tmp)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print("ok")


if __name__ == "__main__":
    main()
