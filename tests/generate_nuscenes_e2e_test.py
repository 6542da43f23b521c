"""End to end on `bevforge synth nuscenes` data: the labels exist for every
camera keyframe, --jobs 1 and --jobs 2 give identical bytes, kill -9 then rerun
gives the same result as one uninterrupted run, a rerun over finished work only
verifies, and bad inputs fail with errors naming the file."""
import json
import pathlib
import shutil
import sys
import tempfile

from PIL import Image

from e2e_common import assert_pngs_complete, kill_after, run, tree_digest

VERSION = "v1.0-mini"


def generate(dataroot, out, *extra, check=True):
    return run("generate", "nuscenes", "--dataroot", dataroot, "--version", VERSION,
               "--out", out, "--quiet", *extra, check=check)


def main():
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="bevforge-e2e-"))
    try:
        data = tmp / "nuscenes"
        run("synth", "nuscenes", data, "--scenes", 2, "--samples", 8, "--seed", 11,
            "--version", VERSION)
        sample_data = json.loads((data / VERSION / "sample_data.json").read_text())
        sensors = {s["token"]: s for s in json.loads((data / VERSION / "sensor.json").read_text())}
        calib = {c["token"]: c for c in json.loads((data / VERSION / "calibrated_sensor.json").read_text())}
        camera_keyframes = sorted(
            r["token"] for r in sample_data
            if r["is_key_frame"] and sensors[calib[r["calibrated_sensor_token"]]["sensor_token"]]["modality"] == "camera")
        assert len(camera_keyframes) == 2 * 8 * 6, len(camera_keyframes)

        # Every camera keyframe gets a 200x196 16-bit label.
        one = tmp / "jobs1"
        generate(data, one, "--jobs", 1)
        pngs = sorted(p.stem for p in one.glob("*.png"))
        assert pngs == camera_keyframes, (len(pngs), len(camera_keyframes))
        for token in pngs[:12]:
            img = Image.open(one / f"{token}.png")
            assert img.size == (200, 196) and img.mode in ("I;16", "I;16B", "I"), (img.size, img.mode)
        meta = json.loads((one / "labels.json").read_text())
        assert meta["semantics"] == "bevforge" and meta["invalid_bit"] == 14
        assert not (one / "failures.json").exists()

        # Determinism across thread counts.
        two = tmp / "jobs2"
        generate(data, two, "--jobs", 2)
        assert tree_digest(one) == tree_digest(two), "--jobs 1 and --jobs 2 differ"

        # Compat mode differs (concave polygons, corners, bins) and says so.
        compat = tmp / "compat"
        generate(data, compat, "--jobs", 2, "--compat", "roddick")
        assert json.loads((compat / "labels.json").read_text())["semantics"] == "roddick"
        assert tree_digest(compat) != tree_digest(one)

        # kill -9 in the middle, then the same command again.
        killed = tmp / "killed"
        for delay in (0.15, 0.4):
            shutil.rmtree(killed, ignore_errors=True)
            kill_after(["generate", "nuscenes", "--dataroot", data, "--version", VERSION,
                        "--out", killed, "--quiet", "--jobs", "2"], delay)
            assert_pngs_complete(killed)
            generate(data, killed, "--jobs", 2)
            assert tree_digest(killed) == tree_digest(one), f"resume after kill at {delay}s differs"

        # A rerun over finished work verifies and skips.
        again = generate(data, one, "--jobs", 2)
        assert "labels written:     0" in again.stdout, again.stdout
        assert f"labels already done (verified, skipped): {len(camera_keyframes)}" in again.stdout
        assert tree_digest(one) == tree_digest(two)

        # Different options into the same directory are refused, nothing touched.
        before = tree_digest(one)
        clash = generate(data, one, "--compat", "roddick", check=False)
        assert clash.returncode == 2 and "labels.json" in clash.stderr, clash.stderr
        assert tree_digest(one) == before

        # A missing .pcd.bin: an error naming it; --keep-going finishes the rest.
        broken = tmp / "broken"
        shutil.copytree(data, broken, symlinks=True)
        lidar = sorted((broken / "samples" / "LIDAR_TOP").glob("*.pcd.bin"))[3]
        lidar.unlink()
        failed = generate(broken, tmp / "out-broken", check=False)
        assert failed.returncode != 0
        assert lidar.name in failed.stdout + failed.stderr, failed.stdout + failed.stderr
        kept = generate(broken, tmp / "out-keep", "--keep-going", check=False)
        assert kept.returncode == 3, kept.returncode
        failures = json.loads((tmp / "out-keep" / "failures.json").read_text())
        assert len(failures) == 1 and lidar.name in failures[0]["error"], failures
        assert len(list((tmp / "out-keep").glob("*.png"))) == len(camera_keyframes) - 6

        # A dangling token in a table stops the run with file, record and field.
        dangling = tmp / "dangling"
        shutil.copytree(data, dangling, symlinks=True)
        table = dangling / VERSION / "sample_annotation.json"
        records = json.loads(table.read_text())
        records[5]["instance_token"] = "f" * 32
        table.write_text(json.dumps(records, indent=0))
        bad = generate(dangling, tmp / "out-dangling", check=False)
        assert bad.returncode == 2, bad.returncode
        assert "sample_annotation.json" in bad.stderr and "instance_token" in bad.stderr, bad.stderr

        # An unknown scene in a list names its line.
        scenes = tmp / "scenes.txt"
        scenes.write_text("scene-0001\nscene-9999\n")
        listed = generate(data, tmp / "out-list", "--scenes", scenes, check=False)
        assert listed.returncode == 2 and "line 2" in listed.stderr and "scene-9999" in listed.stderr, \
            listed.stderr
        print("generate nuscenes end to end: ok")
        return 0
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
