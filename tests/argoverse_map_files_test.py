"""`bevforge synth argoverse` writes every file argoverse-api's ArgoverseMap()
loads at construction, read here by an independent reader of their documented
layout (numpy + ElementTree, not argoverse-api): per city the driveable area,
image-to-city SE(2) and ground height rasters, the pruned vector map, the
hallucinated lane bounding-box table (N x 4: xmin, ymin, xmax, ymax) and the
table-row -> lane_id map ({"0": lane_id, ...}); the table and map agree with
the vector map's lanes."""
import json
import pathlib
import shutil
import sys
import tempfile
import xml.etree.ElementTree as ET

import numpy as np

from e2e_common import run

CITIES = {"MIA": 10316, "PIT": 10314}
DATE = "2019_05_28"


def check_city(map_dir, city, city_id):
    prefix = f"{city}_{city_id}"
    for name in (f"{prefix}_driveable_area_mat_{DATE}.npy", f"{prefix}_npyimage_to_city_se2_{DATE}.npy",
                 f"{prefix}_ground_height_mat_{DATE}.npy"):
        assert (map_dir / name).exists(), name
    assert np.load(map_dir / f"{prefix}_npyimage_to_city_se2_{DATE}.npy").shape == (3, 3)

    root = ET.parse(map_dir / f"pruned_argoverse_{prefix}_vector_map.xml").getroot()
    nodes = {int(n.get("id")): (float(n.get("x")), float(n.get("y"))) for n in root.iter("node")}
    lanes = {}
    for way in root.iter("way"):
        lanes[int(way.get("lane_id"))] = [nodes[int(nd.get("ref"))] for nd in way.iter("nd")]
    assert len(lanes) > 20, len(lanes)

    table = np.load(map_dir / f"{prefix}_halluc_bbox_table.npy")
    index = json.loads((map_dir / f"{prefix}_tableidx_to_laneid_map.json").read_text())
    assert table.dtype == np.float64 and table.ndim == 2 and table.shape[1] == 4, table.shape
    assert table.shape[0] == len(index) == len(lanes), (table.shape, len(index), len(lanes))
    assert sorted(index.keys(), key=int) == [str(i) for i in range(len(index))]
    assert sorted(index.values()) == sorted(lanes.keys())
    for row, lane_id in index.items():
        xmin, ymin, xmax, ymax = table[int(row)]
        xs = [p[0] for p in lanes[lane_id]]
        ys = [p[1] for p in lanes[lane_id]]
        # The box holds the centreline with a margin of half a lane (1-2.5 m) all round.
        assert xmin < xmax and ymin < ymax, (lane_id, table[int(row)])
        for lo, hi, vs in ((xmin, xmax, xs), (ymin, ymax, ys)):
            assert 1.0 <= min(vs) - lo <= 2.5 and 1.0 <= hi - max(vs) <= 2.5, (lane_id, lo, hi, vs)
    # argoverse-api's query: lanes whose box overlaps a 5 m box around a
    # centreline node include that node's lane.
    lane_id, points = next(iter(lanes.items()))
    x, y = points[0]
    hits = np.where((table[:, 0] <= x + 5) & (table[:, 2] >= x - 5) &
                    (table[:, 1] <= y + 5) & (table[:, 3] >= y - 5))[0]
    assert lane_id in {index[str(i)] for i in hits}


def main():
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="bevforge-argo-maps-"))
    try:
        data = tmp / "argo"
        run("synth", "argoverse", data, "--logs", 2, "--frames", 1, "--seed", 3)
        for city, city_id in CITIES.items():
            check_city(data / "map_files", city, city_id)
        print("ok: map_files complete for ArgoverseMap()")
        return 0
    finally:
        shutil.rmtree(tmp)


if __name__ == "__main__":
    sys.exit(main())
