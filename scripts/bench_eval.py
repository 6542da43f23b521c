#!/usr/bin/python3
"""Speed of `bevforge eval` (README "Speed"). Generates the bench data of
scripts/bench.sh (4 scenes x 40 samples, 6 cameras, dense synthetic city) unless
it exists, makes predictions for --labels N of its camera labels and times
`bevforge eval` end to end (wall clock, process start included), best of
--repeat. Predictions per class: "smooth" = a box-blurred copy of the label
plus box-blurred noise (what an upsampling decoder's sigmoid looks like; 8-bit
PNGs of ~11 KB as PIL writes them), "noisy" = plus independent per-cell noise of up to 0.08 (the
worst case for PNG: ~25 KB each); as an 8-bit PNG per layer
(<key>.<layer>.png) and as float16 .npy.

usage: scripts/bench_eval.py --bevforge build/tools/bevforge [--labels 480] [--jobs 1] [--repeat 3]
"""
import argparse
import json
import os
import pathlib
import resource
import shutil
import subprocess
import sys
import time

import numpy as np
from PIL import Image


def blur(plane, radius):
    # Box blur by cumulative sums along both axes.
    k = 2 * radius + 1
    p = np.pad(plane, radius, mode="edge").cumsum(0).cumsum(1)
    p = np.pad(p, ((1, 0), (1, 0)))
    return (p[k:, k:] - p[:-k, k:] - p[k:, :-k] + p[:-k, :-k]) / (k * k)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bevforge", required=True)
    ap.add_argument("--work", default=os.environ.get("BENCH_DIR", "/tmp/bevforge-bench"))
    ap.add_argument("--labels", type=int, default=480)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    bin_ = args.bevforge
    work = pathlib.Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    data = work / "nuscenes"
    if not data.exists():
        subprocess.run([bin_, "synth", "nuscenes", data, "--scenes", "4", "--samples", "40", "--seed", "7",
                        "--version", "v1.0-mini"], check=True, stdout=subprocess.DEVNULL)
    labels = work / "eval-labels"
    if not (labels / "labels.json").exists():
        shutil.rmtree(labels, ignore_errors=True)
        subprocess.run([bin_, "generate", "nuscenes", "--dataroot", data, "--version", "v1.0-mini",
                        "--out", labels, "--quiet"], check=True, stdout=subprocess.DEVNULL)
    meta = json.loads((labels / "labels.json").read_text())
    names = [c["name"] for c in meta["classes"]]
    n = len(names)
    keys = sorted(p.stem for p in labels.glob("*.png"))[: args.labels]
    subset = work / f"eval-subset-{len(keys)}"
    preds = {kind: (work / f"eval-pred-{kind}-png-{len(keys)}", work / f"eval-pred-{kind}-npy-{len(keys)}")
             for kind in ("smooth", "noisy")}
    if not (subset / "labels.json").exists():
        dirs = [subset] + [d for pair in preds.values() for d in pair]
        for d in dirs:
            shutil.rmtree(d, ignore_errors=True)
            d.mkdir()
        rng = np.random.default_rng(1)
        for key in keys:
            shutil.copy(labels / f"{key}.png", subset / f"{key}.png")
            bits = np.array(Image.open(labels / f"{key}.png"), dtype=np.int64)
            for kind, (png_pred, npy_pred) in preds.items():
                scores = np.empty((n,) + bits.shape, dtype=np.float32)
                for c in range(n):
                    gt = ((bits >> c) & 1).astype(np.float64)
                    if kind == "smooth":
                        s = np.clip(0.85 * blur(gt, 2) + 0.15 * blur(rng.random(gt.shape), 3), 0, 1)
                    else:
                        s = np.clip(0.85 * blur(gt, 2) + rng.random(gt.shape) * 0.08, 0, 1)
                    scores[c] = s
                    Image.fromarray(np.round(s * 255).astype(np.uint8), mode="L").save(
                        png_pred / f"{key}.{names[c]}.png")
                np.save(npy_pred / f"{key}.npy", scores.astype(np.float16))
        shutil.copy(labels / "labels.json", subset / "labels.json")  # last: marks the set complete

    def best(pred, protocol, extra=()):
        # CPU time of the child (user + sys): this machine is shared, and
        # wall time there measures the neighbours as much as the tool.
        cpu, wall = [], []
        for _ in range(args.repeat):
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            start = time.perf_counter()
            subprocess.run([bin_, "eval", "--labels", subset, "--pred", pred, "--protocol", protocol,
                            "--jobs", str(args.jobs), *extra], check=True, stdout=subprocess.DEVNULL)
            wall.append(time.perf_counter() - start)
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpu.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
        return min(cpu), min(wall)

    print(f"bevforge eval, {len(keys)} camera labels (196x200, {n} classes), --jobs {args.jobs}, best of {args.repeat}:")
    for kind, (png_pred, npy_pred) in preds.items():
        for label, pred, protocol, extra in [
            ("8-bit PNG per class, --protocol pon", png_pred, "pon", ()),
            ("8-bit PNG per class, --protocol all", png_pred, "all", ()),
            ("8-bit PNG per class, --protocol all --plots", png_pred, "all", ("--plots", str(work / "eval-plots"))),
            ("float16 .npy,        --protocol pon", npy_pred, "pon", ()),
            ("float16 .npy,        --protocol all", npy_pred, "all", ()),
        ]:
            cpu, wall = best(pred, protocol, extra)
            print(f"  {kind:6s} {label}: {len(keys) / cpu:6.0f} labels per CPU-second "
                  f"({cpu:.2f} s CPU, {wall:.2f} s wall)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
