"""`bevforge view --html`: the gallery page opened in headless Chromium from
file://. Checks that every <img> decodes, that the page's self-test unticks and
re-ticks each class checkbox with the canvas pixels following (the counts it
reports are compared with counts numpy makes from the labels), and that the
image check fails when a thumbnail is missing. Exit 77 (CTest skip) when no
Chromium can be found or installed. Run by CTest with /usr/bin/python3."""
import html.parser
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
NAMES = ["drivable_area", "vehicle", "pedestrian", "large_vehicle", "bicycle", "bus",
         "trailer", "motorcycle"]  # Argoverse: INVALID is bit 8
INVALID = len(NAMES)
ROWS, COLS = 196, 200
SKIP = 77


def find_chromium():
    for name in ("/usr/bin/chromium", "/usr/bin/chromium-browser"):
        if os.path.exists(name):
            return name
    # One try at the Debian package (needs root and a reachable mirror).
    print("chromium missing: trying `apt-get install -y chromium` once")
    try:
        subprocess.run(["apt-get", "install", "-y", "chromium"], capture_output=True, timeout=900)
    except (OSError, subprocess.SubprocessError) as error:
        print("apt-get failed:", error)
    return "/usr/bin/chromium" if os.path.exists("/usr/bin/chromium") else None


def write_set(out):
    out.mkdir(parents=True)
    (out / "labels.json").write_text(json.dumps({
        "dataset": "argoverse", "dataset_version": "argoverse-1.1",
        "grid": {"x_min_m": -25.0, "z_min_m": 1.0, "resolution_m": 0.25, "rows": ROWS,
                 "cols": COLS},
        "classes": [{"name": n, "bit": i} for i, n in enumerate(NAMES)],
        "invalid_bit": INVALID}))
    rng = np.random.default_rng(42)
    labels = {}
    for i in range(3):
        values = np.zeros((ROWS, COLS), np.uint16)
        values[rng.integers(0, ROWS, 4000), rng.integers(0, COLS, 4000)] |= 1 << 0
        for c in range(1, INVALID):
            r, k = int(rng.integers(0, ROWS - 12)), int(rng.integers(0, COLS - 12))
            values[r:r + 8 + c, k:k + 6] |= 1 << c
        values[:, : 20 + 10 * i] |= 1 << INVALID
        key = f"train/log{i}/ring_front_center/ring_front_center_{1000 + i}"
        path = out / f"{key}.png"
        path.parent.mkdir(parents=True)
        Image.fromarray(values).save(path)
        labels[key] = values
    return labels


# A v2 ego set of 20 layers (.npy): layers 0..9 from boxes, 10..19 from map
# polygons; the composite draws the objects over the map layers all the same.
EGO_NAMES = [f"obj{k}" for k in range(10)] + [f"map{k}" for k in range(10, 20)]
EGO_INVALID = len(EGO_NAMES)
EGO_NX, EGO_NY = 60, 40
EGO_ORDER = list(range(10, 20)) + list(range(10))  # bottom first: map layers, then objects


def write_ego_set(out):
    out.mkdir(parents=True)
    (out / "labels.json").write_text(json.dumps({
        "format": "bevforge-labels-v2", "dataset": "nuscenes", "dataset_version": "v1.0-mini",
        "view": {"frame": "ego", "x_min_m": -15.0, "x_max_m": 15.0, "y_min_m": -10.0,
                 "y_max_m": 10.0, "resolution_m": 0.5, "nx": EGO_NX, "ny": EGO_NY},
        "layers": [{"name": n, "bit": i,
                    "sources": {"boxes": ["vehicle.*"]} if n.startswith("obj")
                    else {"map_polygons": ["drivable_area"]}} for i, n in enumerate(EGO_NAMES)],
        "invalid_bit": EGO_INVALID, "encoding": {"kind": "npy", "dtype": "uint32"}}))
    rng = np.random.default_rng(7)
    labels = {}
    for i in range(2):
        values = np.zeros((EGO_NX, EGO_NY), "<u4")
        for c in range(EGO_INVALID):
            r, k = int(rng.integers(0, EGO_NX - 8)), int(rng.integers(0, EGO_NY - 8))
            values[r:r + 3 + c % 5, k:k + 4] |= np.uint32(1 << c)
        values[:, : 3 + i] |= np.uint32(1 << EGO_INVALID)
        np.save(out / f"sample{i}.npy", values)
        labels[f"sample{i}"] = values.astype(np.uint64)
    return labels


def expected_counts(labels, invalid=INVALID, order=None):
    """Canvas pixels per toggle colour with everything ticked: INVALID wins, else
    the highest class set (one canvas pixel per cell)."""
    order = list(range(invalid)) if order is None else order
    counts = [0] * (invalid + 1)
    for values in labels.values():
        is_invalid = (values >> invalid) & 1 == 1
        counts[invalid] += int(is_invalid.sum())
        top = np.full(values.shape, -1)
        for c in order:  # bottom first: the last set one wins
            top[((values >> c) & 1) == 1] = c
        for c in range(invalid):
            counts[c] += int(((top == c) & ~is_invalid).sum())
    return counts


class BodyAndLog(html.parser.HTMLParser):
    def __init__(self):
        super().__init__()
        self.body = {}
        self.log = ""
        self._in_log = False

    def handle_starttag(self, tag, attrs):
        if tag == "body":
            self.body = dict(attrs)
        self._in_log = tag == "pre" and dict(attrs).get("id") == "selftest-log"

    def handle_endtag(self, tag):
        self._in_log = False

    def handle_data(self, data):
        if self._in_log:
            self.log += data


def chromium_args(chromium, profile):
    return [chromium, "--headless", "--no-sandbox", "--disable-gpu",
            "--disable-background-networking", "--disable-component-update", "--disable-sync",
            "--no-first-run", f"--user-data-dir={profile}", "--virtual-time-budget=5000"]


def dump_dom(chromium, profile, url):
    r = subprocess.run(chromium_args(chromium, profile) + ["--dump-dom", url],
                       capture_output=True, text=True, timeout=180)
    parser = BodyAndLog()
    parser.feed(r.stdout)
    return parser, r


def main():
    if not BINARY or not os.path.exists(BINARY):
        print("BEV_BINARY not set or missing")
        return 1
    chromium = find_chromium()
    if chromium is None:
        print("SKIP: no Chromium (install the Debian package `chromium`)")
        return SKIP
    failures = []

    def check(condition, message):
        if not condition:
            failures.append(message)
            print("FAIL:", message)

    tmp = pathlib.Path(tempfile.mkdtemp(prefix="bevforge-view-gallery-"))
    try:
        labels = write_set(tmp / "labels")
        gallery = tmp / "gallery"
        r = subprocess.run([BINARY, "view", tmp / "labels", "--html", gallery],
                           capture_output=True, text=True, timeout=300)
        check(r.returncode == 0, f"view --html exit {r.returncode}: {r.stderr}")
        if r.returncode != 0:
            return 1
        page = (gallery / "index.html").read_text()
        check("http://" not in page and "https://" not in page, "page refers to the network")
        thumbs = sorted((gallery / "thumbs").glob("*.png"))
        check(len(thumbs) == 3 and len(list((gallery / "figures").glob("*.png"))) == 3,
              f"expected 3 thumbnails and 3 figures, found {len(thumbs)}")

        url = (gallery / "index.html").as_uri() + "?selftest=1"
        parsed, run = dump_dom(chromium, tmp / "profile", url)
        check(parsed.body.get("data-images-loaded") == "all",
              f"images not all loaded: {parsed.body} {run.stderr[-2000:]}")
        check(parsed.body.get("data-selftest") == "pass",
              f"self-test: {parsed.body.get('data-selftest')}\n{parsed.log}")
        expected = expected_counts(labels)
        lines = parsed.log.strip().splitlines()
        check(len(lines) == INVALID + 1, f"self-test log has {len(lines)} lines:\n{parsed.log}")
        for bit, line in enumerate(lines):
            fields = dict(f.split("=") for f in line.split() if "=" in f)
            check(line.startswith(f"toggle {bit} ") and line.endswith(" ok"), f"toggle: {line}")
            check(fields.get("before") == str(expected[bit]),
                  f"toggle {bit}: canvas has {fields.get('before')} pixels, numpy {expected[bit]}")
            check(fields.get("after") == "0", f"toggle {bit} off left pixels: {line}")

        shot = tmp / "shot.png"
        subprocess.run(chromium_args(chromium, tmp / "profile2") +
                       ["--window-size=1400,1000", f"--screenshot={shot}",
                        (gallery / "index.html").as_uri()],
                       capture_output=True, timeout=180)
        check(shot.exists(), "no screenshot")
        if shot.exists():
            colours = np.asarray(Image.open(shot).convert("RGB")).reshape(-1, 3)
            check(len(np.unique(colours, axis=0)) > 20, "screenshot is (nearly) blank")

        # A v2 ego set of 20 layers: a checkbox per layer, counts as numpy's
        # with objects over map layers, canvases ny wide and nx high (forward up).
        ego_labels = write_ego_set(tmp / "ego")
        ego_gallery = tmp / "ego-gallery"
        r = subprocess.run([BINARY, "view", tmp / "ego", "--html", ego_gallery],
                           capture_output=True, text=True, timeout=300)
        check(r.returncode == 0, f"ego view --html exit {r.returncode}: {r.stderr}")
        ego_page = (ego_gallery / "index.html").read_text()
        check(f'width="{EGO_NY}" height="{EGO_NX}"' in ego_page, "ego canvas is not ny x nx")
        parsed, run = dump_dom(chromium, tmp / "profile-ego",
                               (ego_gallery / "index.html").as_uri() + "?selftest=1")
        check(parsed.body.get("data-selftest") == "pass",
              f"ego self-test: {parsed.body.get('data-selftest')}\n{parsed.log}")
        ego_expected = expected_counts(ego_labels, EGO_INVALID, EGO_ORDER)
        ego_lines = parsed.log.strip().splitlines()
        check(len(ego_lines) == EGO_INVALID + 1, f"ego self-test log: {len(ego_lines)} lines")
        for bit, line in enumerate(ego_lines):
            fields = dict(f.split("=") for f in line.split() if "=" in f)
            check(fields.get("before") == str(ego_expected[bit]),
                  f"ego toggle {bit}: canvas {fields.get('before')}, numpy {ego_expected[bit]}")

        # The image check must be able to fail: drop one thumbnail.
        thumbs[0].unlink()
        parsed, _ = dump_dom(chromium, tmp / "profile3", (gallery / "index.html").as_uri())
        check(parsed.body.get("data-images-loaded") == "missing:1",
              f"missing thumbnail not noticed: {parsed.body}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"{len(failures)} failures")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
