"""The shipped split lists: counts as published, well-formed names, and no
scene or log in both halves of a split."""
import pathlib
import re
import sys

SPLITS = pathlib.Path(__file__).resolve().parents[1] / "splits"


def read(name):
    lines = (SPLITS / name).read_text().splitlines()
    return [l.strip() for l in lines if l.strip()]


def main():
    expected_counts = {  # from the nuScenes devkit and the paper's published lists
        "nuscenes/official-train.txt": 700,
        "nuscenes/official-val.txt": 150,
        "nuscenes/official-test.txt": 150,
        "nuscenes/official-mini_train.txt": 8,
        "nuscenes/official-mini_val.txt": 2,
    }
    for name, count in expected_counts.items():
        scenes = read(name)
        assert len(scenes) == count, (name, len(scenes))
        assert len(set(scenes)) == count, f"{name}: duplicate scenes"
    for name in SPLITS.glob("nuscenes/*.txt"):
        for i, scene in enumerate(read(name.relative_to(SPLITS)), 1):
            assert re.fullmatch(r"scene-\d{4}", scene), f"{name}:{i}: {scene!r}"
    for name in SPLITS.glob("argoverse/*.txt"):
        for i, log in enumerate(read(name.relative_to(SPLITS)), 1):
            assert re.fullmatch(r"[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}", log), \
                f"{name}:{i}: {log!r}"
    for prefix in ("nuscenes/official-", "nuscenes/roddick-", "argoverse/roddick-"):
        train, val = set(read(prefix + "train.txt")), set(read(prefix + "val.txt"))
        assert not train & val, f"{prefix}: {sorted(train & val)[:5]} in train and val"
    # The paper's re-split covers the same trainval scenes, minus a handful.
    official = set(read("nuscenes/official-train.txt")) | set(read("nuscenes/official-val.txt"))
    roddick = set(read("nuscenes/roddick-train.txt")) | set(read("nuscenes/roddick-val.txt"))
    assert roddick <= official, sorted(roddick - official)[:5]
    print("split lists ok")
    return 0


if __name__ == "__main__":
    sys.exit(main())
