"""`bevforge eval` against an independent numpy implementation of both protocols,
written here from ../shared/docs/views-and-layers.md ("Evaluation protocols"):
random predictions (float32 and float16 .npy, 8-bit PNG per layer, with exact
threshold ties) over generated labels; PON, BEVFusion, the distance bins, the
per-scene / per-location breakdowns and the PR curves agree to 1e-9. Also:
self-evaluation gives IoU 1, the same numbers from shards, --jobs does not
change the JSON, missing / extra keys and bad values exit 2 naming the key, and
the plots are readable PNGs of the documented size."""
import json
import math
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile

import numpy as np
from PIL import Image

BINARY = os.environ["BEV_BINARY"]
VERSION = "v1.0-mini"
BEV_THRESHOLDS = np.array([35, 40, 45, 50, 55, 60, 65]) / 100.0
PR_THRESHOLDS = np.arange(1, 101) / 100.0


def run(*args, expect=0):
    proc = subprocess.run([BINARY, *map(str, args)], capture_output=True, text=True)
    if proc.returncode != expect:
        raise AssertionError(f"{args} exited {proc.returncode}, expected {expect}\n{proc.stdout}\n{proc.stderr}")
    return proc


def close(a, b, what):
    if a is None or b is None:
        assert a is None and b is None, (what, a, b)
        return
    assert math.isclose(a, b, rel_tol=0, abs_tol=1e-9), (what, a, b)


def ratio(num, den):
    return None if den == 0 else num / den


class Reference:
    """Sums of the doc's counts, per class, over some cells."""

    def __init__(self, n):
        self.n = n
        self.pon = np.zeros((n, 3), dtype=np.int64)   # tp, fp, fn over visible cells
        self.bev = np.zeros((n, 7, 3), dtype=np.int64)  # over all cells
        self.gt_visible = np.zeros(n, dtype=np.int64)

    def add(self, bits, scores, cells=None):
        visible = ((bits >> self.n) & 1) == 0
        sel = np.ones_like(visible) if cells is None else cells
        for c in range(self.n):
            gt = ((bits >> c) & 1) == 1
            s = scores[c]
            p = s > 0.5
            v = visible & sel
            self.pon[c] += [np.sum(p & gt & v), np.sum(p & ~gt & v), np.sum(~p & gt & v)]
            self.gt_visible[c] += np.sum(gt & v)
            for k, t in enumerate(BEV_THRESHOLDS):
                q = s >= t
                self.bev[c, k] += [np.sum(q & gt & sel), np.sum(q & ~gt & sel), np.sum(~q & gt & sel)]

    def pon_iou(self, c):
        tp, fp, fn = self.pon[c]
        return ratio(tp, tp + fp + fn)

    def pon_mean(self):
        present = [self.pon_iou(c) for c in range(self.n) if self.gt_visible[c] > 0]
        return sum(present) / len(present) if present else None

    def bev_iou(self, c):
        tp, fp, fn = self.bev[c].T
        return tp / (tp + fp + fn + 1e-7)

    def bev_mean(self):
        return float(np.mean([self.bev_iou(c).max() for c in range(self.n)]))


def read_label(path):
    return np.array(Image.open(path), dtype=np.int64)


def main():
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="bevforge-eval-"))
    try:
        data = tmp / "nuscenes"
        run("synth", "nuscenes", data, "--scenes", 2, "--samples", 1, "--seed", 5, "--version", VERSION)
        out = tmp / "labels"
        run("generate", "nuscenes", "--dataroot", data, "--version", VERSION, "--out", out,
            "--quiet", "--jobs", 2, "--format", "png,shards", "--cameras", "CAM_FRONT,CAM_BACK")
        # `out` has both layouts; a reader picks the shards when there are any.
        png_only = tmp / "png_only"
        png_only.mkdir()
        for f in [out / "labels.json", *out.glob("*.png")]:
            shutil.copy(f, png_only / f.name)
        meta = json.loads((out / "labels.json").read_text())
        names = [c["name"] for c in meta["classes"]]
        n = len(names)
        grid = meta["grid"]
        keys = sorted(p.stem for p in out.glob("*.png"))
        assert len(keys) == 4, keys

        # Scenes and locations from the tables, read here independently.
        table = lambda name: json.loads((data / VERSION / f"{name}.json").read_text())
        sample_scene = {s["token"]: s["scene_token"] for s in table("sample")}
        scenes = {s["token"]: s for s in table("scene")}
        logs = {l["token"]: l["location"] for l in table("log")}
        scene_of = {}
        for sd in table("sample_data"):
            if sd["token"] in keys:
                scene_of[sd["token"]] = scenes[sample_scene[sd["sample_token"]]]

        rng = np.random.default_rng(7)
        pred = tmp / "pred"
        pred.mkdir()
        rows, cols = grid["rows"], grid["cols"]
        ref = Reference(n)
        z = grid["z_min_m"] + (np.arange(rows) + 0.5) * grid["resolution_m"]
        x = grid["x_min_m"] + (np.arange(cols) + 0.5) * grid["resolution_m"]
        dist_bin = np.floor(np.hypot(z[:, None], x[None, :]) / 5.0).astype(np.int64)
        num_bins = int(dist_bin.max()) + 1
        ref_bins = [Reference(n) for _ in range(num_bins)]
        ref_scene = {}
        pr_scores, pr_gt = [[] for _ in range(n)], [[] for _ in range(n)]
        for i, key in enumerate(keys):
            bits = read_label(out / f"{key}.png")
            gt = np.stack([((bits >> c) & 1) for c in range(n)]).astype(np.float64)
            # Scores correlated with the labels, plus exact threshold values.
            s = np.clip(0.55 * gt + rng.random((n, rows, cols)) * 0.6, 0, 1)
            ties = rng.random((n, rows, cols)) < 0.05
            s[ties] = rng.choice(np.concatenate([BEV_THRESHOLDS, [0.5, 0.0, 1.0]]), size=int(ties.sum()))
            form = i % 3
            if form == 0:
                s = s.astype(np.float32)
                np.save(pred / f"{key}.npy", s)
            elif form == 1:
                s = s.astype(np.float16)
                np.save(pred / f"{key}.npy", s)
            else:
                b = np.round(s * 255).astype(np.uint8)
                b[ties] = 102  # 0.4 exactly: a tie at t = 0.40
                for c, name in enumerate(names):
                    Image.fromarray(b[c], mode="L").save(pred / f"{key}.{name}.png")
                s = b.astype(np.float64) / 255.0
            s = s.astype(np.float64)
            ref.add(bits, s)
            for bb in range(num_bins):
                ref_bins[bb].add(bits, s, cells=(dist_bin == bb))
            scene = scene_of[key]["name"]
            ref_scene.setdefault(scene, Reference(n)).add(bits, s)
            visible = ((bits >> n) & 1) == 0
            for c in range(n):
                pr_scores[c].append(s[c][visible])
                pr_gt[c].append((((bits >> c) & 1) == 1)[visible])

        result_json = tmp / "eval.json"
        plots = tmp / "plots"
        printed = run("eval", "--labels", png_only, "--pred", pred, "--json", result_json, "--plots", plots,
                      "--dataroot", data, "--jobs", 2).stdout
        assert "PON protocol" in printed and "BEVFusion protocol" in printed, printed
        got = json.loads(result_json.read_text())
        assert got["samples"] == len(keys)
        for c in range(n):
            g = got["pon"]["classes"][c]
            assert [g["tp"], g["fp"], g["fn"]] == ref.pon[c].tolist(), (names[c], g, ref.pon[c])
            close(g["iou"], ref.pon_iou(c), names[c])
            assert g["present"] == bool(ref.gt_visible[c] > 0)
            b = got["bevfusion"]["classes"][c]
            for k in range(7):
                assert [b["tp"][k], b["fp"][k], b["fn"][k]] == ref.bev[c, k].tolist(), (names[c], k)
                close(b["iou"][k], ref.bev_iou(c)[k], (names[c], k))
            close(b["max_iou"], ref.bev_iou(c).max(), names[c])
        close(got["pon"]["mean_iou"], ref.pon_mean(), "pon mean")
        close(got["bevfusion"]["mean_iou"], ref.bev_mean(), "bev mean")
        absent = [names[c] for c in range(n) if ref.gt_visible[c] == 0]
        assert got["pon"]["absent_classes"] == absent, (got["pon"]["absent_classes"], absent)

        bins = got["by_distance"]["bins"]
        assert len(bins) == num_bins and got["by_distance"]["from"] == "camera"
        for bb in range(num_bins):
            close(bins[bb]["pon_mean_iou"], ref_bins[bb].pon_mean(), ("bin", bb))
            for c in range(n):
                close(bins[bb]["pon_iou"][c], ref_bins[bb].pon_iou(c), ("bin", bb, names[c]))
            close(bins[bb]["bevfusion_mean_iou"], ref_bins[bb].bev_mean(), ("bin bev", bb))
        assert [g["name"] for g in got["by_scene"]] == sorted(ref_scene)
        for g in got["by_scene"]:
            close(g["pon_mean_iou"], ref_scene[g["name"]].pon_mean(), g["name"])
            close(g["bevfusion_mean_iou"], ref_scene[g["name"]].bev_mean(), g["name"])
        locations = sorted({logs[s["log_token"]] for s in scene_of.values()})
        assert [g["name"] for g in got["by_location"]] == locations
        assert {g["name"] for g in got["by_condition"]} <= {"day", "night", "rain", "no rain"}

        for c in range(n):
            s = np.concatenate(pr_scores[c])
            g = np.concatenate(pr_gt[c])
            curve = got["pr_curves"]["classes"][c]
            precision, recall = [], []
            for t in PR_THRESHOLDS:
                p = s >= t
                tp = int(np.sum(p & g))
                precision.append(ratio(tp, int(np.sum(p))))
                recall.append(tp / g.sum() if g.sum() else 0.0)
            for b in range(100):
                close(curve["precision"][b], precision[b], ("pr", names[c], b))
                close(curve["recall"][b], recall[b], ("rc", names[c], b))
            if g.sum():
                ap = sum((recall[b] - (recall[b + 1] if b + 1 < 100 else 0.0)) * (precision[b] or 0.0)
                         for b in range(100))
                close(curve["ap"], ap, ("ap", names[c]))
            else:
                assert curve["ap"] is None

        expected_plots = {"iou_vs_distance.png", "pr_curves.png"} | {f"pr_{name}.png" for name in names}
        assert {p.name for p in plots.iterdir()} == expected_plots, sorted(p.name for p in plots.iterdir())
        for name in ("iou_vs_distance.png", "pr_curves.png"):
            image = np.array(Image.open(plots / name).convert("RGB"), dtype=np.int64)
            assert image.shape == (640, 1000, 3), image.shape
            colour = (image.max(axis=2) - image.min(axis=2)) > 40
            dark = image.max(axis=2) < 100  # axes and text
            assert colour.sum() > 500 and dark.sum() > 500, (name, colour.sum(), dark.sum())

        # The same from the shards; --jobs does not change a number.
        one = tmp / "one.json"
        shards_only = tmp / "shards_only"
        shards_only.mkdir()
        shutil.copy(out / "labels.json", shards_only / "labels.json")
        shutil.copytree(out / "shards", shards_only / "shards")
        run("eval", "--labels", shards_only, "--pred", pred, "--json", one, "--jobs", 1, "--dataroot", data)
        two = tmp / "two.json"
        run("eval", "--labels", png_only, "--pred", pred, "--json", two, "--jobs", 2, "--dataroot", data)
        a, b = json.loads(one.read_text()), json.loads(two.read_text())
        for j in (a, b):
            j.pop("labels")
        assert a == b, "shards / --jobs 1 and PNG layout / --jobs 2 differ"

        # Predictions as WebDataset tars (members named <key>.<suffix>, a sample's
        # members together, split over two shards), against label shards too.
        import tarfile
        tars = tmp / "pred_tars"
        tars.mkdir()
        files = sorted(pred.iterdir())
        half = len(keys) // 2
        for shard, shard_keys in enumerate([keys[:half], keys[half:]]):
            with tarfile.open(tars / f"pred-{shard:06d}.tar", "w", format=tarfile.USTAR_FORMAT) as tar:
                for f in files:
                    if f.name.split(".")[0] in shard_keys:
                        tar.add(f, arcname=f.name)
        from_tars = tmp / "tars.json"
        run("eval", "--labels", shards_only, "--pred", tars, "--json", from_tars, "--dataroot", data)
        c = json.loads(from_tars.read_text())
        for j in (c,):
            j.pop("labels")
        for j in (a, c):
            j.pop("predictions")
        assert a == c, "tar predictions differ from the folder's"

        # --scenes: only the listed scene's labels are scored.
        first_scene = sorted(ref_scene)[0]
        (tmp / "scenes.txt").write_text(first_scene + "\n")
        scoped = tmp / "scoped.json"
        run("eval", "--labels", out, "--pred", pred, "--scenes", tmp / "scenes.txt", "--dataroot", data,
            "--json", scoped)
        d = json.loads(scoped.read_text())
        in_scene = [k for k in keys if scene_of[k]["name"] == first_scene]
        assert d["samples"] == len(in_scene) and d["outside_split"] == len(keys) - len(in_scene), d["samples"]
        assert [g["name"] for g in d["by_scene"]] == [first_scene]
        close(d["pon"]["mean_iou"], ref_scene[first_scene].pon_mean(), "scoped mean")
        # Without shards (whose manifest names the scenes) or --dataroot, no scene is known.
        err = run("eval", "--labels", png_only, "--pred", pred, "--scenes", tmp / "scenes.txt", expect=2).stderr
        assert "no scene known" in err, err
        printed = run("eval", "--labels", png_only, "--pred", pred).stdout
        assert "skipped: per-scene per-location day/night/rain" in printed, printed

        # Labels scored against themselves: IoU 1 for every class present.
        self_json = tmp / "self.json"
        run("eval", "--labels", png_only, "--pred", png_only, "--json", self_json, "--protocol", "pon")
        mine = json.loads(self_json.read_text())
        assert mine["pon"]["mean_iou"] == 1.0 and "bevfusion" not in mine
        for g in mine["pon"]["classes"]:
            assert g["iou"] == 1.0 if g["present"] else g["fn"] == 0, g
        run("eval", "--labels", shards_only, "--pred", shards_only, "--json", self_json)
        assert json.loads(self_json.read_text())["pon"]["mean_iou"] == 1.0

        # Shards give the scene of each key, not its location.
        printed = run("eval", "--labels", shards_only, "--pred", pred).stdout
        assert "by scene" in printed and "skipped: per-location day/night/rain" in printed, printed

        # Bad input: exit 2 naming the key.
        moved = tmp / "moved.npy"
        shutil.move(pred / f"{keys[0]}.npy", moved)
        err = run("eval", "--labels", out, "--pred", pred, expect=2).stderr
        assert keys[0] in err and "no prediction" in err, err
        partial = run("eval", "--labels", out, "--pred", pred, "--allow-missing", "--json", one).stdout
        assert "labels without a prediction (skipped): 1" in partial, partial
        assert json.loads(one.read_text())["missing"] == {"count": 1, "keys": [keys[0]]}
        shutil.move(moved, pred / f"{keys[0]}.npy")
        shutil.copy(pred / f"{keys[0]}.npy", pred / "notakey.npy")
        err = run("eval", "--labels", out, "--pred", pred, expect=2).stderr
        assert "notakey" in err, err
        (pred / "notakey.npy").unlink()
        bad = np.load(pred / f"{keys[0]}.npy")
        bad[3, 10, 10] = np.nan
        np.save(pred / f"{keys[0]}.npy", bad)
        err = run("eval", "--labels", out, "--pred", pred, expect=2).stderr
        assert keys[0] in err and "NaN" in err, err
        np.save(pred / f"{keys[0]}.npy", bad[:5])
        err = run("eval", "--labels", out, "--pred", pred, expect=2).stderr
        assert keys[0] in err and "shape" in err, err
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print("ok")
    return 0


if __name__ == "__main__":
    sys.exit(main())
