"""Helpers shared by the end-to-end tests: run the bevforge binary, hash trees,
kill a run at a moment and check that no final name holds a partial file."""
import hashlib
import json
import os
import pathlib
import signal
import subprocess
import tarfile
import time

from PIL import Image

BINARY = os.environ.get("BEV_BINARY", "build/tools/bevforge")


def run(*args, check=True):
    proc = subprocess.run([BINARY, *map(str, args)], capture_output=True, text=True)
    if check and proc.returncode != 0:
        raise AssertionError(f"{args} exited {proc.returncode}\n{proc.stdout}\n{proc.stderr}")
    return proc


def tree_digest(root):
    root = pathlib.Path(root)
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


def kill_after(args, delay_s):
    """Starts bevforge with `args`, SIGKILLs it after `delay_s`, and returns."""
    proc = subprocess.Popen([BINARY, *map(str, args)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    time.sleep(delay_s)
    proc.send_signal(signal.SIGKILL)
    proc.wait()


def assert_pngs_complete(root):
    """Every *.png under root decodes: a killed run never leaves a partial final file."""
    for p in pathlib.Path(root).rglob("*.png"):
        Image.open(p).load()


def members_by_key(out):
    """key -> {suffix: bytes} over every shard of out/shards/index.json, the keys
    in manifest order, and the manifest."""
    out = pathlib.Path(out)
    index = json.loads((out / "shards/index.json").read_text())
    found = {}
    for entry in index["shardlist"]:
        with tarfile.open(out / "shards" / entry["url"]) as tar:
            for m in tar.getmembers():
                key, _, suffix = m.name.partition(".")
                found.setdefault(key, {})[suffix] = tar.extractfile(m).read()
    manifest = json.loads((out / "shards/manifest.json").read_text())
    return found, [s["key"] for s in manifest["samples"]], manifest
