#!/usr/bin/python3
"""Regenerates the fuzz seeds (fuzz/corpus/<target>/) and the nuScenes base
dataroot (fuzz/data/nuscenes/) from the synthetic generator, trimmed to a few
records each so the corpus stays small:

    fuzz/make_seeds.py build/tools/bevforge

Only synthetic data goes into the repository; the real fixtures are added as
extra seeds at run time by fuzz/run.sh."""

import hashlib
import json
import shutil
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

import numpy as np

FUZZ = Path(__file__).resolve().parent
CORPUS = FUZZ / "corpus"
NUSCENES_BASE = FUZZ / "data" / "nuscenes" / "v1.0-mini"
TABLES = ["attribute", "visibility", "category", "sensor", "calibrated_sensor", "log", "map",
          "scene", "sample", "instance", "sample_data", "sample_annotation", "ego_pose"]


def dump(value):
    return json.dumps(value, indent=1) + "\n"


def seed(target, name, data):
    path = CORPUS / target / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data if isinstance(data, bytes) else data.encode())


def trim_nuscenes_tables(version_dir):
    """One scene of 2 samples seen by LIDAR_TOP and CAM_FRONT only, with the
    annotations of 2 instances: every cross-table link still resolves."""
    t = {name: json.loads((version_dir / f"{name}.json").read_text()) for name in TABLES}
    sensors = [s for s in t["sensor"] if s["channel"] in ("LIDAR_TOP", "CAM_FRONT")]
    sensor_tokens = {s["token"] for s in sensors}
    calibrated = [c for c in t["calibrated_sensor"] if c["sensor_token"] in sensor_tokens]
    calibrated_tokens = {c["token"] for c in calibrated}
    data = [d for d in t["sample_data"]
            if d["calibrated_sensor_token"] in calibrated_tokens and d["is_key_frame"]]
    kept = {d["token"] for d in data}
    for d in data:
        d["prev"] = d["prev"] if d["prev"] in kept else ""
        d["next"] = d["next"] if d["next"] in kept else ""
    poses = [p for p in t["ego_pose"] if p["token"] in {d["ego_pose_token"] for d in data}]
    instances = [i for i in t["instance"]
                 if sum(a["instance_token"] == i["token"] for a in t["sample_annotation"]) == 2][:2]
    instance_tokens = {i["token"] for i in instances}
    annotations = [a for a in t["sample_annotation"] if a["instance_token"] in instance_tokens]
    categories = [c for c in t["category"] if c["token"] in {i["category_token"] for i in instances}]
    attributes = [a for a in t["attribute"]
                  if a["token"] in {x for an in annotations for x in an["attribute_tokens"]}]
    t.update(sensor=sensors, calibrated_sensor=calibrated, sample_data=data, ego_pose=poses,
             instance=instances, sample_annotation=annotations, category=categories,
             attribute=attributes or t["attribute"][:1])
    return t


def trim_map_expansion(path):
    """The node/polygon records of the smallest polygon of each layer."""
    m = json.loads(path.read_text())
    polygons = {p["token"]: p for p in m["polygon"]}
    size = lambda token: len(polygons[token]["exterior_node_tokens"]) + sum(
        len(h["node_tokens"]) for h in polygons[token]["holes"])
    out = {"version": m["version"]}
    drivable = min(m["drivable_area"], key=lambda r: min(size(p) for p in r["polygon_tokens"]))
    out["drivable_area"] = [{"token": drivable["token"],
                             "polygon_tokens": sorted(drivable["polygon_tokens"], key=size)[:1]}]
    used = set(out["drivable_area"][0]["polygon_tokens"])
    for layer in ("ped_crossing", "walkway", "carpark_area"):
        records = sorted(m[layer], key=lambda r: size(r["polygon_token"]))[:1]
        out[layer] = records
        used |= {r["polygon_token"] for r in records}
    out["polygon"] = [polygons[p] for p in sorted(used)]
    node_tokens = {n for p in out["polygon"] for n in p["exterior_node_tokens"]} | {
        n for p in out["polygon"] for h in p["holes"] for n in h["node_tokens"]}
    out["node"] = [n for n in m["node"] if n["token"] in node_tokens]
    return out


def trim_ply(data, points):
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode()
    count = next(int(line.split()[2]) for line in header.splitlines()
                 if line.startswith("element vertex"))
    stride = (len(data) - end) // count
    header = header.replace(f"element vertex {count}\n", f"element vertex {points}\n")
    return header.encode() + data[end:end + points * stride]


def npy_bytes(array, fortran=False):
    with tempfile.TemporaryFile() as f:
        np.save(f, np.asfortranarray(array) if fortran else array)
        f.seek(0)
        return f.read()


def main():
    bevforge = Path(sys.argv[1]).resolve()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        run = lambda *args: subprocess.run([str(bevforge), *map(str, args)], check=True,
                                           stdout=subprocess.DEVNULL)
        run("synth", "nuscenes", tmp / "nu", "--scenes", 1, "--samples", 2, "--points", 200)
        run("synth", "argoverse", tmp / "av", "--logs", 1, "--frames", 2)
        shutil.rmtree(CORPUS, ignore_errors=True)
        shutil.rmtree(NUSCENES_BASE.parent, ignore_errors=True)

        # nuScenes: the base dataroot, and each table as a seed.
        tables = trim_nuscenes_tables(tmp / "nu" / "v1.0-mini")
        NUSCENES_BASE.mkdir(parents=True)
        for name, records in tables.items():
            (NUSCENES_BASE / f"{name}.json").write_text(dump(records))
            seed("nuscenes_tables", name, f"{name}\n" + dump(records))
        for name, chunk in (("sample_data", 1), ("sample_annotation", 37), ("ego_pose", 0)):
            seed("nuscenes_records", f"{name}-chunk{chunk}", bytes([chunk]) + dump(tables[name]).encode())
        seed("nuscenes_records", "escapes-chunk3",
             b"\x03" + json.dumps([{"name": "a \"}\\\\\" ]{", "token": ""}, {"x": 1e3}]).encode())
        expansion = trim_map_expansion(tmp / "nu" / "maps" / "expansion" / "boston-seaport.json")
        seed("nuscenes_map_expansion", "boston-seaport", dump(expansion))
        del expansion["version"]
        seed("nuscenes_map_expansion", "no-version", json.dumps(expansion))
        lidar = next(d for d in tables["sample_data"] if "LIDAR_TOP" in d["filename"])
        seed("nuscenes_pcd_bin", "sweep-20", (tmp / "nu" / lidar["filename"]).read_bytes()[:20 * 20])

        # Argoverse.
        log = next((tmp / "av" / "train1").iterdir())
        seed("argoverse_calibration", "vehicle_calibration_info",
             (log / "vehicle_calibration_info.json").read_bytes())
        poses = sorted((log / "poses").iterdir())
        seed("argoverse_pose", "city_SE3_egovehicle", poses[0].read_bytes())
        seed("argoverse_pose", "city_info", (log / "city_info.json").read_bytes())
        labels = json.loads(sorted((log / "per_sweep_annotations_amodal").iterdir())[0].read_text())
        seed("argoverse_labels", "tracked_object_labels", dump(labels[:2]))
        sweep = sorted((log / "lidar").iterdir())[0].read_bytes()
        seed("argoverse_ply", "sweep-20", trim_ply(sweep, 20))
        maps = tmp / "av" / "map_files"
        se2 = next(maps.glob("*_npyimage_to_city_se2_*.npy"))
        seed("argoverse_npy", "npyimage_to_city_se2", se2.read_bytes())
        raster = np.load(next(maps.glob("*_driveable_area_mat_*.npy")))
        crop = np.ascontiguousarray(raster[:4, :5])
        seed("argoverse_npy", "driveable_area-4x5", npy_bytes(crop))
        seed("argoverse_npy", "driveable_area-4x5-fortran", npy_bytes(crop, fortran=True))

        # Outputs: labels, shards, manifest, index, labels.json.
        out = tmp / "out"
        run("generate", "nuscenes", "--dataroot", tmp / "nu", "--version", "v1.0-mini", "--out", out,
            "--cameras", "CAM_FRONT", "--format", "png,shards", "--quiet", "--jobs", 1)
        label = sorted(out.glob("*.png"))[0]
        seed("label_png", "label", label.read_bytes())
        seed("labels_json", "labels", (out / "labels.json").read_bytes())
        shards = out / "shards"
        tar = sorted(shards.glob("*.tar"))[0]
        seed("tar_shard", "shard-2-samples", tar.read_bytes())
        seed("shard_index", "index", (shards / "index.json").read_bytes())
        seed("shard_manifest", "manifest", (shards / "manifest.json").read_bytes())
    total = sum(p.stat().st_size for p in FUZZ.rglob("*") if p.is_file()
                and (CORPUS in p.parents or NUSCENES_BASE in p.parents))
    print(f"make_seeds: {sum(1 for _ in CORPUS.rglob('*') if _.is_file())} seeds, {total} bytes")


if __name__ == "__main__":
    main()
