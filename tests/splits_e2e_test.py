"""`bevforge splits check|make` on a synthetic nuScenes table set written here.

Every scene drives the straight road y = 0 (x forward) with one forward camera
CAM_FRONT mounted 1 m ahead of the ego origin. Its BEV grid (camera x in
[-25, 25], z in [1, 50]) then lies on the ground as the rectangle
x in [cam_x + 1, cam_x + 50] (or [cam_x - 50, cam_x - 1] driving towards -x),
y in [-25, 25]: a scene's footprint is 50 m wide and its x extent is a union of
intervals, so every expected area below is interval arithmetic, not bevforge's.
"""
import hashlib
import json
import os
import pathlib
import subprocess
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parents[1]
BINARY = os.environ.get("BEV_BINARY", str(ROOT / "build" / "tools" / "bevforge"))
VERSION = "v1.0-mini"
CAMERA_AHEAD_M = 1.0
WIDTH_M = 50.0

# name -> (location, ego x per keyframe, heading +1/-1, categories per keyframe, description).
# Names are real mini scenes so the shipped official-mini lists apply.
SCENES = {
    "scene-0061": ("boston-seaport", [0, 10, 20], +1, ["vehicle.car", "vehicle.car"], "Rain, straight road"),
    "scene-0103": ("boston-seaport", [40, 50, 60], +1, ["vehicle.car", "human.pedestrian.adult"], "Follow van"),
    # Opposite direction on the same road: overlaps scene-0103, not scene-0061.
    "scene-0553": ("boston-seaport", [150, 140, 130], -1, ["human.pedestrian.adult"] * 3, "Night, rain"),
    "scene-0655": ("boston-seaport", [10000, 10010], +1, ["vehicle.car", "animal"], "night, parked cars"),
    "scene-0757": ("boston-seaport", [20000, 20010], +1, ["vehicle.bus.rigid"], "Drain works"),
    # Same coordinates as scene-0061 but another map frame: never overlaps it.
    "scene-0916": ("singapore-onenorth", [0, 10, 20], +1, ["vehicle.car"], "Rain"),
    "scene-0796": ("singapore-onenorth", [5000, 5010], +1, ["human.pedestrian.adult", "vehicle.car"], "Day"),
    "scene-1077": ("singapore-onenorth", [9000], +1, [], "Night"),
}
CLASS_OF = {"vehicle.car": "car", "human.pedestrian.adult": "pedestrian", "vehicle.bus.rigid": "bus"}
CONDITIONS = {  # by hand from the descriptions: whole words only ("Drain" is not rain)
    "scene-0061": {"rain"}, "scene-0553": {"rain", "night"}, "scene-0655": {"night"},
    "scene-0916": {"rain"}, "scene-1077": {"night"},
}


def token(*parts):
    return hashlib.md5("/".join(map(str, parts)).encode()).hexdigest()


def write_tables(root):
    d = root / VERSION
    d.mkdir(parents=True)
    cam_sensor, cam_cs = token("sensor", "cam"), token("cs", "cam")
    tables = {
        "attribute": [{"token": token("attr"), "name": "vehicle.parked", "description": ""}],
        "visibility": [{"token": str(i), "level": "", "description": ""} for i in range(1, 5)],
        "category": [{"token": token("cat", c), "name": c, "description": ""}
                     for c in ["vehicle.car", "human.pedestrian.adult", "vehicle.bus.rigid", "animal"]],
        "sensor": [{"token": cam_sensor, "channel": "CAM_FRONT", "modality": "camera"}],
        # camera -> ego: camera z forward = ego x, camera x right = ego -y, camera y down = ego -z.
        "calibrated_sensor": [{"token": cam_cs, "sensor_token": cam_sensor,
                               "translation": [CAMERA_AHEAD_M, 0.0, 1.5],
                               "rotation": [0.5, -0.5, 0.5, -0.5],
                               "camera_intrinsic": [[1000, 0, 800], [0, 1000, 450], [0, 0, 1]]}],
        "log": [], "map": [], "scene": [], "sample": [], "sample_data": [], "ego_pose": [],
        "instance": [], "sample_annotation": [],
    }
    for location in sorted({v[0] for v in SCENES.values()}):
        tables["log"].append({"token": token("log", location), "logfile": "log-" + location,
                              "vehicle": "n000", "date_captured": "2018-01-01", "location": location})
    tables["map"].append({"token": token("map"), "category": "semantic_prior", "filename": "",
                          "log_tokens": [l["token"] for l in tables["log"]]})
    timestamp = 1_500_000_000_000_000
    for name, (location, xs, heading, categories, description) in SCENES.items():
        samples = [token("sample", name, k) for k in range(len(xs))]
        tables["scene"].append({"token": token("scene", name), "log_token": token("log", location),
                                "nbr_samples": len(xs), "first_sample_token": samples[0],
                                "last_sample_token": samples[-1], "name": name,
                                "description": description})
        for k, x in enumerate(xs):
            timestamp += 500_000
            tables["sample"].append({"token": samples[k], "timestamp": timestamp,
                                     "prev": samples[k - 1] if k else "",
                                     "next": samples[k + 1] if k + 1 < len(xs) else "",
                                     "scene_token": token("scene", name)})
            # Yaw 0 or 180 degrees about z: [w, x, y, z] = [1, 0, 0, 0] or [0, 0, 0, 1].
            rotation = [1.0, 0.0, 0.0, 0.0] if heading > 0 else [0.0, 0.0, 0.0, 1.0]
            pose = token("pose", name, k)
            tables["ego_pose"].append({"token": pose, "timestamp": timestamp, "rotation": rotation,
                                       "translation": [float(x), 0.0, 0.0]})
            tables["sample_data"].append({
                "token": token("sd", name, k), "sample_token": samples[k], "ego_pose_token": pose,
                "calibrated_sensor_token": cam_cs, "timestamp": timestamp, "fileformat": "jpg",
                "is_key_frame": True, "height": 900, "width": 1600,
                "filename": f"samples/CAM_FRONT/{name}_{k}.jpg", "prev": "", "next": ""})
            for a, category in enumerate(categories):
                ann, inst = token("ann", name, k, a), token("inst", name, k, a)
                tables["instance"].append({"token": inst, "category_token": token("cat", category),
                                           "nbr_annotations": 1, "first_annotation_token": ann,
                                           "last_annotation_token": ann})
                tables["sample_annotation"].append({
                    "token": ann, "sample_token": samples[k], "instance_token": inst,
                    "visibility_token": "4", "attribute_tokens": [],
                    "translation": [x + 10.0 * heading, 2.0, 0.8], "size": [2.0, 4.5, 1.6],
                    "rotation": rotation, "prev": "", "next": "",
                    "num_lidar_pts": 5, "num_radar_pts": 0})
    for table, records in tables.items():
        (d / f"{table}.json").write_text(json.dumps(records))


# ---- the analytic oracle: x intervals of the 50 m wide footprints ----

def intervals(name):
    _, xs, heading, _, _ = SCENES[name]
    out = []
    for x in xs:
        cam = x + heading * CAMERA_AHEAD_M
        a, b = cam + heading * 1.0, cam + heading * 50.0
        out.append((min(a, b), max(a, b)))
    return merge(out)


def merge(ivs):
    out = []
    for a, b in sorted(ivs):
        if out and a <= out[-1][1]:
            out[-1] = (out[-1][0], max(out[-1][1], b))
        else:
            out.append((a, b))
    return out


def length(ivs):
    return sum(b - a for a, b in ivs)


def intersect(p, q):
    return merge([(max(a, c), min(b, d)) for a, b in p for c, d in q if min(b, d) > max(a, c)])


def union_of(names):
    return merge([iv for n in names for iv in intervals(n)])


def expected_overlap(train, val):
    """(val area, overlap area, {val scene: shared}) in m², per location then summed."""
    val_area = overlap = 0.0
    shared = {}
    for location in {SCENES[n][0] for n in train + val}:
        tr = union_of([n for n in train if SCENES[n][0] == location])
        va = union_of([n for n in val if SCENES[n][0] == location])
        val_area += WIDTH_M * length(va)
        overlap += WIDTH_M * length(intersect(tr, va))
        for n in val:
            if SCENES[n][0] == location and length(intersect(intervals(n), tr)) > 0:
                shared[n] = WIDTH_M * length(intersect(intervals(n), tr))
    return val_area, overlap, shared


def run(*args):
    return subprocess.run([BINARY, "splits", *map(str, args)], capture_output=True, text=True)


def check_json(root, tmp, *list_args, extra=()):
    out = tmp / "check.json"
    result = run("check", "--dataset", "nuscenes", "--dataroot", root, "--version", VERSION,
                 *list_args, "--json", out, *extra)
    assert result.returncode == 0, result.stdout + result.stderr
    return json.loads(out.read_text()), result.stdout


def assert_close(actual, expected, what):
    assert abs(actual - expected) < 1e-6 * max(1.0, abs(expected)), f"{what}: {actual} != {expected}"


def test_check_user_lists(root, tmp):
    train = ["scene-0061", "scene-0655", "scene-0916"]
    val = ["scene-0103", "scene-0553", "scene-0757", "scene-0796"]
    (tmp / "train.txt").write_text("\n".join(train) + "\n")
    (tmp / "val.txt").write_text("# val\n" + "\n".join(val) + "\n")
    report, stdout = check_json(root, tmp, "--train", tmp / "train.txt", "--val", tmp / "val.txt")
    val_area, overlap, shared = expected_overlap(train, val)
    assert_close(overlap, 29 * 50, "designed overlap")  # [42, 71] of scene-0061 and scene-0103
    assert_close(report["val_area_m2"], val_area, "val area")
    assert_close(report["overlap_area_m2"], overlap, "overlap")
    assert_close(report["overlap_fraction"], overlap / val_area, "fraction")
    got = {s["name"]: s["shared_area_m2"] for s in report["overlapping_val_scenes"]}
    assert got.keys() == shared.keys() == {"scene-0103"}, got
    assert_close(got["scene-0103"], shared["scene-0103"], "shared")
    assert "scene-0103" in stdout and "overlap m2" in stdout, stdout

    # --fail-on-overlap: exit 3 above the tolerance, 0 with a tolerance above the overlap.
    common = ["check", "--dataset", "nuscenes", "--dataroot", root, "--version", VERSION,
              "--train", tmp / "train.txt", "--val", tmp / "val.txt", "--fail-on-overlap"]
    assert run(*common).returncode == 3
    assert run(*common, "--tolerance-m2", overlap + 1).returncode == 0


def test_check_presets(root, tmp):
    # official on v1.0-mini means official-mini_{train,val}, restricted to the scenes present.
    def listed(name):
        lines = (ROOT / "splits" / "nuscenes" / f"{name}.txt").read_text().split()
        return [n for n in lines if n in SCENES]
    for preset, train_file, val_file in [("official", "official-mini_train", "official-mini_val"),
                                         ("roddick", "roddick-train", "roddick-val")]:
        train, val = listed(train_file), listed(val_file)
        report, stdout = check_json(root, tmp, "--preset", preset)
        assert f"{len(train)} train, {len(val)} val" in stdout, (preset, stdout)
        val_area, overlap, _ = expected_overlap(train, val)
        assert_close(report["val_area_m2"], val_area, preset + " val area")
        assert_close(report["overlap_area_m2"], overlap, preset + " overlap")
    # mini val holds scene-0103, which shares [42,71] with scene-0061 and [79,111] with scene-0553.
    assert_close(expected_overlap(listed("official-mini_train"), listed("official-mini_val"))[1],
                 (29 + 32) * 50, "official-mini overlap by hand")


def test_unknown_name_is_an_error(root, tmp):
    (tmp / "bad-val.txt").write_text("scene-0103\nscene-9999\n")
    (tmp / "train.txt").write_text("scene-0061\n")
    result = run("check", "--dataset", "nuscenes", "--dataroot", root, "--version", VERSION,
                 "--train", tmp / "train.txt", "--val", tmp / "bad-val.txt")
    assert result.returncode == 2, result.stdout + result.stderr
    assert "bad-val.txt" in result.stderr and "line 2" in result.stderr and "scene-9999" in result.stderr, \
        result.stderr


def read_list(path):
    return [l for l in path.read_text().splitlines() if l]


def test_make(root, tmp):
    outs = []
    for attempt in range(2):
        out = tmp / f"made{attempt}"
        result = run("make", "--dataset", "nuscenes", "--dataroot", root, "--version", VERSION,
                     "--name", "nosplit", "--out", out, "--val-fraction", 0.3, "--seed", 7)
        assert result.returncode == 0, result.stdout + result.stderr
        outs.append(out)
    files = ["nosplit-train.txt", "nosplit-val.txt", "nosplit-report.json"]
    for f in files:  # same seed, same bytes
        assert (outs[0] / f).read_bytes() == (outs[1] / f).read_bytes(), f
    out = outs[0]
    train, val = read_list(out / "nosplit-train.txt"), read_list(out / "nosplit-val.txt")
    assert sorted(train + val) == sorted(SCENES) and not set(train) & set(val)
    # The chain 0061-0103-0553 moves as one.
    chain = {"scene-0061", "scene-0103", "scene-0553"}
    assert chain <= set(train) or chain <= set(val), (train, val)
    # Targets 0.3 * 5 = 1.5 (boston) and 0.3 * 3 = 0.9 (singapore): the chain
    # (3 scenes) can never be val; singapore gets exactly one.
    assert chain <= set(train)
    boston_val = [n for n in val if SCENES[n][0] == "boston-seaport"]
    assert 1 <= len(boston_val) <= 2, val
    assert len([n for n in val if SCENES[n][0] == "singapore-onenorth"]) == 1, val

    # Zero overlap by the oracle and by `check` on the lists just written.
    assert expected_overlap(train, val)[1] == 0
    report, _ = check_json(root, tmp, "--train", out / "nosplit-train.txt",
                           "--val", out / "nosplit-val.txt")
    assert report["overlap_area_m2"] == 0 and not report["overlapping_val_scenes"], report

    # The reported balance equals counts made here from the lists.
    made = json.loads((out / "nosplit-report.json").read_text())
    assert made["train"] == sorted(train) and made["val"] == sorted(val)
    assert made["overlap_area_m2"] == 0 and made["seed"] == 7
    assert [sorted(g) for g in made["groups"]] == [sorted(chain)], made["groups"]
    balance = made["balance"]
    rows = {r["name"]: (r["train"], r["val"]) for r in balance["locations"]}
    for location in ("boston-seaport", "singapore-onenorth"):
        expect = (sum(SCENES[n][0] == location for n in train), sum(SCENES[n][0] == location for n in val))
        assert rows[location] == expect, (location, rows)
    classes = {}
    for half, names in ((0, train), (1, val)):
        for n in names:
            for category in SCENES[n][3]:
                if category in CLASS_OF:  # animal is unmapped
                    counts = classes.setdefault(CLASS_OF[category], [0, 0])
                    counts[half] += len(SCENES[n][1])  # the same categories at every keyframe
    got = {r["name"]: [r["train"], r["val"]] for r in balance["classes"]}
    assert got == classes, (got, classes)
    for r in balance["classes"]:
        assert_close(r["val_fraction"], r["val"] / (r["train"] + r["val"]), r["name"])
    conditions = {w: [sum(w in CONDITIONS.get(n, ()) for n in train),
                      sum(w in CONDITIONS.get(n, ()) for n in val)] for w in ("rain", "night")}
    got = {r["name"]: [r["train"], r["val"]] for r in balance["conditions"]}
    assert got == conditions, (got, conditions)


# ---- Argoverse: logs by city, ring_front_center only, every 5th of the 10 Hz sweeps ----

# log id -> (split folder, city, ego x at sweep k is x0 + step * k, number of sweeps)
AV_LOGS = {
    "00000000-0000-0000-0000-00000000000a": ("train1", "PIT", 0.0, 2.0, 11),    # sampled x 0, 10, 20
    "00000000-0000-0000-0000-00000000000b": ("val", "PIT", 40.0, 2.0, 11),      # 40, 50, 60
    "00000000-0000-0000-0000-00000000000c": ("val", "MIA", 0.0, 2.0, 6),        # 0, 10 (other city)
}
AV_STRIDE = 5


def write_argoverse(root):
    se3 = lambda q, t: {"rotation": {"coefficients": q}, "translation": t}
    calibration = {
        "camera_data_": [{"key": "image_raw_ring_front_center", "value": {
            "focal_length_x_px_": 1400.0, "focal_length_y_px_": 1400.0, "focal_center_x_px_": 960.0,
            "focal_center_y_px_": 600.0, "skew_": 0.0, "distortion_coefficients_": [0.0, 0.0, 0.0],
            "vehicle_SE3_camera_": se3([0.5, -0.5, 0.5, -0.5], [CAMERA_AHEAD_M, 0.0, 1.4])}}],
        "vehicle_SE3_up_lidar_": se3([1.0, 0.0, 0.0, 0.0], [1.3, 0.0, 1.6]),
        "vehicle_SE3_down_lidar_": se3([1.0, 0.0, 0.0, 0.0], [1.3, 0.0, 1.5]),
    }
    for log_id, (split, city, x0, step, sweeps) in AV_LOGS.items():
        d = root / split / log_id
        for sub in ("lidar", "poses", "per_sweep_annotations_amodal", "ring_front_center"):
            (d / sub).mkdir(parents=True)
        (d / "vehicle_calibration_info.json").write_text(json.dumps(calibration))
        (d / "city_info.json").write_text(json.dumps({"city_name": city}))
        for k in range(sweeps):
            ts = 315_970_000_000_000_000 + k * 100_000_000
            (d / "lidar" / f"PC_{ts}.ply").write_bytes(b"")  # listed by name only
            (d / "ring_front_center" / f"ring_front_center_{ts + 3_000_000}.jpg").write_bytes(b"")
            (d / "poses" / f"city_SE3_egovehicle_{ts}.json").write_text(json.dumps(
                {"rotation": [1.0, 0.0, 0.0, 0.0], "translation": [x0 + step * k, 0.0, 0.0]}))
            objects = [{"center": {"x": 10.0, "y": 0.0, "z": 0.8},
                        "rotation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
                        "length": 4.5, "width": 2.0, "height": 1.6, "label_class": c,
                        "track_label_uuid": token(log_id, k, c), "timestamp": ts}
                       for c in ("VEHICLE", "PEDESTRIAN", "ANIMAL")[: 1 + k % 3]]
            (d / "per_sweep_annotations_amodal" / f"tracked_object_labels_{ts}.json").write_text(
                json.dumps(objects))


def av_intervals(log_id):
    _, _, x0, step, sweeps = AV_LOGS[log_id]
    return merge([(x0 + step * k + CAMERA_AHEAD_M + 1, x0 + step * k + CAMERA_AHEAD_M + 50)
                  for k in range(0, sweeps, AV_STRIDE)])


def test_argoverse(tmp):
    root = tmp / "argoverse"
    write_argoverse(root)
    a, b, c = sorted(AV_LOGS)
    (tmp / "av-train.txt").write_text(a + "\n")
    (tmp / "av-val.txt").write_text(f"{b}\n{c}\n")
    out = tmp / "av-check.json"
    for lists in (["--train", tmp / "av-train.txt", "--val", tmp / "av-val.txt"], ["--preset", "official"]):
        result = run("check", "--dataset", "argoverse", "--dataroot", root, *lists, "--json", out)
        assert result.returncode == 0, result.stdout + result.stderr
        report = json.loads(out.read_text())
        # a covers [2, 71], b [42, 111]: 29 m x 50 m; c is in MIA.
        overlap = WIDTH_M * length(intersect(av_intervals(a), av_intervals(b)))
        assert_close(overlap, 29 * 50, "argoverse designed overlap")
        assert_close(report["overlap_area_m2"], overlap, "argoverse overlap")
        assert_close(report["val_area_m2"], WIDTH_M * (length(av_intervals(b)) + length(av_intervals(c))),
                     "argoverse val area")
        assert [s["name"] for s in report["overlapping_val_scenes"]] == [b], report
    made = tmp / "av-made"
    result = run("make", "--dataset", "argoverse", "--dataroot", root, "--name", "av", "--out", made,
                 "--val-fraction", 0.5)
    assert result.returncode == 0, result.stdout + result.stderr
    summary = json.loads((made / "av-report.json").read_text())
    assert [sorted(g) for g in summary["groups"]] == [[a, b]], summary["groups"]
    assert summary["overlap_area_m2"] == 0
    assert {a, b} <= set(summary["train"]) or {a, b} <= set(summary["val"]), summary
    # Objects of the sampled sweeps only: sweep k holds 1 + k % 3 of VEHICLE, PEDESTRIAN, ANIMAL.
    counts = {}
    for log_id in AV_LOGS:
        half = 1 if log_id in summary["val"] else 0
        for k in range(0, AV_LOGS[log_id][4], AV_STRIDE):
            for name in ("vehicle", "pedestrian")[: 1 + k % 3]:
                counts.setdefault(name, [0, 0])[half] += 1
    got = {r["name"]: [r["train"], r["val"]] for r in summary["balance"]["classes"]}
    assert got == counts, (got, counts)
    assert summary["balance"]["conditions"] == []


# ---- the real nuScenes keyframe (fixture): six real camera poses ----

def rotate(q, v):
    """v rotated by the unit quaternion q = [w, x, y, z] (v' = q v q*)."""
    w, x, y, z = q
    n = (w * w + x * x + y * y + z * z) ** 0.5
    w, x, y, z = w / n, x / n, y / n, z / n
    # t = 2 (q_vec x v); v' = v + w t + q_vec x t
    t = [2 * (y * v[2] - z * v[1]), 2 * (z * v[0] - x * v[2]), 2 * (x * v[1] - y * v[0])]
    return [v[0] + w * t[0] + (y * t[2] - z * t[1]),
            v[1] + w * t[1] + (z * t[0] - x * t[2]),
            v[2] + w * t[2] + (x * t[1] - y * t[0])]


def test_real_fixture(tmp):
    fixtures = pathlib.Path(os.environ.get("BEV_FIXTURES_DIR", ROOT.parent / "shared" / "fixtures"))
    root = fixtures / "nuscenes-real-sample"
    if not (root / VERSION / "scene.json").exists():
        print("test_real_fixture skipped: fixture absent")
        return
    load = lambda t: {r["token"]: r for r in json.loads((root / VERSION / f"{t}.json").read_text())}
    sensors, cs, poses = load("sensor"), load("calibrated_sensor"), load("ego_pose")
    quads = []
    for sd in load("sample_data").values():
        calib = cs[sd["calibrated_sensor_token"]]
        if sensors[calib["sensor_token"]]["modality"] != "camera" or not sd["is_key_frame"]:
            continue
        ego = poses[sd["ego_pose_token"]]
        corners = []
        for x, z in ((-25, 1), (25, 1), (25, 50), (-25, 50)):  # camera point (x, 0, z)
            in_ego = [a + b for a, b in zip(rotate(calib["rotation"], [x, 0, z]), calib["translation"])]
            world = [a + b for a, b in zip(rotate(ego["rotation"], in_ego), ego["translation"])]
            corners.append((world[0], world[1]))
        quads.append(corners)
    assert len(quads) == 6, len(quads)

    def inside(quad, px, py):  # convex, either orientation
        signs = set()
        for (ax, ay), (bx, by) in zip(quad, quad[1:] + quad[:1]):
            cross = (bx - ax) * (py - ay) - (by - ay) * (px - ax)
            if cross:
                signs.add(cross > 0)
        return len(signs) <= 1

    # Count 0.5 m cell centres inside any quad; the error is bounded by the
    # cells the outlines cross (perimeter / cell size cells).
    cell = 0.5
    xs = [p[0] for q in quads for p in q]
    ys = [p[1] for q in quads for p in q]
    count = 0
    boxes = [(min(p[0] for p in q), max(p[0] for p in q), min(p[1] for p in q), max(p[1] for p in q))
             for q in quads]
    y = min(ys) + cell / 2
    while y < max(ys):
        x = min(xs) + cell / 2
        while x < max(xs):
            if any(b[0] <= x <= b[1] and b[2] <= y <= b[3] and inside(q, x, y) for q, b in zip(quads, boxes)):
                count += 1
            x += cell
        y += cell
    area = count * cell * cell
    perimeter = 6 * 2 * (50 + 49)
    scene = load("scene")
    name = next(iter(scene.values()))["name"]
    (tmp / "real-train.txt").write_text(name + "\n")
    (tmp / "real-val.txt").write_text("")
    out = tmp / "real.json"
    result = run("check", "--dataset", "nuscenes", "--dataroot", root, "--version", VERSION,
                 "--train", tmp / "real-train.txt", "--val", tmp / "real-val.txt", "--json", out)
    assert result.returncode == 0, result.stdout + result.stderr
    train_area = json.loads(out.read_text())["locations"][0]["train_area_m2"]
    assert abs(train_area - area) <= perimeter * cell, (train_area, area)
    # The six grids overlap: their union is well below 6 x 2450 m².
    assert train_area < 0.8 * 6 * 2450, train_area
    print(f"test_real_fixture ok: bevforge {train_area:.1f} m2, cell count {area:.1f} m2")


def main():
    if not pathlib.Path(BINARY).exists():
        print(f"no bevforge binary at {BINARY}")
        return 1
    with tempfile.TemporaryDirectory(prefix="bev_splits_") as tmp_name:
        tmp = pathlib.Path(tmp_name)
        root = tmp / "nuscenes"
        write_tables(root)
        for test in (test_check_user_lists, test_check_presets, test_unknown_name_is_an_error, test_make):
            test(root, tmp)
            print(test.__name__, "ok")
        test_argoverse(tmp)
        print("test_argoverse ok")
        test_real_fixture(tmp)
    return 0


if __name__ == "__main__":
    sys.exit(main())
