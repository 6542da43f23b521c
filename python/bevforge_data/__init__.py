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

Ego/lidar-view shards (``bevforge generate --preset lss`` or ``--view ego``,
sample JSON ``bevforge-sample-v2``) give a dict per sample instead, what a
multi-camera trainer (Lift-Splat-Shoot, CVT, BEVFusion) reads:

* ``labels``  bool tensor L x nx x ny: layer k of the label, index [i, j] with
  i along the view's x (ego: forward) from x_min and j along y (left) from y_min.
* ``mask``    bool tensor nx x ny: True where the INVALID bit is clear.
* ``images``  float32 tensor N x 3 x H x W of the cameras in ``meta["cameras"]``
  order when the shards embed them (``--embed-images``), else N x 3 x 0 x 0.
* ``intrinsics`` float32 N x 3 x 3; ``ego_from_camera`` float32 N x 4 x 4;
  ``world_from_ego`` float32 4 x 4 (the ego pose at the LiDAR keyframe).

With ``bevforge generate --vectors`` the dict also holds ``vectors``: the
sample's map elements (``<key>.vectors.json``, ``bevforge-vectors-v1``), a list
of dicts ``{"class": str, "class_index": int, "closed": bool, "points":
float32 tensor P x 2 ([x, y] in the view's frame, metres), "tokens": [str]}``.
Elements have different lengths unless ``--vector-points N`` made them all N,
so batch them with your own ``collate_fn``. ``read_vectors(path)`` reads a
``<key>.vectors.json`` of the PNG layout the same way.

Labels of more than 15 layers come as ``<key>.labels.npy`` ('<u4' or '<u8')
instead of the 16-bit PNG; both decode the same way (bit k = layer k, the bit
after the last layer = INVALID). Only numpy, Pillow and torch are needed.
"""

import io
import json
import os
import tarfile

import numpy as np
import torch
from PIL import Image
from torch.utils.data import Dataset, IterableDataset, get_worker_info

__all__ = ["ShardDataset", "ManifestDataset", "decode_label_png", "decode_label_npy",
           "decode_labels", "decode_vectors", "read_vectors", "read_index", "SAMPLE_FORMATS",
           "VECTOR_FORMATS"]

# The <key>.json formats this reader understands; a newer major version is
# refused rather than misread.
SAMPLE_FORMATS = ("bevforge-sample-v1", "bevforge-sample-v2")
VECTOR_FORMATS = ("bevforge-vectors-v1",)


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
    """uint16/32/64 H x W label values -> (C x H x W bool labels, H x W bool mask)."""
    dtype = np.uint16 if num_classes + 1 <= 16 else np.uint64
    value = np.asarray(value).astype(dtype)
    bits = (value[None, :, :] >> np.arange(num_classes + 1, dtype=dtype)[:, None, None]) & 1
    labels = torch.from_numpy(bits[:num_classes].astype(bool))
    mask = torch.from_numpy(bits[num_classes] == 0)
    return labels, mask


def decode_label_png(data):
    """The uint16 H x W array of a 16-bit greyscale label PNG (bytes)."""
    with Image.open(io.BytesIO(data)) as image:
        if image.mode not in ("I;16", "I;16B", "I"):
            raise ValueError(f"label PNG has mode {image.mode}, expected 16-bit greyscale")
        return np.array(image, dtype=np.uint16)


def decode_label_npy(data):
    """The H x W array of a bevforge label .npy (bytes): '<u4' or '<u8'."""
    value = np.load(io.BytesIO(data), allow_pickle=False)
    if value.dtype not in (np.dtype("<u4"), np.dtype("<u8")) or value.ndim != 2:
        raise ValueError(f"label .npy has dtype {value.dtype} and {value.ndim} dims, expected 2-D <u4/<u8")
    return value


def decode_vectors(data):
    """The elements of a ``<key>.vectors.json`` (bytes or str) as a list of dicts
    with ``points`` as a float32 P x 2 tensor; a format it does not know is refused."""
    doc = json.loads(data)
    fmt = doc.get("format")
    if fmt not in VECTOR_FORMATS:
        raise ValueError(f"vectors format {fmt!r} is not one this reader knows ({', '.join(VECTOR_FORMATS)})")
    elements = []
    for e in doc["elements"]:
        points = torch.tensor(e["points"], dtype=torch.float32).reshape(-1, 2)
        elements.append({"class": e["class"], "class_index": int(e["class_index"]),
                         "closed": bool(e["closed"]), "points": points, "tokens": list(e["tokens"])})
    return elements


def read_vectors(path):
    """``decode_vectors`` of a file (the PNG layout's ``<key>.vectors.json``)."""
    with open(path, "rb") as f:
        return decode_vectors(f.read())


def _decode_image(data):
    with Image.open(io.BytesIO(data)) as image:
        rgb = np.asarray(image.convert("RGB"), dtype=np.float32) / 255.0
    return torch.from_numpy(rgb).permute(2, 0, 1).contiguous()


def _label_value(members, key):
    if "labels.png" in members:
        return decode_label_png(members["labels.png"])
    if "labels.npy" in members:
        return decode_label_npy(members["labels.npy"])
    raise KeyError(f"sample {key}: no labels.png or labels.npy member")


def _make_ground_sample(key, members, meta, return_meta):
    layers = meta["layers"]
    labels, mask = decode_labels(_label_value(members, key), len(layers))
    view = meta["view"]
    if tuple(labels.shape[1:]) != (view["nx"], view["ny"]):
        raise ValueError(f"sample {key}: label is {tuple(labels.shape[1:])}, view says "
                         f"({view['nx']}, {view['ny']})")
    cameras = meta["cameras"]
    images = [members.get(c["channel"] + ".jpg") for c in cameras]
    if cameras and all(images):
        image_stack = torch.stack([_decode_image(data) for data in images])
    else:
        image_stack = torch.zeros(len(cameras), 3, 0, 0)
    sample = {
        "labels": labels,
        "mask": mask,
        "images": image_stack,
        "intrinsics": torch.tensor([c["intrinsics"] for c in cameras], dtype=torch.float32).reshape(-1, 3, 3),
        "ego_from_camera": torch.tensor([c["ego_from_camera"] for c in cameras],
                                        dtype=torch.float32).reshape(-1, 4, 4),
        "world_from_ego": torch.tensor(meta["world_from_ego"], dtype=torch.float32),
    }
    if "vectors.json" in members:
        sample["vectors"] = decode_vectors(members["vectors.json"])
    if return_meta:
        sample["meta"] = meta
    return sample


def _make_sample(key, members, return_meta):
    meta = json.loads(members["json"])
    fmt = meta.get("format")
    if fmt not in SAMPLE_FORMATS:
        raise ValueError(f"sample {key}: format {fmt!r} is not one this reader knows "
                         f"({', '.join(SAMPLE_FORMATS)}); it was written by a newer bevforge: "
                         "update python/bevforge_data")
    if fmt == "bevforge-sample-v2":
        return _make_ground_sample(key, members, meta, return_meta)
    num_classes = len(meta["classes"])
    labels, mask = decode_labels(_label_value(members, key), num_classes)
    calib = torch.tensor(meta["intrinsics"], dtype=torch.float32)
    if "jpg" in members:
        image = _decode_image(members["jpg"])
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
