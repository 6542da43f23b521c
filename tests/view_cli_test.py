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
        test_nuscenes_camera_overlay(tmp)
        test_argoverse_camera_overlay(tmp)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"{len(failures)} failures")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
