"""python/bevforge_data over real `generate --format png,shards` output:
labels and mask decode bit for bit as an independent numpy bit-unpack of the
PNG layout written in the same run; DataLoader workers split the shards so each
sample comes exactly once; the map-style dataset agrees; a tiny conv net trained
with a balanced BCE (pos_weight from class frequency) lowers its loss; and the
reader's samples/s per worker is measured and printed. Exit 77 without torch."""
import json
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np
from PIL import Image

try:
    import torch
    import torch.nn.functional as F
    from torch.utils.data import DataLoader
except ImportError:
    print("skipped: python3-torch is not installed (scripts/install-deps.sh)")
    sys.exit(77)

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "python"))
from bevforge_data import ManifestDataset, ShardDataset  # noqa: E402

BINARY = os.environ["BEV_BINARY"]
VERSION = "v1.0-mini"
NUM_CLASSES = 14


def run(*args):
    proc = subprocess.run([BINARY, *map(str, args)], capture_output=True, text=True)
    if proc.returncode != 0:
        raise AssertionError(f"{args} exited {proc.returncode}\n{proc.stdout}\n{proc.stderr}")
    return proc


def unpack_png(path):
    """uint16 PNG -> H x W x 16 bits by numpy.unpackbits on little-endian bytes."""
    value = np.array(Image.open(path), dtype=np.uint16)
    raw = value.astype("<u2").view(np.uint8).reshape(value.shape[0], value.shape[1], 2)
    return np.unpackbits(raw, axis=-1, bitorder="little")


def main():
    torch.set_num_threads(2)
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="bevforge-data-"))
    try:
        data = tmp / "nuscenes"
        run("synth", "nuscenes", data, "--scenes", 2, "--samples", 4, "--seed", 9, "--version", VERSION)
        out = tmp / "out"
        run("generate", "nuscenes", "--dataroot", data, "--version", VERSION, "--out", out,
            "--quiet", "--jobs", 2, "--format", "png,shards", "--shard-samples", 8, "--embed-images")
        index = out / "shards" / "index.json"

        seen = []
        for image, calib, labels, mask, meta in ShardDataset(index, return_meta=True):
            key = meta["key"]
            bits = unpack_png(out / f"{key}.png")
            assert labels.dtype == torch.bool and labels.shape == (NUM_CLASSES, 196, 200), labels.shape
            assert mask.dtype == torch.bool and mask.shape == (196, 200)
            for c in range(NUM_CLASSES):
                assert np.array_equal(labels[c].numpy(), bits[:, :, c].astype(bool)), (key, c)
            assert np.array_equal(mask.numpy(), bits[:, :, NUM_CLASSES] == 0), key
            assert not bits[:, :, NUM_CLASSES + 1:].any(), "bits above INVALID set"
            assert calib.shape == (3, 3) and torch.allclose(
                calib, torch.tensor(meta["intrinsics"], dtype=torch.float32))
            w, h = meta["image_size"]["width"], meta["image_size"]["height"]
            assert image.shape == (3, h, w) and image.dtype == torch.float32, image.shape
            assert 0.0 <= float(image.min()) and float(image.max()) <= 1.0
            seen.append(key)
        pngs = sorted(p.stem for p in out.glob("*.png"))
        assert sorted(seen) == pngs and len(seen) == 48, len(seen)

        # Two workers: every sample exactly once.
        loader = DataLoader(ShardDataset(index, return_meta=True), batch_size=None, num_workers=2)
        worker_keys = [meta["key"] for *_, meta in loader]
        assert sorted(worker_keys) == pngs, (len(worker_keys), len(set(worker_keys)))

        # Map-style agrees with the stream, in manifest order.
        by_index = ManifestDataset(out / "shards", return_meta=True)
        assert by_index.keys == seen and len(by_index) == 48
        for i in (0, 17, 47):
            _, _, labels, mask, meta = by_index[i]
            bits = unpack_png(out / f"{by_index.keys[i]}.png")
            assert np.array_equal(labels.numpy(), np.moveaxis(bits[:, :, :NUM_CLASSES], -1, 0).astype(bool))
            assert np.array_equal(mask.numpy(), bits[:, :, NUM_CLASSES] == 0)

        # Reader speed: one process, then per worker with two workers.
        start = time.perf_counter()
        count = sum(1 for _ in ShardDataset(index))
        single = count / (time.perf_counter() - start)
        # Second epoch of persistent workers: the rate without worker start-up.
        loader = DataLoader(ShardDataset(index), batch_size=None, num_workers=2, persistent_workers=True)
        sum(1 for _ in loader)
        start = time.perf_counter()
        count2 = sum(1 for _ in loader)
        per_worker = count2 / (time.perf_counter() - start) / 2
        print(f"reader: {single:.1f} samples/s in-process, {per_worker:.1f} samples/s per worker "
              f"(2 workers, with 1600x900 JPEG decode)")

        # A tiny conv net, balanced BCE with pos_weight from class frequency over visible cells.
        batch = next(iter(DataLoader(ShardDataset(index), batch_size=8)))
        image, _, labels, mask = batch
        labels_f = labels.float()
        visible = mask.float().unsqueeze(1)
        positive = (labels_f * visible).sum(dim=(0, 2, 3))
        total = visible.sum()
        pos_weight = ((total - positive) / positive.clamp(min=1)).clamp(max=100).view(-1, 1, 1)
        torch.manual_seed(0)
        net = torch.nn.Sequential(
            torch.nn.Conv2d(3, 8, 3, padding=1), torch.nn.ReLU(),
            torch.nn.Conv2d(8, NUM_CLASSES, 1))
        optimizer = torch.optim.Adam(net.parameters(), lr=1e-2)
        small = F.interpolate(image, size=(196, 200), mode="bilinear", align_corners=False)
        losses = []
        for _ in range(25):
            logits = net(small)
            loss = F.binary_cross_entropy_with_logits(logits, labels_f, pos_weight=pos_weight,
                                                      reduction="none")
            loss = (loss * visible).sum() / (visible.sum() * NUM_CLASSES)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            losses.append(float(loss))
        print(f"training: loss {losses[0]:.4f} -> {losses[-1]:.4f} in {len(losses)} steps")
        assert np.mean(losses[-3:]) < 0.8 * np.mean(losses[:3]), losses
        return 0
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
