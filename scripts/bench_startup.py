#!/usr/bin/python3
"""What a short bevforge run pays before and around its work: `--version`, and
a small `generate nuscenes` (1 scene x 4 samples, lss preset, --jobs 1), wall
and CPU (user + sys) per run. With --baseline, the two binaries alternate, so
a shared machine's drift hits both alike.

  scripts/bench_startup.py --bevforge build/tools/bevforge [--baseline OLD] [--runs 5]
"""
import argparse
import os
import pathlib
import shutil
import subprocess
import tempfile
import time


def timed(cmd):
    """(wall s, CPU s) of one run; raises when it fails."""
    before = os.times()
    start = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - start
    after = os.times()
    cpu = (after.children_user - before.children_user) + (after.children_system - before.children_system)
    return wall, cpu


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--bevforge", default="build/tools/bevforge")
    parser.add_argument("--baseline", help="another bevforge binary, run alternately")
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args()
    binaries = {"this": args.bevforge}
    if args.baseline:
        binaries = {"baseline": args.baseline, "this": args.bevforge}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        ds = tmp / "ds"
        subprocess.run([args.bevforge, "synth", "nuscenes", ds, "--scenes", "1", "--samples", "4"],
                       check=True, stdout=subprocess.DEVNULL)
        results = {(name, what): [] for name in binaries for what in ("version", "generate")}
        for _ in range(args.runs):
            for name, binary in binaries.items():
                results[(name, "version")].append(timed([binary, "--version"]))
                out = tmp / "out"
                shutil.rmtree(out, ignore_errors=True)
                results[(name, "generate")].append(timed(
                    [binary, "generate", "nuscenes", "--dataroot", ds, "--version", "v1.0-mini", "--out", out,
                     "--preset", "lss", "--jobs", "1", "--quiet"]))
    for (name, what), runs in results.items():
        walls = ", ".join(f"{w:.3f}" for w, _ in runs)
        cpus = ", ".join(f"{c:.3f}" for _, c in runs)
        print(f"{name:8s} {what:8s} wall s: {walls}   CPU s: {cpus}   (min wall {min(w for w, _ in runs):.3f})")


if __name__ == "__main__":
    main()
