"""PyTorch datasets over bevforge's WebDataset-style label shards.

Each sample is ``(image, calib, labels, mask)`` as the Pyramid Occupancy
Networks trainer consumes it:

* ``image``  float32 tensor 3 x H x W in [0, 1] when the shards hold
  ``<key>.jpg`` (``bevforge generate --embed-images``); otherwise an empty
  3 x 0 x 0 tensor (it still collates) -- load the image yourself from
  ``meta["image_path"]`` relative to the dataset root (``return_meta=True``).
* ``calib``  float32 tensor 3 x 3, the camera intrinsics.
* ``labels`` bool tensor C x 196 x 200: bit c of the 16-bit label PNG.
* ``mask``   bool tensor 196 x 200: True where the INVALID bit is clear.

Row 0 of the grids is nearest to the camera (z_min), column 0 is x_min.
Only numpy, Pillow and torch are needed.
"""

import io
import json
import os
import tarfile

import numpy as np
import torch
from PIL import Image
from torch.utils.data import Dataset, IterableDataset, get_worker_info

__all__ = ["ShardDataset", "ManifestDataset", "decode_label_png", "decode_labels", "read_index"]


def read_index(path):
    """Shard paths listed by a wids index (``<out>/shards/index.json``), in order."""
    if os.path.isdir(path):
        path = os.path.join(path, "index.json")
    with open(path) as f:
        index = json.load(f)
    if index.get("__kind__") != "wids-shard-index-v1":
        raise ValueError(f"{path}: not a wids-shard-index-v1 file")
    base = os.path.dirname(os.path.abspath(path))
    return [os.path.join(base, s["url"]) for s in index["shardlist"]]


def decode_labels(value, num_classes):
    """uint16 H x W label values -> (C x H x W bool labels, H x W bool mask)."""
    value = np.asarray(value).astype(np.uint16)
    bits = (value[None, :, :] >> np.arange(num_classes + 1, dtype=np.uint16)[:, None, None]) & 1
    labels = torch.from_numpy(bits[:num_classes].astype(bool))
    mask = torch.from_numpy(bits[num_classes] == 0)
    return labels, mask


def decode_label_png(data):
    """The uint16 H x W array of a 16-bit greyscale label PNG (bytes)."""
    with Image.open(io.BytesIO(data)) as image:
        if image.mode not in ("I;16", "I;16B", "I"):
            raise ValueError(f"label PNG has mode {image.mode}, expected 16-bit greyscale")
        return np.array(image, dtype=np.uint16)


def _make_sample(key, members, return_meta):
    meta = json.loads(members["json"])
    num_classes = len(meta["classes"])
    labels, mask = decode_labels(decode_label_png(members["labels.png"]), num_classes)
    calib = torch.tensor(meta["intrinsics"], dtype=torch.float32)
    if "jpg" in members:
        with Image.open(io.BytesIO(members["jpg"])) as image:
            rgb = np.asarray(image.convert("RGB"), dtype=np.float32) / 255.0
        image = torch.from_numpy(rgb).permute(2, 0, 1).contiguous()
    else:
        image = torch.zeros(3, 0, 0)
    sample = (image, calib, labels, mask)
    return sample + (meta,) if return_meta else sample


def _iter_tar(path):
    """(key, {suffix: bytes}) for each run of members sharing a key."""
    key, members = None, {}
    with tarfile.open(path, "r|") as tar:
        for info in tar:
            if not info.isfile():
                continue
            k, _, suffix = info.name.partition(".")
            if k != key:
                if key is not None:
                    yield key, members
                key, members = k, {}
            members[suffix] = tar.extractfile(info).read()
    if key is not None:
        yield key, members


class ShardDataset(IterableDataset):
    """Streams samples shard by shard; with DataLoader workers, worker w of n
    reads shards w, w+n, ... (each shard is read by exactly one worker).

    ``shards``: an index.json path, the shards/ dir, or a list of tar paths.
    ``shuffle``: shuffle the shard order each epoch (seed + epoch); call
    ``set_epoch`` to change it. Sample order within a shard is kept.
    """

    def __init__(self, shards, shuffle=False, seed=0, return_meta=False):
        super().__init__()
        self.shards = list(shards) if isinstance(shards, (list, tuple)) else read_index(shards)
        self.shuffle = shuffle
        self.seed = seed
        self.epoch = 0
        self.return_meta = return_meta

    def set_epoch(self, epoch):
        self.epoch = epoch

    def worker_shards(self):
        shards = list(self.shards)
        if self.shuffle:
            rng = np.random.default_rng(self.seed + self.epoch)
            shards = [shards[i] for i in rng.permutation(len(shards))]
        info = get_worker_info()
        if info is None:
            return shards
        return shards[info.id :: info.num_workers]

    def __iter__(self):
        for path in self.worker_shards():
            for key, members in _iter_tar(path):
                yield _make_sample(key, members, self.return_meta)


class ManifestDataset(Dataset):
    """Random access by sample index via ``<out>/shards/manifest.json``: the
    first use scans each shard's tar headers once for member offsets, then
    ``dataset[i]`` seeks and reads only sample i. ``keys[i]`` is its key."""

    def __init__(self, shard_dir, return_meta=False):
        if os.path.isfile(shard_dir):
            shard_dir = os.path.dirname(shard_dir)
        with open(os.path.join(shard_dir, "manifest.json")) as f:
            manifest = json.load(f)
        self.shard_dir = shard_dir
        self.keys = [s["key"] for s in manifest["samples"]]
        self._shard_of = [s["shard"] for s in manifest["samples"]]
        self.return_meta = return_meta
        self._offsets = None  # key -> {suffix: (shard, offset, size)}

    def _build_offsets(self):
        offsets = {}
        for url in sorted(set(self._shard_of)):
            with tarfile.open(os.path.join(self.shard_dir, url), "r:") as tar:
                for info in tar.getmembers():
                    if info.isfile():
                        key, _, suffix = info.name.partition(".")
                        offsets.setdefault(key, {})[suffix] = (url, info.offset_data, info.size)
        missing = [k for k in self.keys if k not in offsets]
        if missing:
            raise KeyError(f"{len(missing)} manifest keys not in the shards, first {missing[0]}")
        self._offsets = offsets

    def __len__(self):
        return len(self.keys)

    def __getitem__(self, i):
        if self._offsets is None:
            self._build_offsets()
        key = self.keys[i]
        members = {}
        for suffix, (url, offset, size) in self._offsets[key].items():
            with open(os.path.join(self.shard_dir, url), "rb") as f:
                f.seek(offset)
                members[suffix] = f.read(size)
        return _make_sample(key, members, self.return_meta)
