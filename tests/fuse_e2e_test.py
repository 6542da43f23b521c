"""bevforge fuse end to end on a synthetic nuScenes scene, checked with GDAL's
Python bindings and numpy, independently of the C++ code:

- the drivable band thresholded at 0.5 against the synthetic city's drivable
  polygons rasterised here (scanline even-odd fill at cell centres): IoU >= 0.99
  over the observed cells, for ego labels and for camera labels;
- georeference: a CRS, pixel size = --resolution, and a map-frame point placed
  at the latitude/longitude computed here from the devkit origin (local
  ellipsoidal radii of WGS84, no PROJ) within 0.5 m;
- the file is a valid COG (GDAL's own validator; LAYOUT=COG, tiles, overviews);
- predictions: a constant float32 score p gives sigmoid(min(n logit p, clamp))
  at a cell observed n times; a prediction of the wrong shape is exit 2;
- the same bytes at another --block;
- uint8 + ZSTD bands, band names, fuse.json, the preview and `view MAP.tif`;
- kill -9 during fuse (two moments) leaves no partial GeoTIFF under a final name;
- Argoverse: a local metric CRS named by the city;
- splits check --maps: its areas against the maps' observation bands;
- bad input (no --location for camera labels, a PNG-only output) exits 2.
"""
import io
import json
import math
import pathlib
import shutil
import signal
import subprocess
import sys
import tarfile
import tempfile
import time

import numpy as np
from PIL import Image

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from e2e_common import BINARY, run  # noqa: E402

from osgeo import gdal, osr  # noqa: E402
from osgeo_utils.samples import validate_cloud_optimized_geotiff  # noqa: E402

gdal.UseExceptions()

# views-and-layers.md, "Geodetic origins".
BOSTON = (42.336849169438615, -71.05785369873047)
RES = 0.25


def drivable_polygons(dataroot, location):
    m = json.loads((dataroot / "maps" / "expansion" / f"{location}.json").read_text())
    nodes = {n["token"]: (n["x"], n["y"]) for n in m["node"]}
    polygons = {p["token"]: p for p in m["polygon"]}
    out = []
    for record in m["drivable_area"]:
        for token in record["polygon_tokens"]:
            p = polygons[token]
            rings = [[nodes[t] for t in p["exterior_node_tokens"]]]
            rings += [[nodes[t] for t in h["node_tokens"]] for h in p["holes"]]
            out.append([np.array(r, dtype=np.float64) for r in rings])
    return out


def rasterise(polygons, x0, y_top, res, width, height):
    """Even-odd fill per polygon (exterior + holes) at cell centres, OR over polygons;
    row 0 is the northern edge (as a north-up GeoTIFF)."""
    mask = np.zeros((height, width), dtype=bool)
    xs = x0 + (np.arange(width) + 0.5) * res
    for rings in polygons:
        edges = []
        for ring in rings:
            a = ring
            b = np.roll(ring, -1, axis=0)
            edges.append(np.concatenate([a, b], axis=1))
        e = np.concatenate(edges)  # x1 y1 x2 y2
        for row in range(height):
            y = y_top - (row + 0.5) * res
            crosses = (e[:, 1] > y) != (e[:, 3] > y)
            if not crosses.any():
                continue
            c = e[crosses]
            x_at = c[:, 0] + (y - c[:, 1]) * (c[:, 2] - c[:, 0]) / (c[:, 3] - c[:, 1])
            inside = (np.sum(xs[:, None] < x_at[None, :], axis=1) % 2) == 1
            mask[row] |= inside
    return mask


def read_map(path):
    ds = gdal.Open(str(path))
    bands = {ds.GetRasterBand(i + 1).GetDescription(): ds.GetRasterBand(i + 1).ReadAsArray()
             for i in range(ds.RasterCount)}
    return ds, bands


def check_drivable_iou(dataroot, tif, what):
    ds, bands = read_map(tif)
    gt = ds.GetGeoTransform()
    truth = rasterise(drivable_polygons(dataroot, "boston-seaport"), gt[0], gt[3], gt[1],
                      ds.RasterXSize, ds.RasterYSize)
    observed = bands["observations"] > 0
    drivable = bands["drivable_area"]
    fused = (drivable / 255.0 if drivable.dtype == np.uint8 else drivable) > 0.5
    inter = np.sum(fused & truth & observed)
    union = np.sum((fused | truth) & observed)
    iou = inter / union
    print(f"{what}: drivable IoU {iou:.4f} over {observed.sum()} observed cells "
          f"({truth[observed].sum()} drivable)")
    assert observed.sum() > 50_000, observed.sum()
    assert truth[observed].sum() > 10_000, "the scene must see real drivable area"
    assert iou >= 0.99, f"{what}: IoU {iou}"


def expected_lat_lon(x, y, origin):
    """Map frame (easting, northing of a transverse Mercator on the origin) ->
    lat/lon, to first order with WGS84's meridional and normal radii at the
    origin. Within 1 km of it the neglected terms are below ~5 cm."""
    a, f = 6378137.0, 1 / 298.257223563
    e2 = f * (2 - f)
    lat0 = math.radians(origin[0])
    w = math.sqrt(1 - e2 * math.sin(lat0) ** 2)
    n = a / w
    m = a * (1 - e2) / w ** 3
    return origin[0] + math.degrees(y / m), origin[1] + math.degrees(x / (n * math.cos(lat0)))


def check_georeference(tif, dataroot):
    ds = gdal.Open(str(tif))
    gt = ds.GetGeoTransform()
    assert gt[1] == RES and gt[5] == -RES and gt[2] == 0 and gt[4] == 0, gt
    srs = osr.SpatialReference(wkt=ds.GetProjection())
    assert srs.IsProjected(), ds.GetProjection()
    # A landmark: the first node of the first drivable polygon (map frame).
    x, y = drivable_polygons(dataroot, "boston-seaport")[0][0][0]
    wgs84 = osr.SpatialReference()
    wgs84.ImportFromEPSG(4326)
    wgs84.SetAxisMappingStrategy(osr.OAMS_TRADITIONAL_GIS_ORDER)
    srs.SetAxisMappingStrategy(osr.OAMS_TRADITIONAL_GIS_ORDER)
    lon, lat, _ = osr.CoordinateTransformation(srs, wgs84).TransformPoint(x, y)
    lat_e, lon_e = expected_lat_lon(x, y, BOSTON)
    dn = math.radians(lat - lat_e) * 6_367_000
    de = math.radians(lon - lon_e) * 6_388_000 * math.cos(math.radians(lat_e))
    err = math.hypot(dn, de)
    print(f"landmark ({x:.2f}, {y:.2f}) -> {lat:.8f}, {lon:.8f}; expected {lat_e:.8f}, {lon_e:.8f}: {err:.3f} m")
    assert err < 0.5, err
    # The origin itself (0, 0) must be the devkit origin.
    lon0, lat0, _ = osr.CoordinateTransformation(srs, wgs84).TransformPoint(0.0, 0.0)
    assert abs(lat0 - BOSTON[0]) < 1e-9 and abs(lon0 - BOSTON[1]) < 1e-9


def check_cog(tif, compression):
    warnings, errors, details = validate_cloud_optimized_geotiff.validate(str(tif), full_check=True)
    assert not errors, errors
    ds = gdal.Open(str(tif))
    structure = ds.GetMetadata("IMAGE_STRUCTURE")
    assert structure.get("LAYOUT") == "COG", structure
    assert structure.get("COMPRESSION") == compression, structure
    band = ds.GetRasterBand(1)
    assert band.GetBlockSize() == [512, 512], band.GetBlockSize()
    assert band.GetOverviewCount() >= 1
    info = subprocess.run(["gdalinfo", str(tif)], capture_output=True, text=True, check=True).stdout
    assert "LAYOUT=COG" in info and "Overviews:" in info


def observed_cells(tif):
    """(x0, y_top, res, observed mask) of a fused map."""
    ds, bands = read_map(tif)
    gt = ds.GetGeoTransform()
    return gt[0], gt[3], gt[1], bands["observations"] > 0


def check_split_overlap(tmp):
    """splits check --maps: the areas it prints against the maps' observation bands
    overlaid here on their shared lattice."""
    ds = tmp / "ds3"
    run("synth", "nuscenes", ds, "--scenes", 3, "--samples", 4, "--seed", 3)
    run("generate", "nuscenes", "--dataroot", ds, "--version", "v1.0-mini", "--out", tmp / "ego3",
        "--preset", "lss", "--format", "shards", "--quiet")
    maps = tmp / "maps3"
    run("fuse", "--labels", tmp / "ego3", "--out", maps, "--quiet")
    doc = json.loads((maps / "fuse.json").read_text())
    by_location = {}
    for m in doc["maps"]:
        by_location.setdefault(m["location"], []).append(m)
    location, pair = next((loc, ms) for loc, ms in by_location.items() if len(ms) == 2)
    train, val = pair[0]["scenes"][0], pair[1]["scenes"][0]
    (tmp / "train.txt").write_text(train + "\n")
    (tmp / "val.txt").write_text(val + "\n")
    out = run("splits", "check", "--dataroot", ds, "--version", "v1.0-mini", "--train", tmp / "train.txt",
              "--val", tmp / "val.txt", "--maps", maps, "--maps-out", tmp / "fig").stdout
    line = next(l for l in out.splitlines() if l.startswith("wrote") and location in l)
    val_m2 = float(line.split("observed val ")[1].split(" m2")[0])
    both_m2 = float(line.split("also by train ")[1].split(" m2")[0])
    # Independently: overlay the two observation masks by their geotransforms.
    a, b = observed_cells(maps / pair[0]["file"]), observed_cells(maps / pair[1]["file"])
    res = a[2]
    x0, y1 = min(a[0], b[0]), max(a[1], b[1])
    x1 = max(a[0] + a[3].shape[1] * res, b[0] + b[3].shape[1] * res)
    y0 = min(a[1] - a[3].shape[0] * res, b[1] - b[3].shape[0] * res)
    canvas = np.zeros((round((y1 - y0) / res), round((x1 - x0) / res), 2), dtype=bool)
    for k, (mx, my, _, mask) in enumerate((a, b)):
        r, c = round((y1 - my) / res), round((mx - x0) / res)
        canvas[r:r + mask.shape[0], c:c + mask.shape[1], k] |= mask
    expect_val = canvas[..., 1].sum() * res * res
    expect_both = (canvas[..., 0] & canvas[..., 1]).sum() * res * res
    print(f"split overlap at {location}: val {val_m2} m2 (expected {expect_val}), both {both_m2} (expected {expect_both})")
    assert abs(val_m2 - expect_val) < 1 and abs(both_m2 - expect_both) < 1
    assert Image.open(tmp / "fig" / f"overlap-{location}.png").width > 600
    # The synthetic scenes do not overlap; a val "scene" whose map is a copy of the
    # train scene's overlaps it everywhere it was observed.
    twin = tmp / "maps3twin"
    twin.mkdir()
    shutil.copy(maps / pair[0]["file"], twin / "a.tif")
    shutil.copy(maps / pair[0]["file"], twin / "b.tif")
    twin_doc = dict(doc, maps=[dict(pair[0], file="a.tif"), dict(pair[0], file="b.tif", scenes=[val])])
    (twin / "fuse.json").write_text(json.dumps(twin_doc))
    out = run("splits", "check", "--dataroot", ds, "--version", "v1.0-mini", "--train", tmp / "train.txt",
              "--val", tmp / "val.txt", "--maps", twin).stdout
    line = next(l for l in out.splitlines() if l.startswith("wrote") and location in l)
    both_m2 = float(line.split("also by train ")[1].split(" m2")[0])
    expect = a[3].sum() * res * res
    print(f"twin maps: both {both_m2} m2 (expected {expect})")
    assert expect > 1000 and abs(both_m2 - expect) < 1
    assert (twin / f"overlap-{location}.png").exists()


def check_argoverse_local_crs(tmp):
    """Argoverse city frames have no published origin: a local metric CRS named by city."""
    root = tmp / "av"
    run("synth", "argoverse", root, "--logs", 1, "--frames", 2, "--seed", 2)
    run("generate", "argoverse", "--root", root, "--splits", "train1", "--out", tmp / "avego",
        "--preset", "lss", "--format", "shards", "--quiet")
    run("fuse", "--labels", tmp / "avego", "--out", tmp / "avmaps", "--quiet")
    m = json.loads((tmp / "avmaps" / "fuse.json").read_text())["maps"][0]
    city = m["location"]
    assert city and m["crs"]["proj"] == "" and "origin" not in m["crs"], m["crs"]
    ds = gdal.Open(str(tmp / "avmaps" / m["file"]))
    srs = osr.SpatialReference(wkt=ds.GetProjection())
    assert srs.IsLocal() and not srs.IsProjected() and not srs.IsGeographic(), ds.GetProjection()
    assert f"argoverse {city} city frame" in ds.GetProjection(), ds.GetProjection()
    assert srs.GetLinearUnits() == 1.0
    assert ds.GetGeoTransform()[1] == RES
    print(f"argoverse: {m['file']} in the local CRS of {city}")


def main():
    with tempfile.TemporaryDirectory() as tmp:
        check_argoverse_local_crs(pathlib.Path(tmp))
        check_split_overlap(pathlib.Path(tmp))
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        ds = tmp / "ds"
        run("synth", "nuscenes", ds, "--scenes", 1, "--samples", 12, "--seed", 5)
        run("generate", "nuscenes", "--dataroot", ds, "--version", "v1.0-mini", "--out", tmp / "ego",
            "--preset", "lss", "--format", "shards", "--quiet")
        run("generate", "nuscenes", "--dataroot", ds, "--version", "v1.0-mini", "--out", tmp / "cam",
            "--format", "png,shards", "--quiet")
        run("generate", "nuscenes", "--dataroot", ds, "--version", "v1.0-mini", "--out", tmp / "png",
            "--preset", "lss", "--quiet")

        # Ego labels: one map per scene, placed by each sample's own location.
        maps = tmp / "maps"
        out = run("fuse", "--labels", tmp / "ego", "--out", maps, "--quiet").stdout
        print(out.strip())
        tif = maps / "scene-0001.tif"
        # Deterministic: another accumulation block size gives the same bytes.
        run("fuse", "--labels", tmp / "ego", "--out", tmp / "maps-block", "--block", 100, "--quiet")
        for name in ("scene-0001.tif", "scene-0001.png", "fuse.json"):
            assert (maps / name).read_bytes() == (tmp / "maps-block" / name).read_bytes(), name
        check_drivable_iou(ds, tif, "ego labels")
        check_georeference(tif, ds)
        check_cog(tif, "DEFLATE")
        _, bands = read_map(tif)
        assert list(bands) == ["vehicle", "pedestrian", "drivable_area", "ped_crossing", "walkway",
                               "carpark", "observations"], list(bands)
        unobserved = bands["observations"] == 0
        assert np.allclose(bands["drivable_area"][unobserved], 0.5), "unobserved cells keep the prior"
        doc = json.loads((maps / "fuse.json").read_text())
        m = doc["maps"][0]
        assert doc["format"] == "bevforge-fuse-v1" and m["file"] == "scene-0001.tif"
        assert m["crs"]["origin"] == {"lat_deg": BOSTON[0], "lon_deg": BOSTON[1]}
        assert m["labels"] == 12 and m["samples"] == 12 and len(m["ego_trajectory"]) == 12
        assert doc["fusion"]["prior"] == 0.5 and doc["fusion"]["log_odds_clamp"] == 10
        ds_gdal = gdal.Open(str(tif))
        assert abs(m["extent"]["x_min_m"] - ds_gdal.GetGeoTransform()[0]) < 1e-9
        preview = Image.open(maps / "scene-0001.png").convert("RGB")
        assert preview.width > 600

        # `view` on the map draws it with the trajectory (red, the marker colour).
        figure = tmp / "view.png"
        run("view", tif, "--out", figure)
        pixels = np.asarray(Image.open(figure).convert("RGB")).reshape(-1, 3)
        red = np.sum((pixels[:, 0] == 220) & (pixels[:, 1] == 0) & (pixels[:, 2] == 0))
        assert red > 100, red

        # Camera labels record no location: refused without --location, fused with it.
        bad = run("fuse", "--labels", tmp / "cam", "--out", tmp / "nomaps", "--quiet", check=False)
        assert bad.returncode == 2 and "--location" in bad.stderr, bad.stderr
        run("fuse", "--labels", tmp / "cam", "--out", tmp / "cammaps", "--location", "boston-seaport",
            "--quiet", "--band-type", "uint8", "--compress", "zstd", "--layers", "drivable_area,walkway")
        camtif = tmp / "cammaps" / "boston-seaport.tif"
        check_drivable_iou(ds, camtif, "camera labels")
        check_cog(camtif, "ZSTD")
        cam_ds = gdal.Open(str(camtif))
        assert cam_ds.RasterCount == 3 and cam_ds.GetRasterBand(1).DataType == gdal.GDT_Byte
        assert cam_ds.GetRasterBand(2).GetDescription() == "walkway"

        # A sample record without its pose: exit 2 naming the tar, the key's .json and the field.
        broken = tmp / "broken"
        shutil.copytree(tmp / "ego", broken)
        tar_path = broken / "shards" / "all-000000.tar"
        with tarfile.open(tmp / "ego" / "shards" / "all-000000.tar") as src, \
                tarfile.open(tar_path, "w", format=tarfile.USTAR_FORMAT) as dst:
            victim = None
            for member in src.getmembers():
                data = src.extractfile(member).read()
                if member.name.endswith(".json") and victim is None:
                    victim = member.name
                    record = json.loads(data)
                    del record["world_from_view"]
                    data = json.dumps(record).encode()
                info = tarfile.TarInfo(member.name)
                info.size = len(data)
                dst.addfile(info, io.BytesIO(data))
        bad = run("fuse", "--labels", broken, "--out", tmp / "nomaps", "--quiet", check=False)
        assert bad.returncode == 2, bad.stderr
        assert "all-000000.tar" in bad.stderr and victim in bad.stderr and "world_from_view" in bad.stderr, bad.stderr
        assert not (tmp / "nomaps").exists() or not list((tmp / "nomaps").glob("*.tif"))

        # A PNG-only output has no poses.
        bad = run("fuse", "--labels", tmp / "png", "--out", tmp / "nomaps", "--quiet", check=False)
        assert bad.returncode == 2 and "shards" in bad.stderr, bad.stderr

        # Predictions: a constant 0.8 for drivable_area, everything else 0.5.
        pred = tmp / "pred"
        pred.mkdir()
        manifest = json.loads((tmp / "ego" / "shards" / "manifest.json").read_text())
        keys = [s["key"] for s in manifest["samples"]]
        scores = np.full((6, 200, 200), 0.5, dtype=np.float32)
        scores[2] = 0.8
        for key in keys:
            np.save(pred / f"{key}.npy", scores)
        run("fuse", "--labels", tmp / "ego", "--pred", pred, "--out", tmp / "predmaps", "--quiet",
            "--log-odds-clamp", "3")
        _, pb = read_map(tmp / "predmaps" / "scene-0001.tif")
        n = pb["observations"]
        expected = 1 / (1 + np.exp(-np.minimum(n * math.log(4.0), 3.0)))
        assert np.allclose(pb["drivable_area"], expected, atol=1e-5), \
            np.abs(pb["drivable_area"] - expected).max()
        assert np.allclose(pb["walkway"], 0.5, atol=1e-6)
        assert n.max() >= 3, "some cells must be observed often enough to clamp"

        # A prediction of the wrong shape: exit 2 naming its key.
        np.save(pred / f"{keys[3]}.npy", scores[:, :100])
        bad = run("fuse", "--labels", tmp / "ego", "--pred", pred, "--out", tmp / "predbad", "--quiet", check=False)
        assert bad.returncode == 2 and keys[3] in bad.stderr and "shape" in bad.stderr, bad.stderr
        assert not list((tmp / "predbad").glob("*")), "a failed fuse leaves nothing in MAPDIR"

        # kill -9 while the scratch GeoTIFF is written, and while the COG copy is
        # (two temp files): no final .tif appears, or it is a complete COG.
        killed = tmp / "killed"
        for temps_seen in (1, 2):
            proc = subprocess.Popen([BINARY, "fuse", "--labels", tmp / "cam", "--out", killed, "--location",
                                     "boston-seaport", "--block", "64", "--quiet"],
                                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            deadline = time.monotonic() + 60
            while proc.poll() is None and time.monotonic() < deadline:
                if killed.exists() and sum(".tif.bevtmp." in p.name for p in killed.iterdir()) >= temps_seen:
                    break
                time.sleep(0.002)
            proc.send_signal(signal.SIGKILL)
            proc.wait()
            for final in killed.glob("*.tif"):
                check_cog(final, "DEFLATE")
            print(f"killed with {temps_seen} temp file(s): {sorted(p.name for p in killed.iterdir())}")
        # A rerun sweeps the temp files and finishes.
        run("fuse", "--labels", tmp / "cam", "--out", killed, "--location", "boston-seaport", "--quiet")
        assert sorted(p.name for p in killed.glob("*")) == ["boston-seaport.png", "boston-seaport.tif",
                                                            "fuse.json"]
    print("ok")
    return 0


if __name__ == "__main__":
    sys.exit(main())
