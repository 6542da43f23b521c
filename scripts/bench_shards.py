#!/usr/bin/env python3
"""Times `bevforge generate nuscenes` with --format png, shards and png,shards
on one synthetic dataset (fresh output dir per run, best of --repeat), prints
the shard overhead against PNG output (target: at most 10 %), then measures the
python/bevforge_data reader in samples/s per DataLoader worker.

  scripts/bench_shards.py --bevforge build/tools/bevforge [--scenes 4 --samples 10 --jobs 2]
"""
import argparse
import pathlib
import shutil
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent


def timed(argv):
    start = time.perf_counter()
    subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - start


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--bevforge", required=True)
    parser.add_argument("--scenes", type=int, default=4)
    parser.add_argument("--samples", type=int, default=10)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="bevforge-bench-"))
    try:
        data = tmp / "nuscenes"
        subprocess.run([args.bevforge, "synth", "nuscenes", str(data), "--scenes", str(args.scenes),
                        "--samples", str(args.samples), "--seed", "1", "--version", "v1.0-mini"],
                       check=True, stdout=subprocess.DEVNULL)
        labels = args.scenes * args.samples * 6
        best = {}
        # Interleaved so machine load drifts hit every format alike.
        for r in range(args.repeat):
            for fmt in ("png", "shards", "png,shards"):
                out = tmp / f"out-{fmt}-{r}"
                seconds = timed([args.bevforge, "generate", "nuscenes", "--dataroot", str(data),
                                 "--version", "v1.0-mini", "--out", str(out), "--quiet",
                                 "--jobs", str(args.jobs), "--format", fmt])
                best[fmt] = min(best.get(fmt, seconds), seconds)
                if r + 1 < args.repeat or fmt != "png,shards":
                    shutil.rmtree(out)
        print(f"generate ({labels} labels, --jobs {args.jobs}, best of {args.repeat}):")
        for fmt, seconds in best.items():
            overhead = 100 * (seconds / best["png"] - 1)
            print(f"  --format {fmt:<11} {seconds:7.2f} s  {labels / seconds:7.1f} labels/s  "
                  f"{overhead:+6.1f} % vs png")
        worst = max(100 * (best[f] / best["png"] - 1) for f in ("shards", "png,shards"))
        print(f"shard overhead: {worst:+.1f} % ({'within' if worst <= 10 else 'OVER'} the 10 % budget)")

        sys.path.insert(0, str(ROOT / "python"))
        try:
            from torch.utils.data import DataLoader
            from bevforge_data import ShardDataset
        except ImportError:
            print("reader: skipped (python3-torch not installed)")
            return 0
        index = tmp / f"out-png,shards-{args.repeat - 1}" / "shards" / "index.json"
        start = time.perf_counter()
        n = sum(1 for _ in ShardDataset(index))
        print(f"reader: {n / (time.perf_counter() - start):.1f} samples/s in one process")
        # Second epoch of persistent workers: without the worker start-up.
        loader = DataLoader(ShardDataset(index), batch_size=None, num_workers=args.workers,
                            persistent_workers=True)
        sum(1 for _ in loader)
        start = time.perf_counter()
        n = sum(1 for _ in loader)
        rate = n / (time.perf_counter() - start)
        print(f"reader: {rate / args.workers:.1f} samples/s per worker ({args.workers} workers, {rate:.1f} total)")
        return 0
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
