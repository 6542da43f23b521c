"""Argoverse drivable area in --compat roddick against scipy itself: the
reference samples the city raster with scipy.ndimage.map_coordinates (order 3,
spline prefilter, mode constant) at every cell corner, through BEV -> camera ->
city (pose at the LiDAR time) -> raster pixel (npyimage_to_city_se2). This test
recomputes that with numpy + scipy from the dataset files alone and counts the
cells where bevforge differs; it also states how far the default (bilinear at
centres) is from the reference."""
import glob
import json
import pathlib
import shutil
import sys
import tempfile

import numpy as np
from PIL import Image

from e2e_common import run

try:
    from scipy import ndimage
except ImportError:
    print("python3-scipy not installed: skipping")
    sys.exit(77)

X1, Z1, RES, ROWS, COLS = -25.0, 1.0, 0.25, 196, 200
HALF_FRAME_NS = 1_000_000_000 // 60
CITY_IDS = {"MIA": 10316, "PIT": 10314}


def quat(w, x, y, z):
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def rigid(rotation_wxyz, translation):
    m = np.eye(4)
    m[:3, :3] = quat(*rotation_wxyz)
    m[:3, 3] = translation
    return m


def drivable_bits(out, corners_or_centres, data, camera="ring_front_center"):
    """{label path: (bevforge bit 0, reference mask, spline values)} for every label."""
    results = {}
    cols, rows = np.meshgrid(np.arange(COLS), np.arange(ROWS))
    offset = 0.0 if corners_or_centres == "corners" else 0.5
    bev_x, bev_z = X1 + (cols + offset) * RES, Z1 + (rows + offset) * RES
    for log_dir in sorted(glob.glob(str(data / "*" / "*"))):
        log_dir = pathlib.Path(log_dir)
        if not (log_dir / "city_info.json").exists():
            continue
        city = json.loads((log_dir / "city_info.json").read_text())["city_name"]
        prefix = f"{city}_{CITY_IDS[city]}"
        raster = np.load(data / "map_files" / f"{prefix}_driveable_area_mat_2019_05_28.npy")
        se2 = np.load(data / "map_files" / f"{prefix}_npyimage_to_city_se2_2019_05_28.npy")
        calib = json.loads((log_dir / "vehicle_calibration_info.json").read_text())
        cam = next(c["value"] for c in calib["camera_data_"] if c["key"] == f"image_raw_{camera}")
        ego_from_camera = rigid(cam["vehicle_SE3_camera_"]["rotation"]["coefficients"],
                                cam["vehicle_SE3_camera_"]["translation"])
        sweeps = sorted(int(p.stem[3:]) for p in (log_dir / "lidar").glob("PC_*.ply"))
        for label_path in sorted((out / log_dir.parent.name / log_dir.name / camera).glob("*.png")):
            image_ts = int(label_path.stem[len(camera) + 1:])
            lidar_ts = min(sweeps, key=lambda t: abs(t - image_ts))
            assert abs(lidar_ts - image_ts) <= HALF_FRAME_NS
            pose = json.loads((log_dir / "poses" / f"city_SE3_egovehicle_{lidar_ts}.json").read_text())
            world_from_camera = rigid(pose["rotation"], pose["translation"]) @ ego_from_camera
            affine = world_from_camera[np.ix_([0, 1], [0, 2, 3])]
            world = affine @ np.stack([bev_x.ravel(), bev_z.ravel(), np.ones(bev_x.size)])
            pixel = se2 @ np.vstack([world, np.ones(world.shape[1])])  # (col, row, 1)
            values = ndimage.map_coordinates(raster.astype(np.float64), [pixel[1], pixel[0]],
                                             order=3, mode="constant", cval=0.0, prefilter=True)
            reference = (values >= 0.5).reshape(ROWS, COLS)
            label = np.array(Image.open(label_path)).astype(np.int64)
            results[label_path] = (label & 1 == 1, reference, values.reshape(ROWS, COLS))
    return results


def main():
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="bevforge-spline-"))
    try:
        data = tmp / "argoverse"
        run("synth", "argoverse", data, "--logs", 2, "--frames", 3, "--seed", 9)
        compat, default = tmp / "compat", tmp / "default"
        common = ["--root", data, "--splits", "train1,val", "--cameras", "ring_front_center", "--quiet"]
        run("generate", "argoverse", *common, "--out", compat, "--compat", "roddick")
        run("generate", "argoverse", *common, "--out", default)

        cells = differing = ambiguous = drivable = 0
        for ours, reference, values in drivable_bits(compat, "corners", data).values():
            cells += ours.size
            drivable += int(reference.sum())
            diff = ours != reference
            # A value within 1e-9 of 0.5 may round either way in any implementation.
            ambiguous += int((diff & (np.abs(values - 0.5) < 1e-9)).sum())
            differing += int(diff.sum())
        # Both classes occur, so agreement is not trivial.
        assert 0.05 * cells < drivable < 0.95 * cells, (drivable, cells)
        assert differing - ambiguous == 0, f"compat differs from scipy on {differing} of {cells} cells"

        default_diff = 0
        default_cells = 0
        for ours, reference, _ in drivable_bits(default, "corners", data).values():
            default_diff += int((ours != reference).sum())
            default_cells += ours.size
        print(f"compat drivable area vs scipy.ndimage.map_coordinates: {differing} of {cells} cells "
              f"differ; default (bilinear at centres) differs from the reference on {default_diff} "
              f"of {default_cells} cells ({100 * default_diff / default_cells:.2f} %)")
        return 0
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
