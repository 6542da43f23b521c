"""Labels of the real nuScenes keyframe (../shared/fixtures/nuscenes-real-sample;
real LiDAR, calibration and boxes, no map): every object layer equals the boxes
projected by an independent numpy implementation of label-semantics.md, and
visibility is plausible (the ground hidden behind the nearest car ahead is
INVALID, the open road in front of it is not, nor the ground around the car)."""
import json
import os
import pathlib
import shutil
import sys
import tempfile

import numpy as np
from PIL import Image

from e2e_common import run

FIXTURE = pathlib.Path(os.environ.get("BEV_FIXTURES_DIR", "../shared/fixtures")) / "nuscenes-real-sample"
DETECTION = {  # nuScenes detection benchmark mapping, as label-semantics.md lists it
    "vehicle.car": 4, "vehicle.truck": 5, "vehicle.bus.bendy": 6, "vehicle.bus.rigid": 6,
    "vehicle.trailer": 7, "vehicle.construction": 8, "human.pedestrian.adult": 9,
    "human.pedestrian.child": 9, "human.pedestrian.construction_worker": 9,
    "human.pedestrian.police_officer": 9, "vehicle.motorcycle": 10, "vehicle.bicycle": 11,
    "movable_object.trafficcone": 12, "movable_object.barrier": 13}
X1, Z1, RES, ROWS, COLS = -25.0, 1.0, 0.25, 196, 200


def quat(q):
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def rigid(rotation, translation):
    m = np.eye(4)
    m[:3, :3] = quat(rotation)
    m[:3, 3] = translation
    return m


def inside(poly, px, pz):
    """Even-odd point in polygon, vectorised over points."""
    result = np.zeros(px.shape, bool)
    n = len(poly)
    for i in range(n):
        (xa, za), (xb, zb) = poly[i], poly[(i + 1) % n]
        crosses = (za <= pz) != (zb <= pz)
        with np.errstate(divide="ignore", invalid="ignore"):
            x_at = xa + (pz - za) * (xb - xa) / (zb - za)
        result ^= crosses & (px < x_at)
    return result


def main():
    if not (FIXTURE / "v1.0-mini").is_dir():
        print("fixture nuscenes-real-sample absent: skipping")
        return 77
    tables = {name: json.loads((FIXTURE / "v1.0-mini" / f"{name}.json").read_text())
              for name in ("sample_data", "ego_pose", "calibrated_sensor", "sensor",
                           "sample_annotation", "instance", "category")}
    by_token = {name: {r["token"]: r for r in rows} for name, rows in tables.items()}
    out = pathlib.Path(tempfile.mkdtemp(prefix="bevforge-fixture-"))
    try:
        return check_labels(tables, by_token, out)
    finally:
        shutil.rmtree(out, ignore_errors=True)


def check_labels(tables, by_token, out):
    run("generate", "nuscenes", "--dataroot", FIXTURE, "--version", "v1.0-mini", "--out", out,
        "--no-map", "--quiet")

    cols, rows = np.meshgrid(np.arange(COLS), np.arange(ROWS))
    cx, cz = X1 + (cols + 0.5) * RES, Z1 + (rows + 0.5) * RES
    checked = 0
    front = None
    for sd in tables["sample_data"]:
        calib = by_token["calibrated_sensor"][sd["calibrated_sensor_token"]]
        channel = by_token["sensor"][calib["sensor_token"]]["channel"]
        if not channel.startswith("CAM_"):
            continue
        pose = by_token["ego_pose"][sd["ego_pose_token"]]
        world_from_camera = rigid(pose["rotation"], pose["translation"]) @ \
            rigid(calib["rotation"], calib["translation"])
        # BEV affine: rows x, y and columns x, z, translation of world_from_camera.
        affine = world_from_camera[np.ix_([0, 1], [0, 2, 3])]
        bev_from_world = np.linalg.inv(np.vstack([affine, [0, 0, 1]]))
        label = np.array(Image.open(out / f"{sd['token']}.png")).astype(np.int64)
        expected = np.zeros((14, ROWS, COLS), bool)
        for ann in tables["sample_annotation"]:
            category = by_token["category"][by_token["instance"][ann["instance_token"]]["category_token"]]["name"]
            layer = DETECTION.get(category)
            if layer is None:
                continue
            w, l, _ = ann["size"]
            r = quat(ann["rotation"])
            corners = [np.array(ann["translation"][:2]) + r[:2, :2] @ np.array([sx * l / 2, sy * w / 2])
                       for sx, sy in ((1, 1), (1, -1), (-1, -1), (-1, 1))]
            bev = [tuple((bev_from_world @ np.array([c[0], c[1], 1.0]))[:2]) for c in corners]
            expected[layer] |= inside(bev, cx, cz)
        for layer in range(4, 14):
            got = (label >> layer) & 1 == 1
            differing = int((got != expected[layer]).sum())
            # Only a cell centre lying on an edge to within float rounding may differ.
            assert differing <= 2, (channel, layer, differing, int(expected[layer].sum()))
        checked += 1
        if channel == "CAM_FRONT":
            k = np.array(calib["camera_intrinsic"])
            u = k[0, 0] * cx / cz + k[0, 2]
            front = (label, expected, (u >= 0) & (u < sd["width"]))
    assert checked == 6, checked

    # Visibility: the nearest car (or truck) ahead in CAM_FRONT hides the ground behind it.
    label, expected, in_view = front
    invalid = (label >> 14) & 1 == 1
    # Vehicles wholly inside the field of view.
    vehicles = (expected[4] | expected[5]) & in_view
    col_hits = np.where(vehicles.any(axis=0))[0]
    best = None
    for c in col_hits:
        r = np.where(vehicles[:, c])[0]
        if best is None or r.min() < best[1]:
            best = (c, r.min(), r.max())
    c, near_row, far_row = best
    behind = invalid[far_row + 4: far_row + 40, max(c - 1, 0): c + 2]
    before = np.s_[max(near_row - 8, 0): near_row - 1, c: c + 1]
    in_front = invalid[before][in_view[before]]
    assert behind.mean() > 0.8, ("ground behind the nearest vehicle should be INVALID", behind.mean())
    assert in_front.mean() < 0.5, ("open road before it should be visible", in_front.mean())
    print(f"fixture labels ok: 6 cameras, nearest vehicle ahead at rows {near_row}-{far_row}, "
          f"behind it {behind.mean():.0%} invalid")
    return check_ground_around_the_car(tables, by_token, out / "lss")


def check_ground_around_the_car(tables, by_token, out):
    """The sweep's many returns off the ego vehicle (a quarter of it, from the
    roof and the LiDAR's mount 0.45 m out) cast no shadow: the ground 1.5-4 m
    from the LiDAR, around the car, is mostly observed (21 % INVALID; with them
    it was 64 %, TraceOptions::ego_return_radius_m)."""
    run("generate", "nuscenes", "--dataroot", FIXTURE, "--version", "v1.0-mini", "--out", out,
        "--no-map", "--quiet", "--preset", "lss")
    meta = json.loads((out / "labels.json").read_text())
    assert "ego-returns-ignored-100cm" in " ".join(meta["options"]), meta["options"]
    view = meta["view"]
    lidar = next(sd for sd in tables["sample_data"]
                 if by_token["sensor"][by_token["calibrated_sensor"][sd["calibrated_sensor_token"]]["sensor_token"]]
                 ["channel"] == "LIDAR_TOP")
    lidar_x, lidar_y = by_token["calibrated_sensor"][lidar["calibrated_sensor_token"]]["translation"][:2]
    label = np.array(Image.open(out / f"{lidar['sample_token']}.png")).astype(np.int64)
    i, j = np.meshgrid(np.arange(view["nx"]), np.arange(view["ny"]), indexing="ij")
    x = view["x_min_m"] + (i + 0.5) * view["resolution_m"]
    y = view["y_min_m"] + (j + 0.5) * view["resolution_m"]
    ring = (np.hypot(x - lidar_x, y - lidar_y) >= 1.5) & (np.hypot(x - lidar_x, y - lidar_y) < 4)
    invalid = (label >> meta["invalid_bit"]) & 1 == 1
    assert invalid[ring].mean() < 0.35, ("the ground around the car should be observed", invalid[ring].mean())
    print(f"ground 1.5-4 m from the LiDAR: {invalid[ring].mean():.0%} invalid")
    return 0


if __name__ == "__main__":
    sys.exit(main())
