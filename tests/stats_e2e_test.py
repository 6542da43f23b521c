"""`bevforge stats` on real generate output: the class frequencies, priors and
weights over visible cells equal counts computed here with numpy from the PNG
layout; a shards-only output gives the same numbers; stats.yaml holds the
paper's `class_weights` / `prior` lines."""
import json
import math
import os
import pathlib
import re
import shutil
import subprocess
import sys
import tempfile

import numpy as np
from PIL import Image

BINARY = os.environ["BEV_BINARY"]
VERSION = "v1.0-mini"


def run(*args):
    proc = subprocess.run([BINARY, *map(str, args)], capture_output=True, text=True)
    if proc.returncode != 0:
        raise AssertionError(f"{args} exited {proc.returncode}\n{proc.stdout}\n{proc.stderr}")
    return proc


def main():
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="bevforge-stats-"))
    try:
        data = tmp / "nuscenes"
        run("synth", "nuscenes", data, "--scenes", 2, "--samples", 3, "--seed", 21, "--version", VERSION)
        png = tmp / "png"
        run("generate", "nuscenes", "--dataroot", data, "--version", VERSION, "--out", png,
            "--quiet", "--jobs", 2)
        classes = json.loads((png / "labels.json").read_text())["classes"]
        n = len(classes)
        positive = np.zeros(n, dtype=np.int64)
        visible = 0
        files = sorted(png.glob("*.png"))
        assert len(files) == 36, len(files)
        for path in files:
            value = np.array(Image.open(path), dtype=np.int64)
            ok = ((value >> n) & 1) == 0
            visible += int(ok.sum())
            for c in range(n):
                positive[c] += int((((value >> c) & 1) == 1)[ok].sum())
        assert visible > 0 and positive[0] > 0, (visible, positive)

        printed = run("stats", png).stdout
        assert "drivable_area" in printed, printed
        stats = json.loads((png / "stats.json").read_text())
        assert stats["visible_cells"] == visible and stats["labels"] == 36
        for c, entry in enumerate(stats["classes"]):
            assert entry["name"] == classes[c]["name"] and entry["positive_cells"] == positive[c], entry
            prior = positive[c] / visible
            assert math.isclose(entry["prior"], prior, rel_tol=1e-12), entry
            weight = math.sqrt(1 / prior) if positive[c] else 0.0
            assert math.isclose(entry["weight"], weight, rel_tol=1e-12), entry
        yaml = (png / "stats.yaml").read_text()
        weights = [float(v) for v in re.search(r"^class_weights: \[(.*)\]$", yaml, re.M).group(1).split(",")]
        priors = [float(v) for v in re.search(r"^prior: \[(.*)\]$", yaml, re.M).group(1).split(",")]
        assert len(weights) == n and len(priors) == n
        for c in range(n):
            assert math.isclose(priors[c], positive[c] / visible, rel_tol=1e-5), (c, priors[c])
            expected = math.sqrt(visible / positive[c]) if positive[c] else 0.0
            assert math.isclose(weights[c], expected, rel_tol=1e-5), (c, weights[c])

        shards = tmp / "shards"
        run("generate", "nuscenes", "--dataroot", data, "--version", VERSION, "--out", shards,
            "--quiet", "--jobs", 2, "--format", "shards", "--shard-samples", 7)
        assert "shards/manifest.json" in run("stats", shards).stdout
        from_shards = json.loads((shards / "stats.json").read_text())
        assert from_shards["classes"] == stats["classes"], "shards and PNG layout disagree"
        print("stats e2e: ok")
        return 0
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
