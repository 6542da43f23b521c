"""Ego-centred labels (`--preset lss`, `--view lidar`, `--classes FILE`) end to end.

- The lss vehicle layer equals an independent numpy computation from the
  nuScenes tables: every vehicle.* annotation's bottom footprint in the
  yaw-only ego frame of the LIDAR_TOP keyframe, cell centres inside, index
  [i, j] with i along ego x. On the synthetic dataset and, when present, on
  the real nuScenes keyframe fixture (which has no map: --no-map).
- PNG layout and shards hold the same labels; python/bevforge_data returns
  [layers, nx, ny] labels, the INVALID mask and the six-camera stack, and a
  tiny torch model trains one step on it.
- A 20-layer class file with unions gives uint32 .npy labels whose union
  layers are the OR of their parts, through generate -> shards -> reader.
- Bad class files, huge grids and protocol-less combinations are refused.
Exit 77 without torch."""
import io
import json
import math
import os
import pathlib
import shutil
import sys
import tempfile

import jsonschema
import numpy as np

try:
    import torch
except ImportError:
    print("skipped: python3-torch is not installed (scripts/install-deps.sh)")
    sys.exit(77)

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "python"))
sys.path.insert(0, str(ROOT / "tests"))
from bevforge_data import ShardDataset  # noqa: E402
from e2e_common import members_by_key, run  # noqa: E402

FIXTURES = pathlib.Path(os.environ.get("BEV_FIXTURES_DIR", ROOT.parent / "shared" / "fixtures"))


def load_table(dataroot, version, name):
    return json.loads((pathlib.Path(dataroot) / version / f"{name}.json").read_text())


def quat_to_matrix(q):
    w, x, y, z = q
    n = math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def expected_vehicle_layers(dataroot, version, extent=50.0, res=0.5):
    """sample token -> bool [nx, ny]: union of vehicle.* footprints, by numpy."""
    by_token = lambda rows: {r["token"]: r for r in rows}  # noqa: E731
    sample_data = load_table(dataroot, version, "sample_data")
    ego_poses = by_token(load_table(dataroot, version, "ego_pose"))
    calibrated = by_token(load_table(dataroot, version, "calibrated_sensor"))
    sensors = by_token(load_table(dataroot, version, "sensor"))
    instances = by_token(load_table(dataroot, version, "instance"))
    categories = by_token(load_table(dataroot, version, "category"))
    annotations = load_table(dataroot, version, "sample_annotation")
    n = int(round(2 * extent / res))
    centres = -extent + (np.arange(n) + 0.5) * res
    cx, cy = np.meshgrid(centres, centres, indexing="ij")  # [i, j]: i along x
    out = {}
    for sd in sample_data:
        channel = sensors[calibrated[sd["calibrated_sensor_token"]]["sensor_token"]]["channel"]
        if channel != "LIDAR_TOP" or not sd["is_key_frame"]:
            continue
        pose = ego_poses[sd["ego_pose_token"]]
        r = quat_to_matrix(pose["rotation"])
        yaw = math.atan2(r[1, 0], r[0, 0])
        c, s = math.cos(yaw), math.sin(yaw)
        t = np.array(pose["translation"][:2])
        layer = np.zeros((n, n), dtype=bool)
        for ann in annotations:
            if ann["sample_token"] != sd["sample_token"]:
                continue
            category = categories[instances[ann["instance_token"]]["category_token"]]["name"]
            if not category.startswith("vehicle."):
                continue
            w, l, h = ann["size"]
            rot = quat_to_matrix(ann["rotation"])
            centre = np.array(ann["translation"])
            corners = []
            for dx, dy in ((l / 2, w / 2), (l / 2, -w / 2), (-l / 2, -w / 2), (-l / 2, w / 2)):
                p = centre + rot @ np.array([dx, dy, -h / 2])
                d = p[:2] - t
                corners.append((c * d[0] + s * d[1], -s * d[0] + c * d[1]))  # world -> ego yaw frame
            inside = np.ones((n, n), dtype=bool)
            sign = None
            for k in range(4):
                (ax, ay), (bx, by) = corners[k], corners[(k + 1) % 4]
                cross = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
                if sign is None:
                    # Orientation of the footprint from its own vertices.
                    (qx, qy) = corners[(k + 2) % 4]
                    sign = np.sign((bx - ax) * (qy - ay) - (by - ay) * (qx - ax))
                inside &= cross * sign > 0
            layer |= inside
        out[sd["sample_token"]] = layer
    return out


def png_value(path):
    from PIL import Image
    return np.array(Image.open(path), dtype=np.uint16)


def bits(value, k):
    return ((value.astype(np.uint64) >> np.uint64(k)) & np.uint64(1)).astype(bool)


def check_vehicle_layer(dataroot, version, out, what):
    expected = expected_vehicle_layers(dataroot, version)
    assert expected, f"{what}: no LIDAR_TOP keyframes"
    labels = json.loads((out / "labels.json").read_text())
    assert labels["format"] == "bevforge-labels-v2" and labels["view"]["frame"] == "ego"
    assert labels["layers"][0]["name"] == "vehicle"
    cells = 0
    for token, layer in expected.items():
        value = png_value(out / f"{token}.png")
        assert value.shape == (200, 200), value.shape
        got = bits(value, 0)
        diff = int((got != layer).sum())
        assert diff == 0, f"{what} sample {token}: {diff} vehicle cells differ from numpy"
        cells += int(layer.sum())
    assert cells > 0, f"{what}: no vehicle cells at all"
    print(f"{what}: vehicle layer equals numpy on {len(expected)} samples ({cells} cells)")


def main():
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="bevforge-ego-"))
    try:
        data = tmp / "nu"
        run("synth", "nuscenes", data, "--scenes", 1, "--samples", 3, "--seed", 4)
        out = tmp / "lss"
        run("generate", "nuscenes", "--dataroot", data, "--version", "v1.0-mini", "--out", out,
            "--preset", "lss", "--format", "png,shards", "--embed-images", "--quiet", "--jobs", 2)
        check_vehicle_layer(data, "v1.0-mini", out, "synthetic")

        # Shards hold the PNG layout's labels; the reader gives the camera stack.
        found, keys, manifest = members_by_key(out)
        assert len(keys) == 3, keys
        sample_schema = json.loads((ROOT / "schemas/sample-metadata-v2.schema.json").read_text())
        for key in keys:
            assert found[key]["labels.png"] == (out / f"{key}.png").read_bytes()
            meta = json.loads(found[key]["json"])
            jsonschema.validate(meta, sample_schema)
            assert meta["format"] == "bevforge-sample-v2" and len(meta["cameras"]) == 6
            assert sorted(found[key]) == sorted(["labels.png", "json"] +
                                                [c["channel"] + ".jpg" for c in meta["cameras"]])
        samples = list(ShardDataset(out / "shards" / "index.json"))
        assert len(samples) == 3
        first = samples[0]
        assert first["labels"].shape == (6, 200, 200) and first["labels"].dtype == torch.bool
        assert first["mask"].shape == (200, 200)
        assert first["images"].shape[:2] == (6, 3) and first["images"].shape[2] > 0
        assert first["intrinsics"].shape == (6, 3, 3) and first["ego_from_camera"].shape == (6, 4, 4)
        value = png_value(out / f"{keys[0]}.png")
        for k in range(6):
            assert np.array_equal(first["labels"][k].numpy(), bits(value, k)), k
        assert np.array_equal(first["mask"].numpy(), ~bits(value, 6))
        # Some of the grid is observed, some (beyond the LiDAR's reach or shadowed) is not.
        visible = float(first["mask"].float().mean())
        assert 0.05 < visible < 1.0, visible

        # One training step of a tiny model over the stack: a loss and gradients.
        torch.manual_seed(0)
        encoder = torch.nn.Conv2d(3, 6, 3, padding=1)
        images = torch.nn.functional.interpolate(first["images"], size=(200, 200))
        logits = encoder(images).mean(dim=0, keepdim=True)  # fuse the cameras
        target = first["labels"].float()[None]
        mask = first["mask"].float()[None, None]
        loss = (torch.nn.functional.binary_cross_entropy_with_logits(logits, target, reduction="none")
                * mask).sum() / mask.sum()
        loss.backward()
        assert torch.isfinite(loss) and encoder.weight.grad.abs().sum() > 0

        # 20 layers with unions: uint32 .npy, union = OR of its parts.
        parts = ["vehicle.car", "vehicle.truck", "vehicle.bus.rigid", "vehicle.trailer",
                 "vehicle.construction", "human.pedestrian.adult", "vehicle.motorcycle",
                 "vehicle.bicycle", "movable_object.trafficcone", "movable_object.barrier"]
        layers = [{"name": f"b{k}", "boxes": [c]} for k, c in enumerate(parts)]
        layers += [{"name": m, "map_polygons": [m]} for m in
                   ("drivable_area", "ped_crossing", "walkway", "carpark_area")]
        layers += [{"name": "vehicle", "boxes": ["vehicle.*"]},
                   {"name": "anything", "boxes": ["*"]},
                   {"name": "ground", "map_polygons": ["drivable_area", "carpark_area"]},
                   {"name": "walk_or_cross", "map_polygons": ["walkway", "ped_crossing"]},
                   {"name": "car_again", "boxes": ["vehicle.car"]},
                   {"name": "cars_and_cones", "boxes": ["vehicle.car", "movable_object.trafficcone"]}]
        assert len(layers) == 20
        classes = tmp / "twenty.json"
        classes.write_text(json.dumps({"format": "bevforge-layer-set-v1", "name": "twenty",
                                       "dataset": "nuscenes", "layers": layers}))
        wide = tmp / "wide"
        run("generate", "nuscenes", "--dataroot", data, "--version", "v1.0-mini", "--out", wide,
            "--classes", classes, "--view", "lidar", "--format", "png,shards", "--quiet")
        wide_json = json.loads((wide / "labels.json").read_text())
        assert wide_json["encoding"] == {"kind": "npy", "dtype": "uint32",
                                         "shape": "[nx, ny], C order, little-endian"}
        assert wide_json["invalid_bit"] == 20 and wide_json["view"]["frame"] == "lidar"
        found, keys, _ = members_by_key(wide)
        names = [layer["name"] for layer in layers]
        index = {name: k for k, name in enumerate(names)}
        total = 0
        for sample in ShardDataset(wide / "shards" / "index.json", return_meta=True):
            key = sample["meta"]["key"]
            value = np.load(wide / f"{key}.npy")
            assert value.dtype == np.dtype("<u4") and value.shape == (200, 200)
            assert found[key]["labels.npy"] == (wide / f"{key}.npy").read_bytes()
            got = sample["labels"].numpy()
            assert got.shape == (20, 200, 200)
            for k in range(20):
                assert np.array_equal(got[k], bits(value, k)), k
            assert np.array_equal(sample["mask"].numpy(), ~bits(value, 20))
            assert not (value >> 21).any(), "bits above INVALID"
            vehicle_parts = [index[f"b{k}"] for k, c in enumerate(parts) if c.startswith("vehicle.")]
            assert np.array_equal(got[index["vehicle"]] | np.any(got[vehicle_parts], axis=0),
                                  got[index["vehicle"]])  # vehicle.* covers every vehicle part
            assert np.array_equal(got[index["ground"]],
                                  got[index["drivable_area"]] | got[index["carpark_area"]])
            assert np.array_equal(got[index["walk_or_cross"]],
                                  got[index["walkway"]] | got[index["ped_crossing"]])
            assert np.array_equal(got[index["car_again"]], got[index["b0"]])
            assert np.array_equal(got[index["cars_and_cones"]], got[index["b0"]] | got[index["b8"]])
            everything = np.any(got[:10], axis=0)
            assert np.array_equal(got[index["anything"]] | everything, got[index["anything"]])
            total += int(got[index["ground"]].sum())
        assert total > 0, "no ground cells in the 20-layer labels"

        # The shipped layer sets and this test's own satisfy the schema.
        set_schema = json.loads((ROOT / "schemas/layer-set.schema.json").read_text())
        for path in sorted((ROOT / "layersets").glob("*.json")):
            jsonschema.validate(json.loads(path.read_text()), set_schema)
        jsonschema.validate(json.loads(classes.read_text()), set_schema)

        # Refusals: exit code and a message naming the file / option.
        bad = tmp / "bad.json"
        bad.write_text(json.dumps({"format": "bevforge-layer-set-v1", "name": "bad",
                                   "layers": [{"name": "x", "boxes": ["vehicle.car"], "colour": 1}]}))
        proc = run("generate", "nuscenes", "--dataroot", data, "--version", "v1.0-mini",
                   "--out", tmp / "o1", "--classes", bad, check=False)
        assert proc.returncode == 2 and "bad.json" in proc.stderr and "colour" in proc.stderr, proc.stderr
        bad.write_text(json.dumps({"format": "bevforge-layer-set-v1", "name": "bad", "dataset": "argoverse",
                                   "layers": [{"name": "x", "boxes": ["VEHICLE"]}]}))
        proc = run("generate", "nuscenes", "--dataroot", data, "--version", "v1.0-mini",
                   "--out", tmp / "o2", "--classes", bad, check=False)
        assert proc.returncode == 2 and "dataset" in proc.stderr, proc.stderr
        proc = run("generate", "nuscenes", "--dataroot", data, "--version", "v1.0-mini",
                   "--out", tmp / "o3", "--view", "ego", "--resolution", "0.01", check=False)
        assert proc.returncode == 1 and "--force-grid" in proc.stderr, proc.stderr
        proc = run("generate", "nuscenes", "--dataroot", data, "--version", "v1.0-mini",
                   "--out", tmp / "o4", "--view", "ego", "--extent", "-50,50,-50,50.3", check=False)
        assert proc.returncode == 1 and "whole number of cells" in proc.stderr, proc.stderr
        proc = run("generate", "nuscenes", "--dataroot", data, "--version", "v1.0-mini",
                   "--out", tmp / "o5", "--preset", "lss", "--compat", "roddick", check=False)
        assert proc.returncode == 1 and "camera view" in proc.stderr, proc.stderr
        for o in ("o1", "o2", "o3", "o4", "o5"):
            assert not (tmp / o / "labels.json").exists(), o

        # The real keyframe: vehicles in the ego frame, as numpy computes them.
        real = FIXTURES / "nuscenes-real-sample"
        if real.is_dir():
            real_out = tmp / "real"
            run("generate", "nuscenes", "--dataroot", real, "--version", "v1.0-mini", "--out", real_out,
                "--preset", "lss", "--no-map", "--quiet")
            check_vehicle_layer(real, "v1.0-mini", real_out, "real fixture")
        else:
            print(f"real fixture absent ({real}): skipped that part")
        print("ego labels: ok")
        return 0
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
