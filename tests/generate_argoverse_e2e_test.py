"""End to end on `bevforge synth argoverse` data: one label per sweep and ring
camera with an image within half a frame interval, in the reference's layout;
--jobs 1 and --jobs 2 give identical bytes; kill -9 then rerun equals one
uninterrupted run; a corrupt PLY fails naming the file, --keep-going goes on."""
import json
import pathlib
import shutil
import sys
import tempfile

from PIL import Image

from e2e_common import assert_pngs_complete, kill_after, run, tree_digest

RING = ["ring_front_center", "ring_front_left", "ring_front_right", "ring_rear_left",
        "ring_rear_right", "ring_side_left", "ring_side_right"]
HALF_FRAME_NS = 1_000_000_000 // 60


def generate(root, out, *extra, check=True):
    return run("generate", "argoverse", "--root", root, "--splits", "train1,val", "--out", out,
               "--quiet", *extra, check=check)


def expected_labels(root):
    """Label paths computed from the file names alone, independently of the reader."""
    paths = []
    for log_dir in sorted(p for split in ("train1", "val") for p in (root / split).glob("*")):
        sweeps = sorted(int(p.stem[3:]) for p in (log_dir / "lidar").glob("PC_*.ply"))
        for camera in RING:
            images = sorted(int(p.stem[len(camera) + 1:]) for p in (log_dir / camera).glob("*.jpg"))
            for ts in sweeps:
                best = min(images, key=lambda t: (abs(t - ts), t)) if images else None
                if best is not None and abs(best - ts) <= HALF_FRAME_NS:
                    paths.append(f"{log_dir.parent.name}/{log_dir.name}/{camera}/{camera}_{best}.png")
    return sorted(paths)


def main():
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="bevforge-argo-e2e-"))
    try:
        data = tmp / "argoverse"
        run("synth", "argoverse", data, "--logs", 2, "--frames", 6, "--seed", 5)
        expected = expected_labels(data)
        assert len(expected) > 6 * 7, len(expected)

        one = tmp / "jobs1"
        generate(data, one, "--jobs", 1)
        written = sorted(str(p.relative_to(one)) for p in one.rglob("*.png"))
        assert written == expected, (len(written), len(expected))
        img = Image.open(one / written[0])
        assert img.size == (200, 196), img.size
        meta = json.loads((one / "labels.json").read_text())
        assert meta["dataset"] == "argoverse" and meta["invalid_bit"] == 8
        assert [c["name"] for c in meta["classes"]][:2] == ["drivable_area", "vehicle"]

        two = tmp / "jobs2"
        generate(data, two, "--jobs", 2)
        assert tree_digest(one) == tree_digest(two), "--jobs 1 and --jobs 2 differ"

        compat = tmp / "compat"
        generate(data, compat, "--jobs", 2, "--compat", "roddick")
        assert tree_digest(compat) != tree_digest(one)

        killed = tmp / "killed"
        kill_after(["generate", "argoverse", "--root", data, "--splits", "train1,val",
                    "--out", killed, "--quiet", "--jobs", "2"], 0.3)
        assert_pngs_complete(killed)
        generate(data, killed, "--jobs", 2)
        assert tree_digest(killed) == tree_digest(one), "resume after kill differs"

        # A PLY cut short: the error names the file; --keep-going labels the rest.
        broken = tmp / "broken"
        shutil.copytree(data, broken)
        ply = sorted(broken.glob("train1/*/lidar/PC_*.ply"))[2]
        ply.write_bytes(ply.read_bytes()[: ply.stat().st_size // 2])
        failed = generate(broken, tmp / "out-broken", check=False)
        assert failed.returncode != 0 and ply.name in failed.stdout + failed.stderr, failed.stderr
        kept = generate(broken, tmp / "out-keep", "--keep-going", check=False)
        assert kept.returncode == 3, kept.returncode
        failures = json.loads((tmp / "out-keep" / "failures.json").read_text())
        assert len(failures) == 1 and ply.name in failures[0]["error"], failures
        print("generate argoverse end to end: ok")
        return 0
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
