#!/usr/bin/python3
"""Times `bevforge fuse` and reports its peak memory (the child's max RSS):

1. a 40-sample synthetic nuScenes scene: its 240 camera labels (--location) and
   its 40 ego labels (--preset lss), each fused into one map at 0.25 m;
2. with --city-km K (default 2): a K km x K km "city" built from those ego
   labels, re-posed on an 80 m lattice (each 100 m label overlaps its
   neighbours), written as a bevforge shard output, fused at 0.25 m: every
   layer of a (K / 0.25 m)^2-cell map (64 M cells per layer at 2 km).

  scripts/bench_fuse.py --bevforge build/tools/bevforge [--city-km 2] [--keep DIR]
"""
import argparse
import copy
import hashlib
import io
import json
import os
import pathlib
import shutil
import subprocess
import sys
import tarfile
import tempfile
import time


def timed(cmd):
    start = time.monotonic()
    proc = subprocess.Popen([str(c) for c in cmd], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.monotonic() - start
    out, err = proc.stdout.read(), proc.stderr.read()
    if os.waitstatus_to_exitcode(status) != 0:
        sys.exit(f"{cmd} failed:\n{out}\n{err}")
    return wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024, out


def run(cmd):
    subprocess.run([str(c) for c in cmd], check=True, stdout=subprocess.DEVNULL)


def tar_bytes(name, data):
    info = tarfile.TarInfo(name)
    info.size = len(data)
    return info, io.BytesIO(data)


def make_city(ego_dir, city_dir, km, spacing_m=80.0):
    """A shard output of ego labels on a lattice covering km x km."""
    manifest = json.loads((ego_dir / "shards" / "manifest.json").read_text())
    samples = []
    with tarfile.open(ego_dir / "shards" / manifest["shards"][0]["url"]) as tar:
        members = {m.name: tar.extractfile(m).read() for m in tar.getmembers()}
    keys = [s["key"] for s in manifest["samples"]]
    for key in keys:
        samples.append((json.loads(members[f"{key}.json"]), members[f"{key}.labels.png"]))
    n = int(km * 1000 / spacing_m) + 1
    (city_dir / "shards").mkdir(parents=True)
    shutil.copy(ego_dir / "labels.json", city_dir / "labels.json")
    tar_path = city_dir / "shards" / "all-000000.tar"
    out_samples = []
    ts0 = samples[0][0]["timestamp"]
    with tarfile.open(tar_path, "w", format=tarfile.USTAR_FORMAT) as tar:
        for i in range(n * n):
            record, label = samples[i % len(samples)]
            record = copy.deepcopy(record)
            x, y = (i % n) * spacing_m, (i // n) * spacing_m
            key = hashlib.md5(f"city{i}".encode()).hexdigest()
            record.update(key=key, sample_token=key, group="city", timestamp=ts0 + i * 500000)
            for m in ("world_from_view", "world_from_ego"):
                record[m][0][3], record[m][1][3] = x, y
            for name, data in ((f"{key}.json", json.dumps(record).encode()), (f"{key}.labels.png", label)):
                tar.addfile(*tar_bytes(name, data))
            out_samples.append({"key": key, "shard": "all-000000.tar", "group_index": 0})
    data = tar_path.read_bytes()
    manifest.update(groups=[{"name": "city", "index": 0}], expected_samples=len(out_samples),
                    samples=out_samples,
                    shards=[{"url": "all-000000.tar", "nsamples": len(out_samples), "filesize": len(data),
                             "md5sum": hashlib.md5(data).hexdigest()}])
    (city_dir / "shards" / "manifest.json").write_text(json.dumps(manifest, indent=1))
    index = json.loads((ego_dir / "shards" / "index.json").read_text())
    index["shardlist"] = manifest["shards"]
    (city_dir / "shards" / "index.json").write_text(json.dumps(index, indent=1))
    return n * n, (n - 1) * spacing_m + 100


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bevforge", default="build/tools/bevforge")
    ap.add_argument("--city-km", type=float, default=2.0)
    ap.add_argument("--keep", help="work here and keep it (default: a temp dir)")
    args = ap.parse_args()
    work = pathlib.Path(args.keep or tempfile.mkdtemp(prefix="bench_fuse_"))
    work.mkdir(parents=True, exist_ok=True)
    b = args.bevforge
    ds = work / "ds"
    if not ds.exists():
        run([b, "synth", "nuscenes", ds, "--scenes", 1, "--samples", 40, "--seed", 7])
        run([b, "generate", "nuscenes", "--dataroot", ds, "--version", "v1.0-mini", "--out", work / "cam",
             "--format", "shards", "--quiet"])
        run([b, "generate", "nuscenes", "--dataroot", ds, "--version", "v1.0-mini", "--out", work / "ego",
             "--preset", "lss", "--format", "shards", "--quiet"])
    print("what | labels | map | wall s | CPU s | peak RSS MB")
    for what, labels, extra in (("40-sample scene, camera labels", "cam", ["--location", "boston-seaport"]),
                                ("40-sample scene, ego labels (lss)", "ego", [])):
        out = work / f"map-{labels}"
        shutil.rmtree(out, ignore_errors=True)
        wall, cpu, rss, stdout = timed([b, "fuse", "--labels", work / labels, "--out", out, "--quiet", *extra])
        doc = json.loads((out / "fuse.json").read_text())["maps"][0]
        print(f"{what} | {doc['labels']} | {doc['width']}x{doc['height']} | {wall:.2f} | {cpu:.2f} | {rss:.0f}")
    if args.city_km > 0:
        city = work / "city"
        shutil.rmtree(city, ignore_errors=True)
        count, side = make_city(work / "ego", city, args.city_km)
        out = work / "map-city"
        shutil.rmtree(out, ignore_errors=True)
        wall, cpu, rss, stdout = timed([b, "fuse", "--labels", city, "--out", out, "--quiet"])
        doc = json.loads((out / "fuse.json").read_text())["maps"][0]
        size = (out / "city.tif").stat().st_size / 1e6
        print(f"{side / 1000:.2f} km city, ego labels, all 6 layers | {doc['labels']} | "
              f"{doc['width']}x{doc['height']} ({doc['width'] * doc['height'] / 1e6:.0f} M cells) | "
              f"{wall:.2f} | {cpu:.2f} | {rss:.0f}  (COG {size:.0f} MB)")
    if not args.keep:
        shutil.rmtree(work)
    return 0


if __name__ == "__main__":
    sys.exit(main())
