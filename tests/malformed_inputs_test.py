"""The malformed-input catalogue: hostile and broken inputs for every parser and
tool, each built by corrupting one copy of a small synthetic dataset (or of a
finished output). Every case asserts the exit code, that stderr names the file
(and the record / field where there is one), that no final name in a finished
OUT changed (size + sha256 of every file, for the rerun cases), that no file
outside the roots was read into or written, and for the size bombs a time
bound and an address-space bound (RLIMIT_AS; skipped for an ASan binary,
whose shadow memory needs terabytes of address space).

A case is a few lines of the CASES table: what to corrupt, the command, the
expected code and the words stderr must hold."""
import dataclasses
import hashlib
import json
import os
import pathlib
import resource
import shutil
import struct
import subprocess
import sys
import tarfile
import tempfile
import time
import zlib
from typing import Callable

BINARY = os.environ.get("BEV_BINARY", "build/tools/bevforge")
VERSION = "v1.0-mini"
CAMS = ["CAM_FRONT", "CAM_FRONT_LEFT", "CAM_FRONT_RIGHT", "CAM_BACK_LEFT", "CAM_BACK_RIGHT",
        "CAM_BACK"]
BOMB_SECONDS = 20          # a size bomb must be refused well within this
BOMB_ADDRESS_SPACE = 1 << 30  # and within this address space (the bombs took 3.1 and 8.4 GB)


def is_asan(binary):
    if "asan" in str(pathlib.Path(binary).resolve()):
        return True
    ldd = subprocess.run(["ldd", binary], capture_output=True, text=True)
    return "libasan" in ldd.stdout


ASAN = is_asan(BINARY)


def bevforge(args, timeout=60, address_space=None):
    """Runs the binary; returns (CompletedProcess, seconds)."""
    def limit():
        if address_space:
            resource.setrlimit(resource.RLIMIT_AS, (address_space, address_space))
    start = time.monotonic()
    proc = subprocess.run([BINARY, *map(str, args)], capture_output=True, timeout=timeout,
                          preexec_fn=limit if address_space and not ASAN else None)
    proc.stdout = proc.stdout.decode("utf-8", "replace")
    proc.stderr = proc.stderr.decode("utf-8", "replace")
    return proc, time.monotonic() - start


def snapshot(root):
    """path -> (size, sha256) of every final name under root (temp names excluded)."""
    root = pathlib.Path(root)
    if not root.exists():
        return {}
    return {str(p.relative_to(root)): (p.stat().st_size, hashlib.sha256(p.read_bytes()).hexdigest())
            for p in sorted(root.rglob("*")) if p.is_file() and ".bevtmp." not in p.name}


# ---- corruption helpers: never write through a hard link into the base copy ----

def write(path, data):
    path = pathlib.Path(path)
    if path.is_symlink() or path.exists():
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path)
        else:
            path.unlink()
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data if isinstance(data, bytes) else data.encode())


def edit_json(path, change):
    value = json.loads(pathlib.Path(path).read_text())
    result = change(value)
    write(path, json.dumps(value if result is None else result))


def fifo(path):
    write(path, b"")
    pathlib.Path(path).unlink()
    os.mkfifo(path)


def directory(path):
    write(path, b"")
    pathlib.Path(path).unlink()
    pathlib.Path(path).mkdir()


def symlink(path, target):
    write(path, b"")
    pathlib.Path(path).unlink()
    os.symlink(target, path)


def png_chunk(kind, data):
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def png_claiming(width, height):
    """A ~100-byte 16-bit grey PNG whose header claims width x height."""
    ihdr = struct.pack(">IIBBBBB", width, height, 16, 0, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + png_chunk(b"IHDR", ihdr) +
            png_chunk(b"IDAT", zlib.compress(b"\0" * 64)) + png_chunk(b"IEND", b""))


def npy(shape, descr="|u1", payload=b""):
    header = "{'descr': '%s', 'fortran_order': False, 'shape': %s, }" % (descr, shape)
    header += " " * ((64 - (len(header) + 11) % 64) % 64) + "\n"
    return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(header)) + header.encode() + payload


def ply(vertices, body=None):
    head = ("ply\nformat binary_little_endian 1.0\nelement vertex %d\nproperty float x\n"
            "property float y\nproperty float z\nend_header\n" % vertices).encode()
    return head + (body if body is not None else b"\0" * 12 * vertices)


# ---- the context of one case ----

@dataclasses.dataclass
class Ctx:
    tmp: pathlib.Path   # the case's own folder
    data: pathlib.Path  # its copy of the dataset (nuScenes dataroot or Argoverse root)
    out: pathlib.Path   # the OUT it writes (a copy of a finished one for rerun cases)
    bases: dict

    # nuScenes
    def table(self, name):
        return self.data / VERSION / f"{name}.json"

    def records(self, name):
        return json.loads(self.table(name).read_text())

    def edit_table(self, name, change, record=0):
        def apply(rows):
            change(rows[record])
        edit_json(self.table(name), apply)

    def channel_of(self, sample_data):
        calib = {c["token"]: c for c in self.records("calibrated_sensor")}
        sensor = {s["token"]: s for s in self.records("sensor")}
        return sensor[calib[sample_data["calibrated_sensor_token"]]["sensor_token"]]["channel"]

    def keyframe(self, channel):
        """Index and record of the first key frame of `channel` in sample_data.json."""
        for i, d in enumerate(self.records("sample_data")):
            if d["is_key_frame"] and self.channel_of(d) == channel:
                return i, d
        raise AssertionError(f"no key frame of {channel}")

    def first_pcd(self):
        return self.data / self.keyframe("LIDAR_TOP")[1]["filename"]

    def map_file(self):
        return next((self.data / "maps" / "expansion").glob("*.json"))

    def camera_calibration_index(self):
        """Index in calibrated_sensor.json of CAM_FRONT's calibration."""
        return next(i for i, c in enumerate(self.records("calibrated_sensor"))
                    if c["token"] == self.keyframe("CAM_FRONT")[1]["calibrated_sensor_token"])

    # Argoverse
    def log(self):
        return next(p.parent for p in self.data.glob("*/*/vehicle_calibration_info.json"))

    def first(self, folder, pattern):
        return sorted((self.log() / folder).glob(pattern))[0]

    def map_npy(self, kind):
        return next((self.data / "map_files").glob(f"*_{kind}_*.npy"))


def nu_generate(ctx, *extra):
    return ["generate", "nuscenes", "--dataroot", ctx.data, "--version", VERSION, "--out", ctx.out,
            "--quiet", "--jobs", 1, *extra]


def av_generate(ctx, *extra):
    return ["generate", "argoverse", "--root", ctx.data, "--splits", "train1", "--out", ctx.out,
            "--quiet", "--jobs", 1, *extra]


SHARDS = ("--format", "png,shards", "--shard-samples", 5)


@dataclasses.dataclass
class Case:
    name: str
    base: str                 # "nu" or "av": the dataset copied for this case
    mutate: Callable          # ctx -> None
    args: Callable            # ctx -> argv
    rc: int
    says: tuple = ()          # each: a string, or ctx -> string; all must be in stderr
    finished: str = ""        # "" fresh OUT; else the name of a finished OUT copied in first
    bomb: bool = False        # time and address-space bound
    check: Callable = None    # (ctx, proc) -> None, more assertions


def nothing(ctx):
    pass


def name_of(path_fn):
    return lambda ctx: pathlib.Path(path_fn(ctx)).name


def rel(ctx_path):
    return lambda ctx: str(ctx_path(ctx))


# Files outside every root that a hostile path points at.
def victim(ctx):
    return ctx.tmp / "victim.txt"


def victim_unchanged(ctx, proc):
    assert victim(ctx).read_text() == "secret\n", "a file outside the roots was written"


def plant_victim(ctx):
    write(victim(ctx), "secret\n")


def nu_rec(table, field):
    return (f"{table}.json", "record", f"field '{field}'")


CASES = [
    # ---- nuScenes tables: each record kind, numbers ----
    Case("ego_pose zero quaternion", "nu",
         lambda c: c.edit_table("ego_pose", lambda r: r.update(rotation=[0, 0, 0, 0])),
         nu_generate, 2, nu_rec("ego_pose", "rotation") + ("zero quaternion",)),
    Case("ego_pose quaternion of norm 2", "nu",
         lambda c: c.edit_table("ego_pose", lambda r: r.update(rotation=[2, 0, 0, 0])),
         nu_generate, 2, nu_rec("ego_pose", "rotation") + ("norm",)),
    Case("ego_pose translation 1e308", "nu",
         lambda c: c.edit_table("ego_pose", lambda r: r.update(translation=[1e308, 0, 0])),
         nu_generate, 2, nu_rec("ego_pose", "translation")),
    Case("ego_pose translation 1e400 (not a double)", "nu",
         lambda c: write(c.table("ego_pose"),
                         c.table("ego_pose").read_text().replace('"translation": [', '"translation": [1e400, ', 1)),
         nu_generate, 2, nu_rec("ego_pose", "translation")),
    Case("calibrated_sensor zero quaternion", "nu",
         lambda c: c.edit_table("calibrated_sensor", lambda r: r.update(rotation=[0, 0, 0, 0])),
         nu_generate, 2, nu_rec("calibrated_sensor", "rotation")),
    Case("calibrated_sensor zero focal length", "nu",
         lambda c: c.edit_table("calibrated_sensor",
                                lambda r: r["camera_intrinsic"][0].__setitem__(0, 0.0),
                                record=c.camera_calibration_index()),
         nu_generate, 2, nu_rec("calibrated_sensor", "camera_intrinsic") + ("focal length",)),
    Case("calibrated_sensor intrinsics not 3x3", "nu",
         lambda c: c.edit_table("calibrated_sensor", lambda r: r.update(camera_intrinsic=[[1, 2]]),
                                record=c.camera_calibration_index()),
         nu_generate, 2, nu_rec("calibrated_sensor", "camera_intrinsic")),
    Case("calibrated_sensor translation 1e308", "nu",
         lambda c: c.edit_table("calibrated_sensor", lambda r: r.update(translation=[0, -1e308, 0])),
         nu_generate, 2, nu_rec("calibrated_sensor", "translation")),
    Case("sample_annotation zero quaternion", "nu",
         lambda c: c.edit_table("sample_annotation", lambda r: r.update(rotation=[0, 0, 0, 0])),
         nu_generate, 2, nu_rec("sample_annotation", "rotation")),
    Case("sample_annotation negative size", "nu",
         lambda c: c.edit_table("sample_annotation", lambda r: r.update(size=[-1, 4, 1.5])),
         nu_generate, 2, nu_rec("sample_annotation", "size")),
    Case("sample_annotation size 1e308 in compat mode (was 121 s)", "nu",
         lambda c: edit_json(c.table("sample_annotation"),
                             lambda rows: each(rows, lambda r: r.update(size=[1e308, 1e308, 1]))),
         lambda c: nu_generate(c, "--compat", "roddick"), 2, nu_rec("sample_annotation", "size"),
         bomb=True),
    Case("sample_annotation translation 1e308", "nu",
         lambda c: c.edit_table("sample_annotation", lambda r: r.update(translation=[0, 0, 1e308])),
         nu_generate, 2, nu_rec("sample_annotation", "translation")),
    Case("sample_annotation size missing", "nu",
         lambda c: c.edit_table("sample_annotation", lambda r: r.pop("size")),
         nu_generate, 2, nu_rec("sample_annotation", "size") + ("missing",)),
    Case("sample_data bad token", "nu",
         lambda c: c.edit_table("sample_data", lambda r: r.update(token="xyz")),
         nu_generate, 2, nu_rec("sample_data", "token")),
    Case("sample record not an object", "nu",
         lambda c: edit_json(c.table("sample"), lambda rows: rows.__setitem__(0, 7)),
         nu_generate, 2, ("sample.json", "record 0", "not a JSON object")),
    Case("instance names no category", "nu",
         lambda c: c.edit_table("instance", lambda r: r.update(category_token="f" * 32)),
         nu_generate, 2, nu_rec("instance", "category_token")),
    Case("scene.json an object, not a list", "nu",
         lambda c: write(c.table("scene"), '{"name": "scene-0001"}'),
         nu_generate, 2, ("scene.json",)),
    Case("scene.json truncated", "nu",
         lambda c: write(c.table("scene"), c.table("scene").read_text()[:40]),
         nu_generate, 2, ("scene.json",)),
    Case("log.json truncated", "nu",
         lambda c: write(c.table("log"), c.table("log").read_bytes()[:-3]),
         nu_generate, 2, ("log.json", "truncated")),
    Case("sensor.json a FIFO (would block)", "nu", lambda c: fifo(c.table("sensor")),
         nu_generate, 2, ("sensor.json", "not a regular file"), bomb=True),
    Case("ego_pose.json a directory (was bad_alloc)", "nu", lambda c: directory(c.table("ego_pose")),
         nu_generate, 2, ("ego_pose.json", "not a regular file")),
    Case("a NUL byte in a token is escaped, not a cut message", "nu",
         lambda c: write(c.table("calibrated_sensor"),
                         c.table("calibrated_sensor").read_text().replace('"token": "', '"token": "\\u0000', 1)),
         nu_generate, 2, nu_rec("calibrated_sensor", "token") + ("\\x00", "32 lowercase hex")),
    # ---- nuScenes: paths from tables stay inside the dataroot ----
    Case("sample_data.filename ../../../../etc/passwd (embedded)", "nu",
         lambda c: c.edit_table("sample_data",
                                lambda r: r.update(filename="../../../../../../../../etc/passwd"),
                                record=c.keyframe("CAM_FRONT")[0]),
         lambda c: nu_generate(c, "--format", "shards", "--embed-images"), 2,
         nu_rec("sample_data", "filename") + ("outside the dataroot",),
         check=lambda c, p: assert_no_passwd_in_shards(c)),
    Case("sample_data.filename absolute", "nu",
         lambda c: c.edit_table("sample_data", lambda r: r.update(filename="/etc/hostname"),
                                record=c.keyframe("CAM_FRONT")[0]),
         lambda c: nu_generate(c, "--format", "shards", "--embed-images"), 2,
         nu_rec("sample_data", "filename") + ("outside the dataroot",),
         check=lambda c, p: assert_no_passwd_in_shards(c)),
    Case("sample_data.filename a symlink out of the dataroot", "nu",
         lambda c: (plant_victim(c), symlink(c.data / c.keyframe("CAM_FRONT")[1]["filename"], victim(c))),
         lambda c: nu_generate(c, "--format", "shards", "--embed-images"), 2,
         # Found where the image is read (the symlink check costs system calls):
         # the message names the image file.
         (name_of(lambda c: c.data / c.keyframe("CAM_FRONT")[1]["filename"]), "resolves outside"),
         check=lambda c, p: assert_no_passwd_in_shards(c)),
    Case(".pcd.bin a symlink out of the dataroot", "nu",
         lambda c: (write(c.tmp / "outside.pcd.bin", b"\0" * 20 * 10), symlink(c.first_pcd(), c.tmp / "outside.pcd.bin")),
         nu_generate, 2, nu_rec("sample_data", "filename") + ("outside the dataroot",)),
    Case(".pcd.bin path ../outside.pcd.bin", "nu",
         lambda c: (write(c.tmp / "outside.pcd.bin", b"\0" * 20 * 10),
                    c.edit_table("sample_data", lambda r: r.update(filename="../outside.pcd.bin"),
                                 record=c.keyframe("LIDAR_TOP")[0])),
         nu_generate, 2, nu_rec("sample_data", "filename") + ("outside the dataroot",)),
    Case("log.location ../../../etc/passwd-like", "nu",
         lambda c: c.edit_table("log", lambda r: r.update(location="../../../../tmp/evil")),
         nu_generate, 2, nu_rec("log", "location") + ("plain name",)),
    Case("log.location absolute", "nu",
         lambda c: c.edit_table("log", lambda r: r.update(location="/etc/x")),
         nu_generate, 2, nu_rec("log", "location")),
    # ---- map expansion ----
    Case("map expansion truncated", "nu",
         lambda c: write(c.map_file(), c.map_file().read_bytes()[:100]),
         nu_generate, 2, (name_of(Ctx.map_file),)),
    Case("map expansion a list", "nu", lambda c: write(c.map_file(), "[1, 2]"),
         nu_generate, 2, (name_of(Ctx.map_file),)),
    Case("map expansion a FIFO", "nu", lambda c: fifo(c.map_file()),
         nu_generate, 2, (name_of(Ctx.map_file), "not a regular file"), bomb=True),
    # ---- .pcd.bin ----
    Case("0-byte .pcd.bin is a bad sweep, not an empty one", "nu", lambda c: write(c.first_pcd(), b""),
         nu_generate, 2, (name_of(Ctx.first_pcd), "empty LiDAR sweep")),
    Case(".pcd.bin of 7 bytes", "nu", lambda c: write(c.first_pcd(), b"\1" * 7),
         nu_generate, 2, (name_of(Ctx.first_pcd), "multiple of")),
    Case(".pcd.bin a FIFO (would block)", "nu", lambda c: fifo(c.first_pcd()),
         nu_generate, 2, (name_of(Ctx.first_pcd), "not a regular file"), bomb=True),
    Case(".pcd.bin a directory", "nu", lambda c: directory(c.first_pcd()),
         nu_generate, 2, (name_of(Ctx.first_pcd), "not a regular file")),
    Case(".pcd.bin missing", "nu", lambda c: c.first_pcd().unlink(),
         nu_generate, 2, (name_of(Ctx.first_pcd),)),
    Case("0-byte .pcd.bin with --keep-going: exit 3, listed", "nu", lambda c: write(c.first_pcd(), b""),
         lambda c: nu_generate(c, "--keep-going"), 3,
         ("failures.json", name_of(Ctx.first_pcd)),
         check=lambda c, p: assert_failure_listed(c, c.first_pcd().name)),
    # ---- Argoverse calibration, poses, labels ----
    Case("calibration zero quaternion", "av",
         lambda c: edit_json(c.log() / "vehicle_calibration_info.json",
                             lambda j: j["vehicle_SE3_up_lidar_"]["rotation"].update(coefficients=[0, 0, 0, 0])),
         av_generate, 2, ("vehicle_calibration_info.json", "vehicle_SE3_up_lidar_", "coefficients")),
    Case("calibration zero focal length", "av",
         lambda c: edit_json(c.log() / "vehicle_calibration_info.json",
                             lambda j: j["camera_data_"][0]["value"].update(focal_length_x_px_=0)),
         av_generate, 2, ("vehicle_calibration_info.json", "image_raw_", "focal_length_x_px_")),
    Case("calibration 1e400 (was json.exception.out_of_range.406, exit 1)", "av",
         lambda c: write(c.log() / "vehicle_calibration_info.json",
                         (c.log() / "vehicle_calibration_info.json").read_text().replace(
                             '"skew_": ', '"skew_": 1e400, "x_": ', 1)),
         av_generate, 2, ("vehicle_calibration_info.json", "invalid JSON")),
    Case("calibration camera name ../../x", "av",
         lambda c: edit_json(c.log() / "vehicle_calibration_info.json",
                             lambda j: j["camera_data_"][0].update(key="image_raw_../../../x")),
         av_generate, 2, ("vehicle_calibration_info.json", "image_raw_../../../x", "field 'key'")),
    Case("calibration not JSON", "av", lambda c: write(c.log() / "vehicle_calibration_info.json", "{oops"),
         av_generate, 2, ("vehicle_calibration_info.json", "invalid JSON")),
    Case("city_info city ../x", "av", lambda c: write(c.log() / "city_info.json", '{"city_name": "../x"}'),
         av_generate, 2, ("city_info.json", "city_name")),
    Case("pose zero quaternion", "av",
         lambda c: edit_json(c.first("poses", "*.json"), lambda j: j.update(rotation=[0, 0, 0, 0])),
         av_generate, 2, (name_of(lambda c: c.first("poses", "*.json")), "field 'rotation'", "zero")),
    Case("pose quaternion of norm 1.5", "av",
         lambda c: edit_json(c.first("poses", "*.json"), lambda j: j.update(rotation=[1.5, 0, 0, 0])),
         av_generate, 2, (name_of(lambda c: c.first("poses", "*.json")), "field 'rotation'", "norm")),
    Case("pose translation 1e308", "av",
         lambda c: edit_json(c.first("poses", "*.json"), lambda j: j.update(translation=[1e308, 0, 0])),
         av_generate, 2, (name_of(lambda c: c.first("poses", "*.json")), "field 'translation'")),
    Case("pose file a directory (was bad_alloc, exit 1)", "av",
         lambda c: directory(c.first("poses", "*.json")),
         av_generate, 2, (name_of(lambda c: c.first("poses", "*.json")), "not a regular file")),
    Case("labels not a list", "av",
         lambda c: write(c.first("per_sweep_annotations_amodal", "*.json"), '{"a": 1}'),
         av_generate, 2, (name_of(lambda c: c.first("per_sweep_annotations_amodal", "*.json")), "list")),
    Case("label negative length", "av",
         lambda c: edit_json(c.first("per_sweep_annotations_amodal", "*.json"),
                             lambda rows: rows[0].update(length=-2)),
         av_generate, 2, (name_of(lambda c: c.first("per_sweep_annotations_amodal", "*.json")),
                          "record 0", "field 'length'")),
    Case("label sizes 1e308 in compat mode", "av",
         lambda c: edit_json(c.first("per_sweep_annotations_amodal", "*.json"),
                             lambda rows: each(rows, lambda r: r.update(length=1e308, width=1e308))),
         lambda c: av_generate(c, "--compat", "roddick"), 2,
         (name_of(lambda c: c.first("per_sweep_annotations_amodal", "*.json")), "record 0"), bomb=True),
    Case("label zero quaternion", "av",
         lambda c: edit_json(c.first("per_sweep_annotations_amodal", "*.json"),
                             lambda rows: rows[0].update(rotation={"w": 0, "x": 0, "y": 0, "z": 0})),
         av_generate, 2, (name_of(lambda c: c.first("per_sweep_annotations_amodal", "*.json")),
                          "record 0", "field 'rotation'")),
    Case("label 1e400", "av",
         lambda c: write(c.first("per_sweep_annotations_amodal", "*.json"),
                         '[{"center": {"x": 1e400, "y": 0, "z": 0}}]'),
         av_generate, 2, (name_of(lambda c: c.first("per_sweep_annotations_amodal", "*.json")), "invalid JSON")),
    # ---- PLY ----
    Case("PLY of 0 points", "av", lambda c: write(c.first("lidar", "*.ply"), ply(0)),
         av_generate, 2, (name_of(lambda c: c.first("lidar", "*.ply")), "empty LiDAR sweep")),
    Case("PLY data cut short", "av", lambda c: write(c.first("lidar", "*.ply"), ply(1000, b"\0" * 100)),
         av_generate, 2, (name_of(lambda c: c.first("lidar", "*.ply")), "truncated")),
    Case("PLY header garbage", "av", lambda c: write(c.first("lidar", "*.ply"), b"ply\nbogus\n"),
         av_generate, 2, (name_of(lambda c: c.first("lidar", "*.ply")),)),
    Case("PLY a FIFO (would block)", "av", lambda c: fifo(c.first("lidar", "*.ply")),
         av_generate, 2, (name_of(lambda c: c.first("lidar", "*.ply")), "not a regular file"), bomb=True),
    # ---- .npy rasters and SE(2) ----
    Case(".npy side 2^31 (was SIGABRT even with --keep-going)", "av",
         lambda c: write(c.map_npy("driveable_area_mat"), npy("(2147483648, 0)")),
         lambda c: av_generate(c, "--keep-going"), 3, ("driveable_area_mat", "shape"),
         check=lambda c, p: assert_failure_listed(c, "driveable_area_mat")),
    Case(".npy side 2^31 without --keep-going", "av",
         lambda c: write(c.map_npy("driveable_area_mat"), npy("(2147483648, 0)")),
         av_generate, 2, ("driveable_area_mat", "record header", "field 'shape'")),
    Case(".npy raster 0x0", "av", lambda c: write(c.map_npy("driveable_area_mat"), npy("(0, 0)")),
         av_generate, 2, ("driveable_area_mat", "field 'shape'")),
    Case(".npy raster shape beyond its bytes", "av",
         lambda c: write(c.map_npy("driveable_area_mat"), npy("(4000, 4000)", payload=b"\1" * 10)),
         av_generate, 2, ("driveable_area_mat", "truncated")),
    Case(".npy raster a FIFO (would block the mmap)", "av", lambda c: fifo(c.map_npy("driveable_area_mat")),
         av_generate, 2, ("driveable_area_mat", "not a regular file"), bomb=True),
    Case("SE(2) with NaN", "av",
         lambda c: write(c.map_npy("npyimage_to_city_se2"),
                         npy("(3, 3)", "<f8", struct.pack("<9d", float("nan"), 0, 0, 0, 1, 0, 0, 0, 1))),
         av_generate, 2, ("npyimage_to_city_se2", "finite")),
    Case("SE(2) singular", "av",
         lambda c: write(c.map_npy("npyimage_to_city_se2"),
                         npy("(3, 3)", "<f8", struct.pack("<9d", 0, 0, 5, 0, 0, 5, 0, 0, 1))),
         av_generate, 2, ("npyimage_to_city_se2", "singular")),
    Case("SE(2) of shape (2, 2)", "av",
         lambda c: write(c.map_npy("npyimage_to_city_se2"), npy("(2, 2)", "<f8", b"\0" * 32)),
         av_generate, 2, ("npyimage_to_city_se2", "field 'shape'")),
    # ---- label PNG: size bombs in view, stats and the resume check ----
    Case("view a 100-byte PNG claiming 40000x40000", "nu",
         lambda c: write(c.out / "bomb.png", png_claiming(40000, 40000)),
         lambda c: ["view", c.out / "bomb.png", "--out", c.tmp / "fig.png"], 2,
         ("bomb.png", "40000x40000"), finished="nu", bomb=True),
    Case("stats over a PNG claiming 40000x40000", "nu",
         lambda c: (shutil.rmtree(c.out / "shards"),  # stats then reads the PNG layout
                    write(next(c.out.glob("*.png")), png_claiming(40000, 40000))),
         lambda c: ["stats", c.out], 2, ("40000x40000",), finished="nu", bomb=True),
    Case("resume check of a label claiming 40000x40000 relabels it", "nu",
         lambda c: write(next(c.out.glob("*.png")), png_claiming(40000, 40000)),
         lambda c: nu_generate(c, *SHARDS), 0, (), finished="nu", bomb=True,
         check=lambda c, p: assert_labels_equal(c, c.bases["out-nu"])),
    Case("view --dataroot: the camera image path leaves the dataroot", "nu",
         lambda c: c.edit_table("sample_data", lambda r: r.update(filename="/etc/passwd"),
                                record=c.keyframe("CAM_FRONT")[0]),
         lambda c: ["view", c.out / (c.keyframe("CAM_FRONT")[1]["token"] + ".png"), "--dataroot", c.data,
                    "--out", c.tmp / "fig.png"], 2,
         nu_rec("sample_data", "filename") + ("outside the dataroot",), finished="nu"),
    Case("view a file that is not a PNG", "nu", lambda c: write(c.out / "junk.png", b"hello"),
         lambda c: ["view", c.out / "junk.png", "--out", c.tmp / "fig.png"], 2, ("junk.png", "PNG"),
         finished="nu"),
    Case("view a label of the wrong size", "nu",
         lambda c: write(c.out / "small.png", png_claiming(20, 20)),
         lambda c: ["view", c.out / "small.png", "--out", c.tmp / "fig.png"], 2, ("small.png", "expected 200x196"),
         finished="nu"),
    # ---- tar shards and manifests: stats, merge ----
    Case("stats over a tar member claiming 8 GB", "nu",
         lambda c: forge_member_size(c.out / "shards" / first_shard(c), 8 << 30),
         lambda c: ["stats", c.out], 2, (name_of(lambda c: first_shard(c)), "more than the whole archive"),
         finished="nu", bomb=True),
    Case("stats over a truncated tar", "nu",
         lambda c: write(c.out / "shards" / first_shard(c), (c.out / "shards" / first_shard(c)).read_bytes()[:700]),
         lambda c: ["stats", c.out], 2, (name_of(lambda c: first_shard(c)),), finished="nu"),
    Case("stats: manifest url ../../evil.tar", "nu",
         lambda c: edit_json(c.out / "shards" / "manifest.json", lambda m: retarget_manifest(m, "../../evil.tar")),
         lambda c: ["stats", c.out], 2, ("manifest.json", "field 'url'", "not a plain file name"), finished="nu"),
    Case("merge: part manifest url ../../evil.tar links nothing outside OUT", "nu",
         lambda c: (plant_victim(c), shutil.copy(victim(c), c.tmp / "evil.tar"),
                    edit_json(c.out / "shards" / "manifest.json",
                              lambda m: retarget_manifest(m, "../../evil.tar"))),
         lambda c: ["merge", c.tmp / "merged", c.out], 2,
         ("manifest.json", "field 'url'", "not a plain file name"), finished="nu",
         check=lambda c, p: assert_nothing_at(c.tmp / "merged")),
    Case("merge: partition count -1", "nu",
         lambda c: edit_json(c.out / "shards" / "manifest.json", lambda m: m["partition"].update(count=-1)),
         lambda c: ["merge", c.tmp / "merged", c.out], 2, ("manifest.json", "record partition", "field 'count'"),
         finished="nu", check=lambda c, p: assert_nothing_at(c.tmp / "merged")),
    Case("merge: partition index 5 of 2", "nu",
         lambda c: edit_json(c.out / "shards" / "manifest.json",
                             lambda m: m["partition"].update(index=5, count=2)),
         lambda c: ["merge", c.tmp / "merged", c.out], 2, ("manifest.json", "field 'index'"), finished="nu"),
    Case("merge: manifest not JSON", "nu", lambda c: write(c.out / "shards" / "manifest.json", "{"),
         lambda c: ["merge", c.tmp / "merged", c.out], 2, ("manifest.json", "not valid JSON"), finished="nu"),
    Case("merge: manifest sample names an unlisted shard", "nu",
         lambda c: edit_json(c.out / "shards" / "manifest.json",
                             lambda m: m["samples"][0].update(shard="nope.tar")),
         lambda c: ["merge", c.tmp / "merged", c.out], 2, ("manifest.json", "samples[0]", "field 'shard'"),
         finished="nu"),
    Case("merge: a shard whose md5 differs", "nu",
         lambda c: write(c.out / "shards" / first_shard(c),
                         (c.out / "shards" / first_shard(c)).read_bytes()[:-1] + b"\1"),
         lambda c: ["merge", c.tmp / "merged", c.out], 2, (name_of(lambda c: first_shard(c)), "md5sum"),
         finished="nu"),
    # ---- labels.json ----
    Case("stats: labels.json broken", "nu", lambda c: write(c.out / "labels.json", "{"),
         lambda c: ["stats", c.out], 2, ("labels.json",), finished="nu"),
    Case("view: labels.json grid of 40000 rows", "nu",
         lambda c: edit_json(c.out / "labels.json", lambda j: j["grid"].update(rows=40000)),
         lambda c: ["view", next(c.out.glob("*.png")), "--out", c.tmp / "fig.png"], 2,
         ("labels.json", "field 'rows'"), finished="nu"),
    Case("generate into OUT whose labels.json differs: refused, nothing touched", "nu",
         lambda c: edit_json(c.out / "labels.json", lambda j: j.update(semantics="roddick")),
         lambda c: nu_generate(c, *SHARDS), 2, ("labels.json", "other options"), finished="nu"),
    # ---- reruns with other options must not delete good output ----
    Case("rerun with another --scenes (dropped 360 to 120 samples)", "nu",
         lambda c: write(c.tmp / "one.txt", first_scene(c) + "\n"),
         lambda c: nu_generate(c, *SHARDS, "--scenes", c.tmp / "one.txt"), 2,
         ("labels.json", "other options"), finished="nu"),
    Case("rerun with another --shard-samples", "nu", nothing,
         lambda c: nu_generate(c, "--format", "png,shards", "--shard-samples", 7), 2,
         ("labels.json",), finished="nu"),
    Case("rerun with another --shard-bytes", "av", nothing,
         lambda c: av_generate(c, *SHARDS, "--shard-bytes", 100000), 2, ("labels.json",), finished="av"),
    Case("rerun with another --format", "nu", nothing, lambda c: nu_generate(c, "--format", "png"), 2,
         ("labels.json",), finished="nu"),
    Case("rerun with --embed-images added", "nu", nothing,
         lambda c: nu_generate(c, *SHARDS, "--embed-images"), 2, ("labels.json",), finished="nu"),
    Case("rerun with other --cameras", "nu", nothing,
         lambda c: nu_generate(c, *SHARDS, "--cameras", "CAM_FRONT"), 2, ("labels.json",), finished="nu"),
    Case("rerun with another --partition index", "nu", nothing,
         lambda c: nu_generate(c, "--format", "shards", "--partition", "1/2"), 2,
         ("manifest.json", "partition 0/2"), finished="nu-part0"),
    Case("rerun with another --shard-samples and one bad sweep", "nu",
         lambda c: write(c.first_pcd(), b""),
         lambda c: nu_generate(c, "--format", "png,shards", "--shard-samples", 3, "--keep-going"), 2,
         ("labels.json",), finished="nu"),
    Case("rerun of the same command into a finished OUT changes nothing", "nu", nothing,
         lambda c: nu_generate(c, *SHARDS), 0, (), finished="nu"),
    # ---- CLI flags ----
    Case("unknown flag: exit 1 (was 109), CLI11's message", "nu", nothing,
         lambda c: nu_generate(c, "--frobnicate"), 1, ("--frobnicate",)),
    Case("missing --out: exit 1 (was 106)", "nu", nothing,
         lambda c: ["generate", "nuscenes", "--dataroot", c.data], 1, ("--out",)),
    Case("--jobs -1: exit 1 (was 105)", "nu", nothing, lambda c: nu_generate(c, "--jobs", -1), 1, ("--jobs",)),
    Case("--dataroot missing: exit 1", "nu", nothing,
         lambda c: ["generate", "nuscenes", "--dataroot", c.tmp / "nope", "--out", c.out], 1, ("nope",)),
    Case("--cameras CAM_FOO: refused before anything is written", "nu", nothing,
         lambda c: nu_generate(c, "--cameras", "CAM_FOO"), 1, ("CAM_FOO",),
         check=lambda c, p: assert_nothing_at(c.out)),
    Case("--cameras foo on Argoverse", "av", nothing, lambda c: av_generate(c, "--cameras", "foo"), 1,
         ("foo",), check=lambda c, p: assert_nothing_at(c.out)),
    Case("--scenes an empty file (labelled every scene)", "nu",
         lambda c: write(c.tmp / "empty.txt", "# nothing\n\n"),
         lambda c: nu_generate(c, "--scenes", c.tmp / "empty.txt"), 2, ("empty.txt", "no names"),
         check=lambda c, p: assert_nothing_at(c.out)),
    Case("--scenes with an unknown scene", "nu", lambda c: write(c.tmp / "list.txt", "scene-nope\n"),
         lambda c: nu_generate(c, "--scenes", c.tmp / "list.txt"), 2, ("list.txt", "line 1", "scene-nope")),
    Case("--scenes a directory", "nu", lambda c: (c.tmp / "listdir").mkdir(),
         lambda c: nu_generate(c, "--scenes", c.tmp / "listdir"), 2, ("listdir", "not a regular file")),
    Case("--logs an empty file", "av", lambda c: write(c.tmp / "empty.txt", ""),
         lambda c: av_generate(c, "--logs", c.tmp / "empty.txt"), 2, ("empty.txt", "no names")),
    Case("--partition 3/2", "nu", nothing, lambda c: nu_generate(c, "--format", "shards", "--partition", "3/2"),
         1, ("partition",)),
    Case("--format tar", "nu", nothing, lambda c: nu_generate(c, "--format", "tar"), 1, ("tar",)),
    # ---- writes never follow a planted symlink ----
    Case("a symlink at a label's final name is replaced, not written through", "nu",
         lambda c: (plant_victim(c), c.out.mkdir(parents=True),
                    symlink(c.out / (c.keyframe("CAM_FRONT")[1]["token"] + ".png"), victim(c))),
         nu_generate, 0, (),
         check=lambda c, p: (victim_unchanged(c, p),
                             assert_regular(c.out / (c.keyframe("CAM_FRONT")[1]["token"] + ".png")))),
    Case("a symlink at the merged shard's name is refused", "nu",
         lambda c: (plant_victim(c), (c.tmp / "merged" / "shards").mkdir(parents=True),
                    symlink(c.tmp / "merged" / "shards" / first_shard(c), c.tmp / "dangling")),
         lambda c: ["merge", c.tmp / "merged", c.out], 2, ("symlink",), finished="nu",
         check=lambda c, p: assert_nothing_at(c.tmp / "dangling")),
    # ---- splits ----
    Case("splits check: --train a directory", "nu",
         lambda c: ((c.tmp / "train.txt").mkdir(), write(c.tmp / "val.txt", first_scene(c) + "\n")),
         lambda c: ["splits", "check", "--dataroot", c.data, "--version", VERSION,
                    "--train", c.tmp / "train.txt", "--val", c.tmp / "val.txt"], 2,
         ("train.txt", "not a regular file")),
    Case("splits check: unknown scene in --val", "nu",
         lambda c: (write(c.tmp / "train.txt", first_scene(c) + "\n"), write(c.tmp / "val.txt", "scene-x\n")),
         lambda c: ["splits", "check", "--dataroot", c.data, "--version", VERSION,
                    "--train", c.tmp / "train.txt", "--val", c.tmp / "val.txt"], 2, ("val.txt", "scene-x")),
    Case("splits check: scene.json a FIFO", "nu", lambda c: fifo(c.table("scene")),
         lambda c: ["splits", "check", "--dataroot", c.data, "--version", VERSION, "--preset", "official"],
         2, ("scene.json",), bomb=True),
]


# ---- assertions used by the checks above ----

def each(rows, change):
    for row in rows:
        change(row)


def first_shard(ctx):
    return json.loads((ctx.out / "shards" / "manifest.json").read_text())["shards"][0]["url"]


def first_scene(ctx):
    return json.loads((ctx.data / VERSION / "scene.json").read_text())[0]["name"]


def retarget_manifest(manifest, url):
    old = manifest["shards"][0]["url"]
    manifest["shards"][0]["url"] = url
    for s in manifest["samples"]:
        if s["shard"] == old:
            s["shard"] = url


def forge_member_size(tar_path, size):
    """Rewrites the first member's ustar size field (and checksum) to `size`."""
    raw = bytearray(tar_path.read_bytes())
    raw[124:136] = (b"%011o" % size + b"\0") if size < 8 ** 11 else b"\x80" + size.to_bytes(11, "big")
    raw[148:156] = b" " * 8
    raw[148:156] = b"%06o\0 " % sum(raw[:512])
    write(tar_path, bytes(raw))


def assert_no_passwd_in_shards(ctx):
    for tar in (ctx.out / "shards").glob("*.tar") if (ctx.out / "shards").exists() else []:
        data = tar.read_bytes()
        assert b"root:" not in data, f"{tar} holds a file from outside the dataroot"


def assert_failure_listed(ctx, word):
    failures = json.loads((ctx.out / "failures.json").read_text())
    assert any(word in f["error"] for f in failures), failures


def assert_nothing_at(path):
    assert not pathlib.Path(path).exists() or not any(pathlib.Path(path).rglob("*.tar")), \
        f"{path} was written"


def assert_regular(path):
    assert path.is_file() and not path.is_symlink(), f"{path} is not a regular file"


def assert_labels_equal(ctx, finished):
    theirs = {k: v for k, v in snapshot(finished).items() if k.endswith(".png")}
    ours = {k: v for k, v in snapshot(ctx.out).items() if k.endswith(".png")}
    assert ours == theirs, "the relabelled output differs from an uninterrupted run"


# ---- the driver ----

def link_copy(src, dst):
    shutil.copytree(src, dst, copy_function=os.link, symlinks=True)


def prepare_bases(tmp):
    bases = {"nu": tmp / "base-nu", "av": tmp / "base-av"}
    bevforge_ok(["synth", "nuscenes", bases["nu"], "--scenes", 2, "--samples", 2, "--seed", 3,
                 "--version", VERSION, "--points", 4000])
    bevforge_ok(["synth", "argoverse", bases["av"], "--logs", 1, "--frames", 2, "--seed", 3,
                 "--splits", "train1", "--points", 4000])
    ctx = Ctx(tmp, bases["nu"], tmp / "out-nu", bases)
    bevforge_ok(nu_generate(ctx, *SHARDS))
    bases["out-nu"] = ctx.out
    ctx = Ctx(tmp, bases["nu"], tmp / "out-nu-part0", bases)
    bevforge_ok(nu_generate(ctx, "--format", "shards", "--partition", "0/2"))
    bases["out-nu-part0"] = ctx.out
    ctx = Ctx(tmp, bases["av"], tmp / "out-av", bases)
    bevforge_ok(av_generate(ctx, *SHARDS))
    bases["out-av"] = ctx.out
    return bases


def bevforge_ok(args):
    proc, _ = bevforge(args)
    if proc.returncode != 0:
        raise AssertionError(f"{args} exited {proc.returncode}\n{proc.stdout}\n{proc.stderr}")


def run_case(case, index, tmp, bases):
    folder = tmp / f"case-{index:03d}"
    folder.mkdir()
    ctx = Ctx(folder, folder / "data", folder / "out", bases)
    link_copy(bases[case.base], ctx.data)
    if case.finished:
        shutil.copytree(bases["out-" + case.finished], ctx.out)
    case.mutate(ctx)
    before = snapshot(ctx.out)
    argv = case.args(ctx)
    try:
        proc, seconds = bevforge(argv, timeout=BOMB_SECONDS if case.bomb else 60,
                                 address_space=BOMB_ADDRESS_SPACE if case.bomb else None)
    except subprocess.TimeoutExpired:
        return f"timed out (> {BOMB_SECONDS if case.bomb else 60} s)"
    problems = []
    if proc.returncode != case.rc:
        problems.append(f"exit {proc.returncode}, expected {case.rc}")
    for word in case.says:
        text = word(ctx) if callable(word) else word
        if text not in proc.stderr:
            problems.append(f"stderr lacks {text!r}")
    if case.rc != 0 and case.finished and snapshot(ctx.out) != before:
        changed = sorted(set(snapshot(ctx.out).items()) ^ set(before.items()))
        problems.append(f"OUT changed: {changed[:4]}")
    if case.bomb and seconds > BOMB_SECONDS:
        problems.append(f"took {seconds:.1f} s")
    if case.check and not problems:
        try:
            case.check(ctx, proc)
        except AssertionError as e:
            problems.append(str(e))
    if problems:
        return "; ".join(problems) + f"\n    stderr: {proc.stderr.strip()[:600]}"
    shutil.rmtree(folder, ignore_errors=True)
    return None


def main():
    only = sys.argv[1] if len(sys.argv) > 1 else ""
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="bevforge-malformed-"))
    try:
        start = time.monotonic()
        bases = prepare_bases(tmp)
        failures = []
        ran = 0
        for i, case in enumerate(CASES):
            if only and only not in case.name:
                continue
            ran += 1
            problem = run_case(case, i, tmp, bases)
            if problem:
                failures.append(f"[{case.name}] {problem}")
        for f in failures:
            print("FAIL", f)
        print(f"malformed inputs: {ran - len(failures)} of {ran} cases pass "
              f"({'no address-space bound: ASan build' if ASAN else 'bombs under RLIMIT_AS'}), "
              f"{time.monotonic() - start:.1f} s")
        return 1 if failures else 0
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
