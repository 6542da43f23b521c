"""`bevforge synth nuscenes` places objects like a city at nuScenes density, checked here on
the written tables and map expansion alone (shapely, not the generator's geometry): the
category mix is near nuScenes' shares (of its 1.17 M annotations: car 42 %, pedestrian 18 %,
barrier 13 %, traffic cone 8.5 %, truck 7.7 %; unmapped categories a few percent), a sample
holds at least as many annotations as real nuScenes' ~47, a location at least its ~490 map
polygons; no two boxes overlap; parked cars stand along the kerb heading along it; moving
vehicles drive inside a lane, heading along it and moving where they head; pedestrians stand
on walkways or crossings; traffic cones stand in work zones beside barriers or at a kerb."""
import collections
import warnings
import json
import math
import pathlib
import shutil
import sys
import tempfile

from shapely.geometry import LineString, Point, Polygon
from shapely.ops import unary_union
from shapely.strtree import STRtree

from e2e_common import run

VERSION = "v1.0-mini"
# nuScenes v1.0-trainval shares (detection classes), and the tolerance asked of the synth.
SHARES = {"car": 0.419, "pedestrian": 0.179, "barrier": 0.128, "traffic_cone": 0.085, "truck": 0.077}
RELATIVE_TOLERANCE = 0.35
DETECTION = {
    "movable_object.barrier": "barrier", "vehicle.bicycle": "bicycle", "vehicle.bus.bendy": "bus",
    "vehicle.bus.rigid": "bus", "vehicle.car": "car", "vehicle.construction": "construction_vehicle",
    "vehicle.motorcycle": "motorcycle", "human.pedestrian.adult": "pedestrian",
    "human.pedestrian.child": "pedestrian", "human.pedestrian.construction_worker": "pedestrian",
    "human.pedestrian.police_officer": "pedestrian", "movable_object.trafficcone": "traffic_cone",
    "vehicle.trailer": "trailer", "vehicle.truck": "truck"}


def table(root, name):
    return json.loads((root / VERSION / f"{name}.json").read_text())


def yaw_of(q):
    w, x, y, z = q
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def footprint(ann):
    (cx, cy, _), (width, length, _) = ann["translation"], ann["size"]
    yaw = yaw_of(ann["rotation"])
    c, s = math.cos(yaw), math.sin(yaw)
    return Polygon([(cx + c * dx - s * dy, cy + s * dx + c * dy)
                    for dx, dy in ((length / 2, width / 2), (-length / 2, width / 2),
                                   (-length / 2, -width / 2), (length / 2, -width / 2))])


def parallel(a, b, cos_min):
    return abs(math.cos(a - b)) >= cos_min


def load_layers(path):
    m = json.loads(path.read_text())
    nodes = {n["token"]: (n["x"], n["y"]) for n in m["node"]}
    polys = {p["token"]: Polygon([nodes[t] for t in p["exterior_node_tokens"]],
                                 [[nodes[t] for t in h["node_tokens"]] for h in p["holes"]])
             for p in m["polygon"]}
    layer = {}
    for name in ("ped_crossing", "walkway", "carpark_area", "lane"):
        layer[name] = [polys[r["polygon_token"]] for r in m[name] if polys[r["polygon_token"]].is_valid]
    layer["drivable_area"] = [polys[t] for r in m["drivable_area"] for t in r["polygon_tokens"]
                              if polys[t].is_valid]
    return len(m["polygon"]), layer


def lane_heading(lane):
    """The direction of a lane's longest side of its minimum rotated rectangle."""
    box = list(lane.minimum_rotated_rectangle.exterior.coords)
    sides = [(box[i], box[i + 1]) for i in range(4)]
    (x0, y0), (x1, y1) = max(sides, key=lambda s: math.dist(*s))
    return math.atan2(y1 - y0, x1 - x0)


def main():
    warnings.filterwarnings("ignore", message="STRtree will be changed")
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="bevforge-synth-objects-"))
    try:
        data = tmp / "data"
        run("synth", "nuscenes", data, "--scenes", 24, "--samples", 40, "--seed", 11, "--metadata-only")
        samples = table(data, "sample")
        anns = table(data, "sample_annotation")
        instances = {i["token"]: i for i in table(data, "instance")}
        categories = {c["token"]: c["name"] for c in table(data, "category")}
        scene_of_sample = {s["token"]: s["scene_token"] for s in samples}
        log_of_scene = {s["token"]: s["log_token"] for s in table(data, "scene")}
        location_of_log = {l["token"]: l["location"] for l in table(data, "log")}
        category = {a["token"]: categories[instances[a["instance_token"]]["category_token"]] for a in anns}

        per_sample = len(anns) / len(samples)
        assert per_sample >= 47, per_sample
        shares = collections.Counter(DETECTION.get(category[a["token"]], "unmapped") for a in anns)
        total = sum(shares.values())
        for name, share in SHARES.items():
            got = shares[name] / total
            assert abs(got - share) <= RELATIVE_TOLERANCE * share, (name, got, share)
        assert 0.02 <= shares["unmapped"] / total <= 0.09, shares["unmapped"] / total
        for name in ("bus", "trailer", "construction_vehicle", "motorcycle", "bicycle"):
            assert 0.002 <= shares[name] / total <= 0.04, (name, shares[name] / total)
        print(f"{per_sample:.1f} annotations per sample; shares " +
              ", ".join(f"{k} {v / total:.3f}" for k, v in shares.most_common()))

        layers = {}
        for location in ("boston-seaport", "singapore-onenorth"):
            count, layers[location] = load_layers(data / "maps" / "expansion" / f"{location}.json")
            assert count >= 490, (location, count)
            print(f"{location}: {count} map polygons")

        # Movement per instance: first to last annotation.
        track = collections.defaultdict(list)
        for a in anns:
            track[a["instance_token"]].append(a)
        moving = {}
        for token, items in track.items():
            items.sort(key=lambda a: a["sample_token"])
            xs = [a["translation"][:2] for a in items]
            moving[token] = max(math.dist(xs[0], x) for x in xs) > 0.5
        first_ts = {s["token"]: s["timestamp"] for s in samples}
        # The ego at each sample (a keyframe's ego pose): annotated objects lie within 60 m of it,
        # so a cone within 45 m has the barriers 12 m around it annotated too.
        poses = {p["token"]: p["translation"][:2] for p in table(data, "ego_pose")}
        ego_at = {}
        for sd in table(data, "sample_data"):
            if sd["is_key_frame"] and sd["sample_token"] not in ego_at:
                ego_at[sd["sample_token"]] = Point(poses[sd["ego_pose_token"]])

        by_sample = collections.defaultdict(list)
        for a in anns:
            by_sample[a["sample_token"]].append(a)
        checked = collections.Counter()
        for sample_token, items in by_sample.items():
            location = location_of_log[log_of_scene[scene_of_sample[sample_token]]]
            world = layers[location]
            # No two footprints overlap.
            shapes = [footprint(a) for a in items]
            index_of = {id(shape): i for i, shape in enumerate(shapes)}
            tree = STRtree(shapes)
            for i, shape in enumerate(shapes):
                for hit in tree.query(shape):  # shapely 1.8: geometries whose envelopes meet
                    j = index_of[id(hit)]
                    if j > i:
                        assert shape.intersection(shapes[j]).area < 1e-6, (sample_token, i, j)
            checked["pairs"] += len(shapes) * (len(shapes) - 1) // 2
        print(f"no overlap among {checked['pairs']} box pairs")

        # Per-object checks at each object's first annotation.
        kerbs, walk_or_cross, lanes, carparks, crossings = {}, {}, {}, {}, {}
        for location, world in layers.items():
            drivable = unary_union(world["drivable_area"])
            kerbs[location] = drivable.boundary
            walk_or_cross[location] = unary_union(world["walkway"] + world["ped_crossing"]).buffer(1e-6)
            lanes[location] = world["lane"]
            carparks[location] = unary_union(world["carpark_area"]).buffer(1e-6)
            crossings[location] = unary_union(world["ped_crossing"]).buffer(1e-6)
        parked = parked_at_kerb = movers = pedestrians = cones = cones_by_barriers = 0
        barriers_by_scene = collections.defaultdict(list)
        for a in anns:
            if category[a["token"]] == "movable_object.barrier":
                barriers_by_scene[scene_of_sample[a["sample_token"]]].append(Point(a["translation"][:2]))
        for token, items in track.items():
            items.sort(key=lambda a: first_ts[a["sample_token"]])
            a = items[0]
            location = location_of_log[log_of_scene[scene_of_sample[a["sample_token"]]]]
            name = category[a["token"]]
            centre = Point(a["translation"][:2])
            yaw = yaw_of(a["rotation"])
            if name == "vehicle.car" and not moving[token] and not carparks[location].contains(centre):
                parked += 1
                kerb = kerbs[location]
                if kerb.distance(centre) <= 1.6:
                    parked_at_kerb += 1
                    # Along the kerb: the kerb's direction at the nearest point.
                    ring = min(getattr(kerb, "geoms", [kerb]), key=lambda g: g.distance(centre))
                    s = ring.project(centre)
                    p0, p1 = ring.interpolate(max(0.0, s - 1.0)), ring.interpolate(min(ring.length, s + 1.0))
                    assert parallel(yaw, math.atan2(p1.y - p0.y, p1.x - p0.x), 0.99), (token, yaw, a["translation"], (p0.x, p0.y), (p1.x, p1.y), kerb.distance(centre))
            if name == "vehicle.bicycle" and moving[token] and crossings[location].contains(centre):
                continue  # a cyclist going over a crossing, with the pedestrians
            if name.startswith("vehicle.") and moving[token]:
                movers += 1
                last = items[-1]
                dx = last["translation"][0] - a["translation"][0]
                dy = last["translation"][1] - a["translation"][1]
                assert math.cos(math.atan2(dy, dx) - yaw) > 0.999, (token, "moves where it heads")
                lane = next((l for l in lanes[location] if l.contains(centre)), None)
                assert lane is not None, (token, name, a["translation"], "moving vehicle outside every lane")
                assert parallel(yaw, lane_heading(lane), 0.999), (token, "heading along its lane")
            if name in ("human.pedestrian.adult", "human.pedestrian.child",
                        "human.pedestrian.police_officer"):
                pedestrians += 1
                assert walk_or_cross[location].contains(footprint(a)), (token, "pedestrian off walkways")
            if name == "movable_object.trafficcone" and centre.distance(ego_at[a["sample_token"]]) <= 45.0:
                # In a work zone beside its barriers, or keeping a kerb space free.
                cones += 1
                near = min(centre.distance(b) for b in barriers_by_scene[scene_of_sample[a["sample_token"]]])
                at_kerb = kerbs[location].distance(centre) <= 1.5
                cones_by_barriers += near <= 12.0
                assert near <= 12.0 or at_kerb, (token, "cone neither by a barrier nor at a kerb", near)
        assert parked >= 50 and parked_at_kerb >= 0.6 * parked, (parked, parked_at_kerb)
        assert movers >= 10 and pedestrians >= 50 and cones >= 10, (movers, pedestrians, cones)
        assert cones_by_barriers >= 0.5 * cones, (cones_by_barriers, cones)
        print(f"{parked_at_kerb} of {parked} parked cars at a kerb, along it; {movers} moving vehicles "
              f"in lanes; {pedestrians} pedestrians on walkways or crossings; {cones_by_barriers} of {cones} "
              "cones by barriers, the rest at kerbs")
        return 0
    finally:
        shutil.rmtree(tmp)


if __name__ == "__main__":
    sys.exit(main())
