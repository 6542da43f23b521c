#!/usr/bin/python3
"""Regenerates the fuzz seeds (fuzz/corpus/<target>/) and the nuScenes base
dataroot (fuzz/data/nuscenes/) from the synthetic generator, trimmed to a few
records each so the corpus stays small:

    fuzz/make_seeds.py build/tools/bevforge [TARGET...]

With TARGETs, only their seeds (and data) are rewritten; the rest stay as
they are. Only synthetic data goes into the repository; the real fixtures are added as
extra seeds at run time by fuzz/run.sh."""

import hashlib
import io
import json
import shutil
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image

FUZZ = Path(__file__).resolve().parent
CORPUS = FUZZ / "corpus"
NUSCENES_BASE = FUZZ / "data" / "nuscenes" / "v1.0-mini"
FUSE_DATA = FUZZ / "data" / "fuse"
# The targets to write (all when empty): set by main().
WANTED = set()
TABLES = ["attribute", "visibility", "category", "sensor", "calibrated_sensor", "log", "map",
          "scene", "sample", "instance", "sample_data", "sample_annotation", "ego_pose"]


def dump(value):
    return json.dumps(value, indent=1) + "\n"


def seed(target, name, data):
    if WANTED and target not in WANTED:
        return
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


def small_tar(members):
    """A ustar archive of (name, bytes) ending in its two zero blocks, without
    the padding to a 10 KiB record that tarfile adds (-max_len room)."""
    buffer = io.BytesIO()
    with tarfile.open(fileobj=buffer, mode="w", format=tarfile.USTAR_FORMAT) as tar:
        for name, data in members:
            info = tarfile.TarInfo(name)
            info.size = len(data)
            info.mode = 0o644
            tar.addfile(info, io.BytesIO(data))
        end = tar.offset
    return buffer.getvalue()[:end] + bytes(1024)


def png_bytes(array):
    buffer = io.BytesIO()
    Image.fromarray(array).save(buffer, format="PNG")
    return buffer.getvalue()


def label_cells(data, spec):
    """A label file's cells as integers, [rows, cols] (C order)."""
    if data[:4] == b"\x89PNG":
        return np.array(Image.open(io.BytesIO(data)), dtype=np.uint64)
    with tempfile.TemporaryFile() as f:
        f.write(data)
        f.seek(0)
        return np.load(f).astype(np.uint64)


def fuse_seeds(run, nu, tmp):
    """fuse_inputs: three outputs of the generator (a v1 camera output cropped to 4 x 5, a v2
    ego view with PNG labels, a v2 lidar view of 16 layers with .npy labels);
    their labels.json go to fuzz/data/fuse/<name>/, their shards (sample JSON
    without the per-camera list) and predictions made from their labels are
    the seeds. Byte 0 picks the output, byte 1 the mode (fuse_inputs_fuzzer.cc)."""
    lss = json.loads((FUZZ.parent / "layersets" / "nuscenes-lss.json").read_text())
    lss["name"] = "fuzz-16-layers"
    lss["layers"] = [dict(layer, name=f"{layer['name']}_{i}") for i in range(3) for layer in lss["layers"]][:16]
    layer_set = tmp / "layers-16.json"
    layer_set.write_text(json.dumps(lss))
    small = ["--extent", "-2,2,-2.5,2.5", "--resolution", 1]
    outputs = {"camera-v1-png": ["--cameras", "CAM_FRONT"],
               "ego-v2-png": ["--view", "ego", *small],
               "lidar-v2-npy": ["--view", "lidar", *small, "--classes", layer_set]}
    shutil.rmtree(FUSE_DATA, ignore_errors=True)
    for index, (name, options) in enumerate(outputs.items()):
        out = tmp / f"fuse-{name}"
        run("generate", "nuscenes", "--dataroot", nu, "--version", "v1.0-mini", "--out", out,
            *options, "--format", "shards", "--quiet", "--jobs", 1)
        (FUSE_DATA / name).mkdir(parents=True)
        spec = json.loads((out / "labels.json").read_text())
        layers = [entry["name"] for entry in spec.get("layers", spec.get("classes"))]
        with tarfile.open(next((out / "shards").glob("*.tar"))) as tar:
            members = [(m.name, tar.extractfile(m).read()) for m in tar.getmembers()]
        if "grid" in spec:
            # The v1 camera grid (196 x 200) cropped to its nearest 4 x 5
            # cells: a full one costs each execution ~40 k cells x 14 layers.
            crop = lambda grid: grid.update(rows=4, cols=5, x_max_m=grid["x_min_m"] + 5 * grid["resolution_m"],
                                            z_max_m=grid["z_min_m"] + 4 * grid["resolution_m"])
            crop(spec["grid"])
            cropped = []
            for member, data in members:
                if member.endswith(".json"):
                    record = json.loads(data)
                    crop(record["grid"])
                    data = json.dumps(record, separators=(",", ":")).encode()
                else:
                    data = png_bytes(np.array(Image.open(io.BytesIO(data)), dtype=np.uint16)[:4, :5])
                cropped.append((member, data))
            members = cropped
        (FUSE_DATA / name / "labels.json").write_text(json.dumps(spec, indent=2) + "\n")
        trimmed = []
        for member, data in members:
            if member.endswith(".json"):
                record = json.loads(data)
                record.pop("cameras", None)
                data = json.dumps(record, separators=(",", ":")).encode()
            trimmed.append((member, data))
        shard = small_tar(trimmed)
        seed("fuse_inputs", f"{name}-labels", bytes([index, 0]) + shard)
        seed("fuse_inputs", f"{name}-labels-at-location", bytes([index, 0x10]) + shard)
        # Predictions from the first label: scores 0.9 where a layer's bit is
        # set, 0.1 elsewhere; files by bits 2-4 of the mode byte (mode 2 + 4 * pick).
        key, label = next((m.split(".")[0], d) for m, d in members if ".labels." in m)
        cells = label_cells(label, spec)
        planes = np.stack([(cells >> bit) & 1 for bit in range(len(layers))]).astype(np.float32) * 0.8 + 0.1
        seed("fuse_inputs", f"{name}-pred-npy-f16", bytes([index, 2]) + npy_bytes(planes.astype(np.float16)))
        seed("fuse_inputs", f"{name}-pred-binary", bytes([index, 2 + 4 * (1 if label[:4] == b"\x89PNG" else 3)]) + label)
        layer0 = (((cells & 1) * 255).astype(np.uint8))
        seed("fuse_inputs", f"{name}-pred-layer-png", bytes([index, 2 + 4 * 4]) + png_bytes(layer0))
        if index > 0:
            seed("fuse_inputs", f"{name}-pred-tar", bytes([index, 1]) + small_tar(
                [(f"{key}.npy", npy_bytes(planes)), (f"{key}.pred.json", b"{}")]))


def png_chunks(data):
    """A PNG as label_png_chunks reads it: per chunk its type, a 2-byte length
    and its data (the harness adds lengths, CRCs and the signature)."""
    out, at = b"", 8
    while at + 12 <= len(data):
        length = int.from_bytes(data[at:at + 4], "big")
        out += data[at + 4:at + 8] + length.to_bytes(2, "big") + data[at + 8:at + 8 + length]
        at += 12 + length
    return out


def chunk(kind, data):
    return kind + len(data).to_bytes(2, "big") + data


def ihdr(width, height, depth, interlace=0):
    return chunk(b"IHDR", width.to_bytes(4, "big") + height.to_bytes(4, "big") + bytes([depth, 0, 0, 0, interlace]))


def filtered_rows(image, filters):
    """PNG filtering of an 8- or 16-bit grey image, row y with filters[y % len]."""
    bpp = image.dtype.itemsize
    rows = [row.astype(">u2").tobytes() if bpp == 2 else row.tobytes() for row in image]
    out, previous = b"", bytes(len(rows[0]))
    for y, row in enumerate(rows):
        kind = filters[y % len(filters)]
        line = bytearray()
        for i, value in enumerate(row):
            a = row[i - bpp] if i >= bpp else 0
            b = previous[i]
            c = previous[i - bpp] if i >= bpp else 0
            p = a + b - c
            paeth = min((abs(p - a), 0, a), (abs(p - b), 1, b), (abs(p - c), 2, c))[2]
            predicted = [0, a, b, (a + b) // 2, paeth][kind]
            line.append((value - predicted) % 256)
        out += bytes([kind]) + bytes(line)
        previous = row
    return out


def adam7_rows(image):
    """The raw (filter 0) data of an Adam7-interlaced 8-bit grey image."""
    passes = [(0, 0, 8, 8), (4, 0, 8, 8), (0, 4, 4, 8), (2, 0, 4, 4), (0, 2, 2, 4), (1, 0, 2, 2), (0, 1, 1, 2)]
    out = b""
    for x0, y0, dx, dy in passes:
        sub = image[y0::dy, x0::dx]
        if sub.size:
            out += b"".join(b"\x00" + row.tobytes() for row in sub)
    return out


def png_chunks_seeds(label):
    """label_png_chunks: byte 0 options, byte 1 a chunk index, then chunks
    (label_png_chunks_fuzzer.cc); zRAW chunks are raw rows the harness deflates."""
    seed("label_png_chunks", "label-16bit", b"\x00\x00" + png_chunks(label))
    cells = np.array(Image.open(io.BytesIO(label)), dtype=np.uint16)[:12, :20]
    grey = ((cells & 0xff) * 37 % 256).astype(np.uint8)
    # Window 2^9 (data[0] & 7 == 0), level 6, 2 IDAT chunks.
    zraw = lambda raw, window=0: chunk(b"zRAW", bytes([window | 6 << 3, 1]) + raw)
    seed("label_png_chunks", "grey8-every-filter",
         b"\x03\x00" + ihdr(20, 12, 8) + zraw(filtered_rows(grey, [0, 1, 2, 3, 4])) + chunk(b"IEND", b""))
    seed("label_png_chunks", "grey8-paeth-16-lanes-eval",
         b"\x9f\x20" + ihdr(20, 12, 8) + zraw(filtered_rows(grey, [4, 3])) + chunk(b"IEND", b""))
    seed("label_png_chunks", "grey16-every-filter",
         b"\x00\x00" + ihdr(20, 12, 16) + zraw(filtered_rows(cells, [4, 3, 2, 1, 0]), 6) + chunk(b"IEND", b""))
    seed("label_png_chunks", "grey8-adam7",
         b"\x80\x00" + ihdr(20, 12, 8, interlace=1) + zraw(adam7_rows(grey), 6) + chunk(b"IEND", b""))
    seed("label_png_chunks", "grey8-pil", b"\x81\x10" + png_chunks(png_bytes(grey)))


def main():
    bevforge = Path(sys.argv[1]).resolve()
    WANTED.update(sys.argv[2:])
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        run = lambda *args: subprocess.run([str(bevforge), *map(str, args)], check=True,
                                           stdout=subprocess.DEVNULL)
        run("synth", "nuscenes", tmp / "nu", "--scenes", 1, "--samples", 2, "--points", 200)
        run("synth", "argoverse", tmp / "av", "--logs", 1, "--frames", 2)
        for target in WANTED:
            shutil.rmtree(CORPUS / target, ignore_errors=True)
        if not WANTED:
            shutil.rmtree(CORPUS, ignore_errors=True)

        # nuScenes: the base dataroot, and each table as a seed.
        tables = trim_nuscenes_tables(tmp / "nu" / "v1.0-mini")
        if not WANTED or "nuscenes_tables" in WANTED:
            shutil.rmtree(NUSCENES_BASE.parent, ignore_errors=True)
            NUSCENES_BASE.mkdir(parents=True)
            for name, records in tables.items():
                (NUSCENES_BASE / f"{name}.json").write_text(dump(records))
        for name, records in tables.items():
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
        png_chunks_seeds(label.read_bytes())
        seed("labels_json", "labels", (out / "labels.json").read_bytes())
        shards = out / "shards"
        tar = sorted(shards.glob("*.tar"))[0]
        seed("tar_shard", "shard-2-samples", tar.read_bytes())
        seed("shard_index", "index", (shards / "index.json").read_bytes())
        seed("shard_manifest", "manifest", (shards / "manifest.json").read_bytes())
        if not WANTED or "fuse_inputs" in WANTED:
            fuse_seeds(run, tmp / "nu", tmp)
    total = sum(p.stat().st_size for p in FUZZ.rglob("*") if p.is_file()
                and (CORPUS in p.parents or NUSCENES_BASE in p.parents))
    print(f"make_seeds: {sum(1 for _ in CORPUS.rglob('*') if _.is_file())} seeds, {total} bytes")


if __name__ == "__main__":
    main()
