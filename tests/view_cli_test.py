"""`bevforge view` from the command line: figures land where the documented
layout says, --stats counts what numpy counts, contact sheets and layers have
the documented sizes, and foreign PNGs are refused (exit 2, file named, no
picture). With the real fixtures: the camera panel and the ground overlay.
Run by CTest with /usr/bin/python3; BEV_BINARY is the bevforge binary."""
import json
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile

import numpy as np
from PIL import Image

BINARY = os.environ.get("BEV_BINARY", "")
FIXTURES = pathlib.Path(os.environ.get("BEV_FIXTURES_DIR", "/nonexistent"))

NUSCENES = ["drivable_area", "ped_crossing", "walkway", "carpark", "car", "truck", "bus",
            "trailer", "construction_vehicle", "pedestrian", "motorcycle", "bicycle",
            "traffic_cone", "barrier"]
ARGOVERSE = ["drivable_area", "vehicle", "pedestrian", "large_vehicle", "bicycle", "bus",
             "trailer", "motorcycle"]
# lib/viewer/palette.h, written down again here on purpose.
PALETTE = {0: (150, 150, 150), 2: (188, 189, 34), 4: (31, 119, 180), 7: (214, 39, 40),
           9: (140, 86, 75)}
WHITE, BLACK = (255, 255, 255), (0, 0, 0)
ROWS, COLS = 196, 200
# Documented layout (lib/viewer/render.h): margin 8, title 20, caption 18 -> panels at y = 46;
# 2 px per cell; gap 10; legend 180 wide; scale band 34.
MARGIN, PANEL_TOP, CELL, GAP, LEGEND_W, SCALE_BAND = 8, 46, 2, 10, 180, 34
FIG_W = MARGIN + COLS * CELL + GAP + LEGEND_W + MARGIN   # 606
FIG_H = PANEL_TOP + ROWS * CELL + SCALE_BAND + MARGIN    # 480

failures = []


def check(condition, message):
    if not condition:
        failures.append(message)
        print("FAIL:", message)


def write_labels_json(out, dataset="nuscenes", version="v1.0-mini", names=NUSCENES):
    out.mkdir(parents=True, exist_ok=True)
    (out / "labels.json").write_text(json.dumps({
        "format": "bevforge-labels-v1", "dataset": dataset, "dataset_version": version,
        "grid": {"x_min_m": -25.0, "z_min_m": 1.0, "resolution_m": 0.25, "rows": ROWS,
                 "cols": COLS},
        "classes": [{"name": n, "bit": i} for i, n in enumerate(names)],
        "invalid_bit": len(names)}))


def write_label(path, values):
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(values.astype(np.uint16)).save(path)


def run(*args):
    return subprocess.run([BINARY, "view", *map(str, args)], capture_output=True, text=True,
                          timeout=300)


def pixel(image, x, y):
    return tuple(int(v) for v in image.getpixel((x, y))[:3])


def cell_xy(row, col, panel=0):
    return (MARGIN + panel * (COLS * CELL + GAP) + col * CELL,
            PANEL_TOP + (ROWS - 1 - row) * CELL)


def sample_labels():
    a = np.zeros((ROWS, COLS), np.uint16)
    a[:, :] = 1 << 0                     # drivable everywhere
    a[50, 150] |= 1 << 4                 # a car at x = +12.5 m, z = 13.5 m
    a[180:, :] = 1 << 2                  # far rows: walkway only
    a[:10, :20] = 1 << 14                # near left corner invalid
    b = np.zeros((ROWS, COLS), np.uint16)
    b[100:110, 90:110] = (1 << 9) | (1 << 0)
    c = np.full((ROWS, COLS), 1 << 14, np.uint16)
    return {"aaa": a, "bbb": b, "ccc": c}


def test_figure_stats_sheet_layers(tmp):
    out = tmp / "labels"
    write_labels_json(out)
    labels = sample_labels()
    for name, values in labels.items():
        write_label(out / f"{name}.png", values)

    fig = tmp / "fig.png"
    r = run(out / "aaa.png", "--out", fig)
    check(r.returncode == 0, f"view exit {r.returncode}: {r.stderr}")
    image = Image.open(fig).convert("RGB")
    check(image.size == (FIG_W, FIG_H), f"figure size {image.size}, expected {(FIG_W, FIG_H)}")
    check(pixel(image, *cell_xy(50, 150)) == PALETTE[4], "car cell not car-coloured")
    check(pixel(image, *cell_xy(50, 151)) == PALETTE[0], "road cell not road-coloured")
    check(pixel(image, *cell_xy(190, 7)) == PALETTE[2], "far walkway rows missing at the top")
    check(pixel(image, *cell_xy(3, 5)) == BLACK, "invalid cell not black")
    check(PANEL_TOP < cell_xy(190, 7)[1] < PANEL_TOP + 20, "far rows not at the top")

    # OUTDIR alone shows its first label by name, the same figure.
    r = run(out, "--out", tmp / "first.png")
    check(r.returncode == 0, f"view OUTDIR exit {r.returncode}: {r.stderr}")
    check(np.array_equal(np.array(Image.open(tmp / "first.png")), np.array(Image.open(fig))),
          "view OUTDIR did not show its first label")

    r = run(out, "--stats")
    check(r.returncode == 0, f"--stats exit {r.returncode}: {r.stderr}")
    stack = np.stack(list(labels.values()))
    visible = (stack & (1 << 14)) == 0
    for c, name in enumerate(NUSCENES):
        count = int((((stack >> c) & 1) == 1)[visible].sum())
        line = [l for l in r.stdout.splitlines() if l.split()[:2] == [str(c), name]]
        check(len(line) == 1 and line[0].split()[2] == str(count),
              f"--stats {name}: expected {count} in {line}")
    check(f"visible {int(visible.sum())}" in " ".join(r.stdout.split()),
          f"--stats visible count {int(visible.sum())} missing:\n{r.stdout}")

    r = run(out, "--grid", 2, "--out", tmp / "sheet.png")
    check(r.returncode == 0, f"--grid exit {r.returncode}: {r.stderr}")
    sheet = Image.open(tmp / "sheet.png").convert("RGB")
    check(sheet.size == (2 * FIG_W + GAP, FIG_H), f"contact sheet size {sheet.size}")
    # Tile 1 is bbb: its pedestrian block sits at rows 100..109.
    x, y = cell_xy(105, 100)
    check(pixel(sheet, FIG_W + GAP + x, y) == PALETTE[9], "second tile is not the second label")

    r = run(out, "bbb", "ccc.png", "aaa", "--out", tmp / "keys.png", "--columns", 3)
    check(r.returncode == 0, f"keys exit {r.returncode}: {r.stderr}")
    check(Image.open(tmp / "keys.png").size == (3 * FIG_W + 2 * GAP, FIG_H), "keys sheet size")

    # --layers before the positional must not swallow it.
    r = run("--layers", "pedestrian,drivable_area", out / "bbb.png", "--out", tmp / "layers.png")
    check(r.returncode == 0, f"--layers exit {r.returncode}: {r.stderr}")
    layers = Image.open(tmp / "layers.png").convert("RGB")
    check(layers.size == (FIG_W + COLS * CELL + GAP, FIG_H), f"layers size {layers.size}")
    check(pixel(layers, *cell_xy(105, 100, 0)) == PALETTE[9], "layer panel 0 is not pedestrian")
    check(pixel(layers, *cell_xy(105, 100, 1)) == PALETTE[0], "layer panel 1 is not drivable")

    r = run(out / "bbb.png", "--layers", "unicorn", "--out", tmp / "never.png")
    check(r.returncode == 1 and "unicorn" in r.stderr, f"unknown layer: {r.returncode} {r.stderr}")
    check(not (tmp / "never.png").exists(), "a figure was written for a bad --layers")


# Ego (v2) labels: the layer set beyond 16 bits is a .npy; figures are drawn
# forward up (ego x up, ego y to the left) with the ego car at the origin.
EGO_X0, EGO_X1, EGO_Y0, EGO_Y1, EGO_RES = -10.0, 30.0, -15.0, 15.0, 0.5
EGO_NX, EGO_NY = 80, 60
EGO_LAYERS = [f"map{k}" for k in range(10)] + [f"obj{k}" for k in range(10, 20)]  # 20 layers
EGO_INVALID = len(EGO_LAYERS)
EGO_FIG_W = MARGIN + EGO_NY * CELL + GAP + LEGEND_W + MARGIN  # 326
# The legend (20 layers, INVALID, "no class", the ego car: 23 rows of 16 px) is
# taller than the 160 px panel.
EGO_FIG_H = max(PANEL_TOP + EGO_NX * CELL + SCALE_BAND + MARGIN, PANEL_TOP + 23 * 16 + MARGIN)
RED = (220, 0, 0)


def palette_colour(k):
    """lib/viewer/palette.h's rule for bits >= 16, written down again: golden-angle
    hues at alternating saturation and value, HSV -> 8-bit by rounding."""
    import colorsys
    j = k - 16
    hue = (0.11 + j * 0.6180339887498949) % 1.0
    saturation = 1.0 if j % 2 == 0 else 0.7
    value = 0.45 if j % 3 == 0 else (0.65 if j % 3 == 1 else 0.85)
    return tuple(int(255.0 * c + 0.5) for c in colorsys.hsv_to_rgb(hue, saturation, value))


def write_ego_labels_json(out, names, kind, dtype, frame="ego"):
    out.mkdir(parents=True, exist_ok=True)
    (out / "labels.json").write_text(json.dumps({
        "format": "bevforge-labels-v2", "dataset": "nuscenes", "dataset_version": "v1.0-mini",
        "view": {"frame": frame, "x_min_m": EGO_X0, "x_max_m": EGO_X1, "y_min_m": EGO_Y0,
                 "y_max_m": EGO_Y1, "resolution_m": EGO_RES, "nx": EGO_NX, "ny": EGO_NY},
        "layers": [{"name": n, "bit": i,
                    "sources": {"boxes": ["vehicle.*"]} if n.startswith("obj")
                    else {"map_polygons": ["drivable_area"]}} for i, n in enumerate(names)],
        "invalid_bit": len(names), "encoding": {"kind": kind, "dtype": dtype}}))


def ego_xy(i, j, panel=0, panel_width=EGO_NY * CELL):
    """Top-left figure pixel of cell [i, j]: i (x, forward) up, j (y, left) to the left."""
    return (MARGIN + panel * (panel_width + GAP) + (EGO_NY - 1 - j) * CELL,
            PANEL_TOP + (EGO_NX - 1 - i) * CELL)


def test_ego_labels_beyond_16_layers(tmp):
    out = tmp / "ego"
    write_ego_labels_json(out, EGO_LAYERS, "npy", "uint32")
    a = np.zeros((EGO_NX, EGO_NY), "<u4")
    a[:, :] = 1 << 0                       # map0 everywhere
    a[70, 30] |= 1 << 18                   # obj18 at x = 25.25 m ahead, y = 0.25 m
    a[30, 50] |= 1 << 1                    # map1 at x = 5.25 m, y = 10.25 m (left)
    a[5, 5] |= 1 << 19                     # obj19 behind-right: x = -7.25, y = -12.25
    a[0:4, 0:4] = 1 << EGO_INVALID
    b = np.zeros((EGO_NX, EGO_NY), "<u4")
    b[40:44, 10:12] = (1 << 12) | (1 << 3)  # object over map: obj12 shows
    np.save(out / "s1.npy", a)
    np.save(out / "s2.npy", b)

    fig = tmp / "ego.png"
    r = run(out / "s1.npy", "--out", fig)
    check(r.returncode == 0, f"ego view exit {r.returncode}: {r.stderr}")
    if r.returncode != 0:
        return
    image = Image.open(fig).convert("RGB")
    check(image.size == (EGO_FIG_W, EGO_FIG_H), f"ego figure {image.size}, expected "
          f"{(EGO_FIG_W, EGO_FIG_H)}")
    check(pixel(image, *ego_xy(70, 30)) == palette_colour(18), "obj18 (bit 18) cell not its colour")
    check(pixel(image, *ego_xy(30, 50)) == (227, 119, 194), "map1 (bit 1) cell not its colour")
    check(pixel(image, *ego_xy(5, 5)) == palette_colour(19), "obj19 cell not its colour")
    check(pixel(image, *ego_xy(2, 2)) == BLACK, "invalid cell not black")
    check(pixel(image, *ego_xy(40, 40)) == PALETTE[0], "map0 cell not grey")
    # The ego car: origin x = 0 (i = 20), y = 0 (j = 30) is panel pixel (60, 120);
    # its body covers ego x in [-1, 3.6] m, so ego (1, 0) -> panel (60, 116) is red.
    car_x, car_y = MARGIN + 60, PANEL_TOP + 116
    check(pixel(image, car_x, car_y) == RED, f"no ego car at {(car_x, car_y)}: "
          f"{pixel(image, car_x, car_y)}")
    ahead, left = ego_xy(70, 30), ego_xy(30, 50)
    check(ahead[1] < car_y, "a cell ahead is not above the car")
    check(left[0] < car_x, "a cell on the left is not left of the car")
    behind = ego_xy(5, 5)
    check(behind[0] > car_x and behind[1] > car_y, "a cell behind-right is not below-right")
    # The legend lists all 20 layers, INVALID and "no class".
    legend_x = MARGIN + EGO_NY * CELL + GAP
    for row in range(EGO_INVALID + 2):
        want = (PALETTE[0] if row == 0 else palette_colour(row) if row >= 16 else None) \
            if row < EGO_INVALID else (BLACK if row == EGO_INVALID else WHITE)
        if want is not None:
            got = pixel(image, legend_x + 3, PANEL_TOP + row * 16 + 3)
            check(got == want, f"legend row {row}: {got}, expected {want}")
    got = pixel(image, legend_x + 3, PANEL_TOP + (EGO_INVALID + 2) * 16 + 3)
    check(got == RED, f"legend row after 'no class' is not the red ego car: {got}")

    # The composite stacks objects over map layers.
    r = run(out / "s2.npy", "--out", tmp / "ego2.png")
    check(r.returncode == 0, f"ego view s2 exit {r.returncode}: {r.stderr}")
    image2 = Image.open(tmp / "ego2.png").convert("RGB")
    # obj12 is bit 12: the paper palette's entry 12.
    check(pixel(image2, *ego_xy(41, 11)) == (255, 152, 150), "obj12 is not drawn over map3")

    r = run(out, "--stats")
    check(r.returncode == 0, f"ego --stats exit {r.returncode}: {r.stderr}")
    stack = np.stack([a, b]).astype(np.uint64)
    visible = (stack >> EGO_INVALID) & 1 == 0
    for c, name in enumerate(EGO_LAYERS):
        count = int(((stack >> c) & 1 == 1)[visible].sum())
        line = [l for l in r.stdout.splitlines() if l.split()[:2] == [str(c), name]]
        check(len(line) == 1 and line[0].split()[2] == str(count),
              f"ego --stats {name}: expected {count} in {line}")

    r = run(out / "s1.npy", "--layers", "obj18,map1", "--out", tmp / "ego-layers.png")
    check(r.returncode == 0, f"ego --layers exit {r.returncode}: {r.stderr}")
    layers = Image.open(tmp / "ego-layers.png").convert("RGB")
    check(layers.size[0] == EGO_FIG_W + EGO_NY * CELL + GAP, f"ego layers size {layers.size}")
    check(pixel(layers, *ego_xy(70, 30, 0)) == palette_colour(18), "panel 0 is not obj18")
    check(pixel(layers, *ego_xy(70, 31, 0)) == WHITE, "panel 0 shows more than obj18")
    check(pixel(layers, *ego_xy(30, 50, 1)) == (227, 119, 194), "panel 1 is not map1")

    r = run(out, "--grid", 2, "--out", tmp / "ego-sheet.png")
    check(r.returncode == 0, f"ego --grid exit {r.returncode}: {r.stderr}")
    sheet = Image.open(tmp / "ego-sheet.png").convert("RGB")
    check(sheet.size == (2 * EGO_FIG_W + GAP, EGO_FIG_H), f"ego sheet size {sheet.size}")
    x, y = ego_xy(41, 11)
    check(pixel(sheet, EGO_FIG_W + GAP + x, y) == (255, 152, 150), "ego sheet tile 2 is not s2")

    # A PNG-encoded ego label (<= 15 layers) goes the same way.
    png_out = tmp / "ego-png"
    write_ego_labels_json(png_out, ["map0", "obj1"], "png16", "uint16")
    c = np.zeros((EGO_NX, EGO_NY), np.uint16)
    c[70, 30] = 1 << 1
    write_label(png_out / "t.png", c)
    r = run(png_out / "t.png", "--out", tmp / "ego-png.png")
    check(r.returncode == 0, f"ego png exit {r.returncode}: {r.stderr}")
    check(pixel(Image.open(tmp / "ego-png.png").convert("RGB"), *ego_xy(70, 30)) ==
          (227, 119, 194), "png ego cell not at the forward-up place")

    # Bad input: a truncated .npy is named, exit 2, no figure.
    data = (out / "s1.npy").read_bytes()
    (out / "s3.npy").write_bytes(data[: len(data) // 2])
    r = run(out / "s3.npy", "--out", tmp / "never-ego.png")
    check(r.returncode == 2 and "s3.npy" in r.stderr, f"truncated npy: {r.returncode} {r.stderr}")
    check(not (tmp / "never-ego.png").exists(), "a figure was written for a truncated npy")
    # A layer set that does not fit its dtype is refused by field.
    write_ego_labels_json(tmp / "ego-bad", EGO_LAYERS, "png16", "uint16")
    np.save(tmp / "ego-bad" / "x.npy", a)
    r = run(tmp / "ego-bad" / "x.npy", "--out", tmp / "never-ego.png")
    check(r.returncode == 2 and "encoding" in r.stderr, f"png16 with 20 layers: {r.stderr}")


def quaternion_matrix(wxyz):
    w, x, y, z = wxyz
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def test_ego_camera_frusta_from_dataroot(tmp):
    """`view --dataroot` on an lss label: the CAM_FRONT field-of-view lines pass
    where the tables put them (the ray through u = 0 and u = width from fx, cx,
    computed here from calibrated_sensor.json), and not without --dataroot."""
    root, out = tmp / "nu-root", tmp / "nu-lss"
    r = subprocess.run([BINARY, "synth", "nuscenes", root, "--scenes", "2", "--samples", "2"],
                       capture_output=True, text=True, timeout=300)
    check(r.returncode == 0, f"synth: {r.stderr}")
    r = subprocess.run([BINARY, "generate", "nuscenes", "--dataroot", root, "--version",
                        "v1.0-mini", "--out", out, "--preset", "lss", "--quiet"],
                       capture_output=True, text=True, timeout=300)
    check(r.returncode == 0, f"generate lss: {r.stderr}")
    if r.returncode != 0:
        return
    meta = json.loads((out / "labels.json").read_text())["view"]
    label = sorted(out.glob("*.png"))[0]
    tables = root / "v1.0-mini"
    sensors = {s["token"]: s["channel"] for s in json.loads((tables / "sensor.json").read_text())}
    calibrated = {c["token"]: c for c in json.loads((tables / "calibrated_sensor.json").read_text())}
    front = [d for d in json.loads((tables / "sample_data.json").read_text())
             if d["sample_token"] == label.stem and d["is_key_frame"]
             and sensors[calibrated[d["calibrated_sensor_token"]]["sensor_token"]] == "CAM_FRONT"]
    check(len(front) == 1, f"CAM_FRONT keyframes of {label.stem}: {len(front)}")
    if len(front) != 1:
        return
    sensor = calibrated[front[0]["calibrated_sensor_token"]]
    k = np.array(sensor["camera_intrinsic"])
    rotation = quaternion_matrix(sensor["rotation"])
    origin = np.array(sensor["translation"])[:2]

    def to_pixel(x, y):  # ego (x, y) -> figure pixel, forward up, left left
        return (MARGIN + (meta["y_max_m"] - y) / meta["resolution_m"] * CELL,
                PANEL_TOP + (meta["x_max_m"] - x) / meta["resolution_m"] * CELL)

    with_root, without = tmp / "frusta.png", tmp / "no-frusta.png"
    r = run(label, "--dataroot", root, "--out", with_root)
    check(r.returncode == 0, f"view --dataroot lss: {r.stderr}")
    r = run(label, "--out", without)
    check(r.returncode == 0, f"view lss: {r.stderr}")
    if not (with_root.exists() and without.exists()):
        return
    a = np.asarray(Image.open(with_root).convert("RGB")).astype(int)
    b = np.asarray(Image.open(without).convert("RGB")).astype(int)
    magenta = np.array([255, 0, 255])
    for u in (0.0, float(front[0]["width"])):
        ray = rotation @ np.array([(u - k[0][2]) / k[0][0], 0.0, 1.0])
        direction = ray[:2] / np.linalg.norm(ray[:2])
        for distance in (8.0, 15.0):
            px, py = to_pixel(*(origin + distance * direction))
            x, y = int(round(px)), int(round(py))
            # A 1 px line: within a pixel of the computed point.
            near_a = (a[y - 1:y + 2, x - 1:x + 2] == magenta).all(axis=2).any()
            near_b = (b[y - 1:y + 2, x - 1:x + 2] == magenta).all(axis=2).any()
            check(near_a, f"no CAM_FRONT FoV line near {(x, y)} (u = {u}, {distance} m)")
            check(not near_b, f"a FoV line without --dataroot at {(x, y)}")

    # --scene: the scene's samples in time order (the sample.json chain), one tile each.
    scenes = json.loads((tables / "scene.json").read_text())
    samples = {x["token"]: x for x in json.loads((tables / "sample.json").read_text())}
    scene = [x for x in scenes if x["name"] == "scene-0002"][0]
    chain, token = [], scene["first_sample_token"]
    while token:
        chain.append(token)
        token = samples[token]["next"]
    r = run(out, "--scene", "scene-0002", "--dataroot", root, "--columns", 1,
            "--out", tmp / "scene.png")
    check(r.returncode == 0 and f"{len(chain)} labels" in r.stdout, f"--scene: {r.stdout} {r.stderr}")
    singles = []
    for i, token in enumerate(chain):
        r = run(out / f"{token}.png", "--dataroot", root, "--out", tmp / f"single{i}.png")
        singles.append(np.asarray(Image.open(tmp / f"single{i}.png").convert("RGB")))
    if (tmp / "scene.png").exists() and len(singles) == len(chain):
        sheet = np.asarray(Image.open(tmp / "scene.png").convert("RGB"))
        h = singles[0].shape[0]
        for i, single in enumerate(singles):
            tile = sheet[i * (h + GAP): i * (h + GAP) + h, : single.shape[1]]
            check(np.array_equal(tile, single), f"--scene tile {i} is not sample {chain[i]}")
    r = run(out, "--scene", "scene-0042", "--dataroot", root, "--out", tmp / "never-scene.png")
    check(r.returncode == 1 and "scene-0042" in r.stderr, f"unknown --scene: {r.stderr}")


def test_argoverse_ego_frusta_from_dataroot(tmp):
    """Argoverse lss labels: the ring_front_center field of view lies where
    vehicle_calibration_info.json and the log's JPEG width put it."""
    root, out = tmp / "av-ego-root", tmp / "av-ego"
    r = subprocess.run([BINARY, "synth", "argoverse", root, "--logs", "1", "--frames", "1"],
                       capture_output=True, text=True, timeout=300)
    check(r.returncode == 0, f"synth argoverse: {r.stderr}")
    r = subprocess.run([BINARY, "generate", "argoverse", "--root", root, "--splits", "train1",
                        "--preset", "lss", "--out", out, "--quiet"],
                       capture_output=True, text=True, timeout=300)
    check(r.returncode == 0, f"generate argoverse lss: {r.stderr}")
    labels = sorted(out.glob("train1/*/*.png"))
    check(len(labels) == 1, f"Argoverse ego labels: {labels}")
    if r.returncode != 0 or len(labels) != 1:
        return
    meta = json.loads((out / "labels.json").read_text())["view"]
    log_dir = root / "train1" / labels[0].parent.name
    calibration = json.loads((log_dir / "vehicle_calibration_info.json").read_text())
    camera = [c["value"] for c in calibration["camera_data_"]
              if c["key"] == "image_raw_ring_front_center"][0]
    width = Image.open(sorted((log_dir / "ring_front_center").glob("*.jpg"))[0]).size[0]
    rotation = quaternion_matrix(camera["vehicle_SE3_camera_"]["rotation"]["coefficients"])
    origin = np.array(camera["vehicle_SE3_camera_"]["translation"])[:2]
    fig = tmp / "av-ego.png"
    r = run(labels[0], "--dataroot", root, "--out", fig)
    check(r.returncode == 0, f"view Argoverse ego --dataroot: {r.stderr}")
    if r.returncode != 0:
        return
    a = np.asarray(Image.open(fig).convert("RGB")).astype(int)
    for u in (0.0, float(width)):
        ray = rotation @ np.array([(u - camera["focal_center_x_px_"]) /
                                   camera["focal_length_x_px_"], 0.0, 1.0])
        x_m, y_m = origin + 10.0 * ray[:2] / np.linalg.norm(ray[:2])
        x = int(round(MARGIN + (meta["y_max_m"] - y_m) / meta["resolution_m"] * CELL))
        y = int(round(PANEL_TOP + (meta["x_max_m"] - x_m) / meta["resolution_m"] * CELL))
        check((a[y - 1:y + 2, x - 1:x + 2] == [255, 0, 255]).all(axis=2).any(),
              f"no ring_front_center FoV line near {(x, y)} (u = {u})")


def test_bad_inputs(tmp):
    out = tmp / "bad"
    write_labels_json(out)
    rgb = np.full((ROWS, COLS, 3), 128, np.uint8)
    Image.fromarray(rgb, "RGB").save(out / "rgb8.png")
    write_label(out / "small.png", np.zeros((98, 100), np.uint16))
    write_label(out / "good.png", np.zeros((ROWS, COLS), np.uint16))
    data = (out / "good.png").read_bytes()
    (out / "truncated.png").write_bytes(data[: len(data) // 2])
    (out / "text.png").write_text("not a png at all")
    write_label(out / "foreign16.png", np.full((ROWS, COLS), 0x8000, np.uint16))
    for name in ["rgb8.png", "small.png", "truncated.png", "text.png", "foreign16.png"]:
        fig = tmp / f"{name}.fig.png"
        r = run(out / name, "--out", fig)
        check(r.returncode == 2, f"{name}: exit {r.returncode}, expected 2 ({r.stderr})")
        check(name in r.stderr, f"{name}: stderr does not name the file: {r.stderr!r}")
        check(not fig.exists(), f"{name}: a figure was written anyway")
    # A grid that reaches a bad file fails the same way, with no sheet.
    r = run(out, "good", "rgb8", "--out", tmp / "bad-sheet.png")
    check(r.returncode == 2 and "rgb8.png" in r.stderr, f"bad file in sheet: {r.stderr}")
    check(not (tmp / "bad-sheet.png").exists(), "contact sheet written despite a bad label")
    # A broken labels.json is named too.
    (out / "labels.json").write_text('{"dataset": "nuscenes"}')
    r = run(out / "good.png", "--out", tmp / "x.png")
    check(r.returncode == 2 and "labels.json" in r.stderr and "grid" in r.stderr,
          f"bad labels.json: {r.returncode} {r.stderr}")


def test_nuscenes_camera_overlay(tmp):
    root = FIXTURES / "nuscenes-real-sample"
    if not (root / "v1.0-mini" / "sample_data.json").exists():
        print("skip: nuScenes fixture absent")
        return
    records = json.loads((root / "v1.0-mini" / "sample_data.json").read_text())
    front = [r for r in records if "CAM_FRONT/" in r["filename"]][0]
    out = tmp / "nu"
    write_labels_json(out)
    label = np.full((ROWS, COLS), 1 << 7, np.uint16)  # trailer-red ground everywhere
    write_label(out / f"{front['token']}.png", label)
    fig_path = tmp / "nu.png"
    r = run(out / f"{front['token']}.png", "--dataroot", root, "--out", fig_path)
    check(r.returncode == 0, f"nuScenes overlay exit {r.returncode}: {r.stderr}")
    if r.returncode != 0:
        return
    fig = np.asarray(Image.open(fig_path).convert("RGB")).astype(float)
    cam_w = round(front["width"] * ROWS * CELL / front["height"])  # 1600x900 -> 697
    cam_x = FIG_W - MARGIN + GAP
    check(fig.shape[1] == cam_x + cam_w + MARGIN, f"camera panel width: figure {fig.shape}")
    raw = Image.open(root / front["filename"]).convert("RGB").resize((cam_w, ROWS * CELL),
                                                                    Image.BOX)
    raw = np.asarray(raw).astype(float)
    panel = fig[PANEL_TOP:PANEL_TOP + ROWS * CELL, cam_x:cam_x + cam_w]
    # The road in front of the car (bottom centre) is ground inside the grid: it turns red.
    h, w = panel.shape[:2]
    road = (slice(int(h * 0.80), int(h * 0.95)), slice(int(w * 0.4), int(w * 0.6)))
    redness = lambda a: (a[..., 0] - a[..., 1]).mean()
    check(redness(panel[road]) > redness(raw[road]) + 40,
          f"road not tinted: {redness(panel[road]):.1f} vs raw {redness(raw[road]):.1f}")
    # The sky (top rows) is above the horizon and keeps its colours.
    sky = (slice(0, int(h * 0.15)), slice(0, w))
    check(np.abs(panel[sky] - raw[sky]).mean() < 4, "sky changed by the overlay")


def test_argoverse_camera_overlay(tmp):
    log = FIXTURES / "argoverse-real-sweep" / "d60558d2-d1aa-34ee-a902-e061e346e02a"
    jpg = log / "ring_front_center" / "ring_front_center_315971347819783000.jpg"
    if not jpg.exists():
        print("skip: Argoverse fixture absent")
        return
    root = tmp / "av-root" / "train"
    root.mkdir(parents=True)
    (root / log.name).symlink_to(log)  # the fixture log, placed in a split folder
    out = tmp / "av"
    write_labels_json(out, "argoverse", "argoverse-1.1", ARGOVERSE)
    key = f"train/{log.name}/ring_front_center/ring_front_center_315971347819783000"
    write_label(out / f"{key}.png", np.full((ROWS, COLS), 1 << 7, np.uint16))
    fig_path = tmp / "av.png"
    r = run(out / f"{key}.png", "--dataroot", tmp / "av-root", "--out", fig_path)
    check(r.returncode == 0, f"Argoverse overlay exit {r.returncode}: {r.stderr}")
    if r.returncode == 0:
        w = Image.open(fig_path).size[0]
        check(w == FIG_W + GAP + round(1920 * ROWS * CELL / 1200), f"Argoverse figure width {w}")


def main():
    if not BINARY or not os.path.exists(BINARY):
        print("BEV_BINARY not set or missing")
        return 1
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="bevforge-view-cli-"))
    try:
        test_figure_stats_sheet_layers(tmp)
        test_bad_inputs(tmp)
        test_ego_labels_beyond_16_layers(tmp)
        test_ego_camera_frusta_from_dataroot(tmp)
        test_argoverse_ego_frusta_from_dataroot(tmp)
        test_nuscenes_camera_overlay(tmp)
        test_argoverse_camera_overlay(tmp)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"{len(failures)} failures")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
