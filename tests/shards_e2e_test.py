"""`generate --format png,shards` end to end on synthetic nuScenes: the tars are
valid for GNU tar and Python's tarfile, deterministic (mtime 0, uid/gid 0,
mode 0644), hold exactly the PNG layout's bytes and the camera JPEGs, the wids
index and the manifest match the files (md5, size, counts), every JSON member
and the manifest validate against schemas/, shards close at the sample count and
the byte limit, --jobs 1 and --jobs 2 give identical shards, a rerun keeps
finished shards, and kill -9 then rerun equals one uninterrupted run."""
import hashlib
import json
import os
import pathlib
import shutil
import subprocess
import sys
import tarfile
import tempfile

import jsonschema

from e2e_common import kill_after, run

BINARY = os.environ["BEV_BINARY"]
VERSION = "v1.0-mini"
ROOT = pathlib.Path(__file__).resolve().parent.parent


def generate(dataroot, out, *extra, check=True):
    return run("generate", "nuscenes", "--dataroot", dataroot, "--version", VERSION,
               "--out", out, "--quiet", *extra, check=check)


def shard_digest(out):
    return {p.name: hashlib.md5(p.read_bytes()).hexdigest()
            for p in sorted((out / "shards").glob("*"))}


def main():
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="bevforge-shards-"))
    try:
        data = tmp / "nuscenes"
        run("synth", "nuscenes", data, "--scenes", 2, "--samples", 4, "--seed", 5,
            "--version", VERSION)
        out = tmp / "out"
        generate(data, out, "--jobs", 2, "--format", "png,shards", "--shard-samples", 10,
                 "--embed-images")
        shards_dir = out / "shards"
        index = json.loads((shards_dir / "index.json").read_text())
        manifest = json.loads((shards_dir / "manifest.json").read_text())
        assert index["__kind__"] == "wids-shard-index-v1" and index["wids_version"] == 1, index
        sample_schema = json.loads((ROOT / "schemas/sample-metadata.schema.json").read_text())
        manifest_schema = json.loads((ROOT / "schemas/shard-manifest.schema.json").read_text())
        jsonschema.validate(manifest, manifest_schema)
        assert manifest["complete"] and not manifest["missing"], manifest["missing"]

        # 2 scenes x 4 keyframes x 6 cameras, 10 per shard -> 10, 10, 10, 10, 8.
        pngs = sorted(out.glob("*.png"))
        assert len(pngs) == 48, len(pngs)
        assert [s["nsamples"] for s in index["shardlist"]] == [10, 10, 10, 10, 8], index
        assert [s["url"] for s in index["shardlist"]] == [f"all-{i:06d}.tar" for i in range(5)]
        assert index["shardlist"] == manifest["shards"]

        keys_in_order = []
        for entry in index["shardlist"]:
            path = shards_dir / entry["url"]
            raw = path.read_bytes()
            assert len(raw) == entry["filesize"], (entry, len(raw))
            assert hashlib.md5(raw).hexdigest() == entry["md5sum"], entry
            # GNU tar agrees on the listing and the fixed metadata.
            listing = subprocess.run(["tar", "--numeric-owner", "--full-time", "-tvf", str(path)],
                                     env={**os.environ, "TZ": "UTC"},
                                     capture_output=True, text=True, check=True)
            assert listing.stderr == "", listing.stderr
            lines = listing.stdout.splitlines()
            assert len(lines) == 3 * entry["nsamples"], lines
            for line in lines:
                mode, owner, _size, date, clock, _name = line.split()
                assert mode == "-rw-r--r--" and owner == "0/0", line
                assert (date, clock) == ("1970-01-01", "00:00:00"), line
            with tarfile.open(path, "r:") as tar:
                members = tar.getmembers()
                names = [m.name for m in members]
                for m in members:
                    assert m.isfile() and m.mtime == 0 and m.uid == 0 and m.gid == 0, m
                    assert m.mode == 0o644 and m.uname == "" and m.gname == "", m
                # Members of a sample are adjacent: labels.png, json, jpg.
                for i in range(0, len(names), 3):
                    key = names[i].split(".")[0]
                    assert names[i:i + 3] == [f"{key}.labels.png", f"{key}.json", f"{key}.jpg"], names[i:i + 3]
                    keys_in_order.append(key)
                    label = tar.extractfile(names[i]).read()
                    assert label == (out / f"{key}.png").read_bytes(), key
                    meta = json.loads(tar.extractfile(names[i + 1]).read())
                    jsonschema.validate(meta, sample_schema)
                    assert meta["key"] == key and meta["sample_data_token"] == key
                    assert meta["dataset"] == "nuscenes" and meta["dataset_version"] == VERSION
                    assert tar.extractfile(names[i + 2]).read() == (data / meta["image_path"]).read_bytes()
        assert keys_in_order == [s["key"] for s in manifest["samples"]]
        assert sorted(keys_in_order) == sorted(p.stem for p in pngs)

        # Work order: scenes as in scene.json, keyframes in time, cameras in the reference order.
        tables = {n: json.loads((data / VERSION / f"{n}.json").read_text())
                  for n in ("scene", "sample", "sample_data", "calibrated_sensor", "sensor")}
        channel = {c["token"]: {s["token"]: s for s in tables["sensor"]}[c["sensor_token"]]["channel"]
                   for c in tables["calibrated_sensor"]}
        order = ["CAM_FRONT", "CAM_FRONT_LEFT", "CAM_FRONT_RIGHT", "CAM_BACK_LEFT", "CAM_BACK_RIGHT", "CAM_BACK"]
        samples = {s["token"]: s for s in tables["sample"]}
        expected = []
        for scene in tables["scene"]:
            token = scene["first_sample_token"]
            while token:
                cams = {channel[d["calibrated_sensor_token"]]: d["token"] for d in tables["sample_data"]
                        if d["sample_token"] == token and d["is_key_frame"]
                        and channel[d["calibrated_sensor_token"]] in order}
                expected += [cams[c] for c in order]
                token = samples[token]["next"]
        assert keys_in_order == expected, "shard order is not scene x keyframe x camera order"

        # The intrinsics and poses in <key>.json are the tables' own.
        calib = {c["token"]: c for c in tables["calibrated_sensor"]}
        record = next(d for d in tables["sample_data"] if d["token"] == expected[0])
        with tarfile.open(shards_dir / "all-000000.tar") as tar:
            meta = json.loads(tar.extractfile(f"{expected[0]}.json").read())
        assert meta["intrinsics"] == calib[record["calibrated_sensor_token"]]["camera_intrinsic"]
        t = calib[record["calibrated_sensor_token"]]["translation"]
        assert all(abs(meta["ego_from_camera"][r][3] - t[r]) < 1e-12 for r in range(3)), meta["ego_from_camera"]

        # The byte limit closes shards too: each sample here is > 2 KiB, so at
        # most a handful per 40 KB shard, and no shard (of several samples) is over.
        small = tmp / "small"
        generate(data, small, "--jobs", 2, "--format", "shards", "--shard-bytes", 40000)
        small_index = json.loads((small / "shards/index.json").read_text())
        assert len(small_index["shardlist"]) > 5, small_index
        for s in small_index["shardlist"]:
            assert s["filesize"] <= 40000 or s["nsamples"] == 1, s
        assert sum(s["nsamples"] for s in small_index["shardlist"]) == 48
        assert not list(small.glob("*.png")), "--format shards wrote the PNG layout"

        # Identical at any --jobs; a rerun keeps every shard.
        one = tmp / "one"
        generate(data, one, "--jobs", 1, "--format", "png,shards", "--shard-samples", 10,
                 "--embed-images")
        assert shard_digest(one) == shard_digest(out)
        rerun = generate(data, out, "--jobs", 2, "--format", "png,shards", "--shard-samples", 10,
                         "--embed-images")
        assert "0 written, 5 kept" in rerun.stdout, rerun.stdout
        assert shard_digest(out) == shard_digest(one)

        # kill -9 at several moments, rerun, compare with one uninterrupted run;
        # without the PNG layout the shards alone are the resume record, and
        # they are the same bytes as png,shards writes.
        only = tmp / "only"
        generate(data, only, "--jobs", 2, "--format", "shards", "--shard-samples", 10,
                 "--embed-images")
        assert shard_digest(only) == shard_digest(one)
        # The shards-only delays land mid-run on this machine (open and closing shards).
        for fmt, delay in (("png,shards", 0.15), ("png,shards", 0.4), ("png,shards", 0.8),
                           ("shards", 0.05), ("shards", 0.07), ("shards", 0.09)):
            killed = tmp / f"killed-{fmt}-{delay}"
            args = ("--jobs", 2, "--format", fmt, "--shard-samples", 10, "--embed-images")
            kill_after(("generate", "nuscenes", "--dataroot", data, "--version", VERSION,
                        "--out", killed, "--quiet", *args), delay)
            generate(data, killed, *args)
            assert shard_digest(killed) == shard_digest(one), f"{fmt}: kill -9 after {delay} s"
        print("shards e2e: ok")
        return 0
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
