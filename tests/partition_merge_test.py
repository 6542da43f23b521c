"""`generate --partition I/N` + `bevforge merge`: N partitions hold whole
scenes, merge into exactly the samples of one run, with the same member bytes
per key and the same order; merge fails, naming the partition or key, on a gap
or a duplicate."""
import json
import pathlib
import shutil
import sys
import tempfile

from e2e_common import members_by_key, run

VERSION = "v1.0-mini"


def generate(data, out, *extra):
    return run("generate", "nuscenes", "--dataroot", data, "--version", VERSION, "--out", out,
               "--quiet", "--jobs", 2, "--format", "shards", "--shard-samples", 5, *extra)


def main():
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="bevforge-partition-"))
    try:
        data = tmp / "nuscenes"
        run("synth", "nuscenes", data, "--scenes", 3, "--samples", 2, "--seed", 3, "--version", VERSION)
        single = tmp / "single"
        generate(data, single)
        whole, whole_order, whole_manifest = members_by_key(single)
        assert len(whole) == 36, len(whole)

        for n in (2, 3):
            parts = [tmp / f"n{n}-p{i}" for i in range(n)]
            for i, part in enumerate(parts):
                generate(data, part, "--partition", f"{i}/{n}")
                manifest = json.loads((part / "shards/manifest.json").read_text())
                assert manifest["partition"]["index"] == i and manifest["partition"]["count"] == n
                assert all(u["url"].startswith(f"all-p{i}-") for u in manifest["shards"]), manifest["shards"]
            # Whole scenes: no scene in two partitions, every scene in one.
            names = [g["name"] for p in parts for g in json.loads((p / "shards/manifest.json").read_text())["groups"]]
            assert sorted(names) == sorted(g["name"] for g in whole_manifest["groups"]), names
            merged = tmp / f"merged-{n}"
            run("merge", merged, *reversed(parts))
            found, order, _ = members_by_key(merged)
            assert order == whole_order, f"N={n}: merged order differs from one run"
            assert found.keys() == whole.keys()
            for key in whole:
                assert found[key] == whole[key], f"N={n}: member bytes differ for {key}"

        # Gaps and duplicates fail loudly.
        gap = run("merge", tmp / "bad1", tmp / "n3-p0", tmp / "n3-p2", check=False)
        assert gap.returncode == 2 and "partition 1 of 3 not given" in gap.stderr, gap.stderr
        dup = run("merge", tmp / "bad2", tmp / "n2-p0", tmp / "n2-p1", tmp / "n2-p1", check=False)
        assert dup.returncode == 2 and "given twice" in dup.stderr, dup.stderr
        mixed = run("merge", tmp / "bad3", tmp / "n2-p0", tmp / "n3-p1", check=False)
        assert mixed.returncode == 2 and "partitions" in mixed.stderr, mixed.stderr
        # A key claimed twice: a one-partition run holds every key of partition 0 of 2.
        twice = tmp / "twice"
        shutil.copytree(tmp / "n2-p1", twice)
        m = json.loads((twice / "shards/manifest.json").read_text())
        stolen = json.loads((tmp / "n2-p0/shards/manifest.json").read_text())["samples"][0]["key"]
        m["samples"][0]["key"] = stolen
        (twice / "shards/manifest.json").write_text(json.dumps(m))
        key_dup = run("merge", tmp / "bad4", tmp / "n2-p0", twice, check=False)
        assert key_dup.returncode == 2 and f"key '{stolen}' duplicated" in key_dup.stderr, key_dup.stderr
        print("partition/merge e2e: ok")
        return 0
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
