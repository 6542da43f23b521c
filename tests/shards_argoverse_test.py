"""Shards on synthetic Argoverse: keys are <log>_<camera>_<image timestamp>,
each <key>.labels.png holds the bytes of the PNG layout's
<split>/<log>/<camera>/<camera>_<ts>.png, <key>.json validates against the
schema, and two partitions (whole logs) merge into the single run's samples."""
import json
import os
import pathlib
import shutil
import subprocess
import sys
import tarfile
import tempfile

import jsonschema

BINARY = os.environ["BEV_BINARY"]
ROOT = pathlib.Path(__file__).resolve().parent.parent


def run(*args):
    proc = subprocess.run([BINARY, *map(str, args)], capture_output=True, text=True)
    if proc.returncode != 0:
        raise AssertionError(f"{args} exited {proc.returncode}\n{proc.stdout}\n{proc.stderr}")
    return proc


def samples(out):
    found = {}
    for entry in json.loads((out / "shards/index.json").read_text())["shardlist"]:
        with tarfile.open(out / "shards" / entry["url"]) as tar:
            for m in tar.getmembers():
                key, _, suffix = m.name.partition(".")
                found.setdefault(key, {})[suffix] = tar.extractfile(m).read()
    order = [s["key"] for s in json.loads((out / "shards/manifest.json").read_text())["samples"]]
    return found, order


def main():
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="bevforge-argo-shards-"))
    try:
        data = tmp / "argoverse"
        run("synth", "argoverse", data, "--logs", 2, "--frames", 3, "--seed", 4, "--splits", "train1")
        generate = ["generate", "argoverse", "--root", data, "--splits", "train1", "--quiet", "--jobs", 2]
        single = tmp / "single"
        run(*generate, "--out", single, "--format", "png,shards", "--shard-samples", 8)
        schema = json.loads((ROOT / "schemas/sample-metadata.schema.json").read_text())
        found, order = samples(single)
        pngs = sorted(single.glob("train1/*/*/*.png"))
        assert len(found) == len(pngs) > 0, (len(found), len(pngs))
        for key in order:
            meta = json.loads(found[key]["json"])
            jsonschema.validate(meta, schema)
            assert meta["dataset"] == "argoverse" and meta["timestamp_unit"] == "ns"
            camera, log, ts = meta["camera"], meta["group"], meta["timestamp"]
            assert key == f"{log}_{camera}_{ts}", key
            png = single / "train1" / log / camera / f"{camera}_{ts}.png"
            assert found[key]["labels.png"] == png.read_bytes(), key
            assert (data / meta["image_path"]).is_file(), meta["image_path"]
        parts = [tmp / f"p{i}" for i in range(2)]
        for i, part in enumerate(parts):
            run(*generate, "--out", part, "--format", "shards", "--partition", f"{i}/2")
        run("merge", tmp / "merged", *parts)
        merged, merged_order = samples(tmp / "merged")
        assert merged_order == order and merged == found
        print(f"argoverse shards: ok ({len(order)} samples)")
        return 0
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
