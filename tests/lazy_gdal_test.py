"""GDAL is loaded only by the runs that make or read fused maps (gdalio/gdal_io.h).

The dynamic loader itself says what a run maps: with LD_DEBUG=files, glibc's
ld.so prints every shared object it loads, at start-up or by dlopen. Checked:
- the binary does not link libgdal (ldd);
- `--version`, `synth` and `generate` load neither libgdal nor the module;
- `fuse` loads the module and libgdal, and its map is written;
- a missing or unloadable module (BEV_GDAL_MODULE) fails `fuse` and `view MAP.tif`
  with a message naming the file and saying it is an installation problem, exit 1,
  and no map; a labelling run does not notice it.
libarchive likewise (records/libarchive_api.h): not linked, not loaded by `--version`
or `synth`, loaded by a run that writes tar shards. And OpenCV (drawing/drawing.h): only
its module libbevforge_opencv.so links it; `--version`, `synth` and a default labelling run
load neither, `view` does, and a missing module fails `view` as an installation problem."""
import os
import pathlib
import subprocess
import sys
import tempfile

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from e2e_common import BINARY  # noqa: E402

MODULE = "libbevforge_gdal.so"


def run(args, env_extra=None, check=True):
    env = dict(os.environ)
    env.pop("BEV_GDAL_MODULE", None)
    env.update(env_extra or {})
    proc = subprocess.run([BINARY, *map(str, args)], capture_output=True, text=True, env=env)
    if check and proc.returncode != 0:
        raise AssertionError(f"{args} exited {proc.returncode}\n{proc.stdout}\n{proc.stderr}")
    return proc


def loaded_objects(args, env_extra=None):
    """The shared objects ld.so loaded during the run (file=... lines of LD_DEBUG=files)."""
    proc = run(args, dict(env_extra or {}, LD_DEBUG="files"))
    files = set()
    for line in proc.stderr.splitlines():
        _, sep, rest = line.partition("file=")
        if sep:
            files.add(pathlib.Path(rest.split()[0].rstrip(";")).name)
    assert any(f.startswith("libc.so") for f in files), proc.stderr[:2000]  # LD_DEBUG did report
    return files


def gdal_objects(files):
    return sorted(f for f in files if f.startswith("libgdal") or f == MODULE)


def main():
    ldd = subprocess.run(["ldd", BINARY], capture_output=True, text=True, check=True).stdout
    assert "libgdal" not in ldd, ldd
    assert "libarchive" not in ldd, ldd
    assert "opencv" not in ldd, ldd
    print(f"ldd: {len(ldd.splitlines())} shared objects, no libgdal, no libarchive, no OpenCV")

    version = loaded_objects(["--version"])
    assert not gdal_objects(version), gdal_objects(version)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        # The smallest dataset fuse can place (one Argoverse sweep: cheap under ASan too).
        root = tmp / "av"
        synth = loaded_objects(["synth", "argoverse", root, "--logs", 1, "--frames", 1, "--points", 2000])
        label_args = ["generate", "argoverse", "--root", root, "--splits", "train1", "--preset", "lss",
                      "--format", "shards", "--quiet"]
        generate = loaded_objects([*label_args, "--out", tmp / "ego"])
        assert not gdal_objects(synth) and not gdal_objects(generate), (gdal_objects(synth), gdal_objects(generate))
        archive = lambda files: sorted(f for f in files if f.startswith("libarchive"))  # noqa: E731
        assert not archive(version) and not archive(synth), (archive(version), archive(synth))
        assert len(archive(generate)) == 1, archive(generate)  # it wrote shards: libarchive.so.<soname>
        opencv = lambda files: sorted(f for f in files if "opencv" in f)  # noqa: E731
        assert not opencv(version) and not opencv(synth) and not opencv(generate), \
            (opencv(version), opencv(synth), opencv(generate))
        print(f"--version, synth, generate: {len(version)}, {len(synth)}, {len(generate)} objects, no GDAL")

        fuse = loaded_objects(["fuse", "--labels", tmp / "ego", "--out", tmp / "maps", "--quiet"])
        assert MODULE in fuse and any(f.startswith("libgdal.so") for f in fuse), gdal_objects(fuse)
        tifs = list((tmp / "maps").glob("*.tif"))
        assert len(tifs) == 1, tifs
        tif = tifs[0]
        assert tif.read_bytes()[:4] in (b"II*\0", b"II+\0"), tif  # a (Big)TIFF
        print(f"fuse: {len(fuse)} objects, {gdal_objects(fuse)}; wrote {tif.name}")

        # A missing module: named, called an installation problem, nothing written.
        missing = tmp / "nowhere" / MODULE
        bad = run(["fuse", "--labels", tmp / "ego", "--out", tmp / "nomaps", "--quiet"],
                  {"BEV_GDAL_MODULE": str(missing)}, check=False)
        assert bad.returncode == 1, (bad.returncode, bad.stderr)
        assert f"BEV_GDAL_MODULE={missing}: no such file" in bad.stderr, bad.stderr
        assert "installation problem" in bad.stderr, bad.stderr
        assert not list(tmp.glob("nomaps/*.tif")), list(tmp.glob("nomaps/*"))
        view = run(["view", tif, "--out", tmp / "fig.png"], {"BEV_GDAL_MODULE": str(missing)}, check=False)
        assert view.returncode == 1 and str(missing) in view.stderr, (view.returncode, view.stderr)
        assert not (tmp / "fig.png").exists()
        print(f"missing module: exit 1, {bad.stderr.strip()}")

        # A file that is not a shared object: dlopen's reason, and the file.
        junk = tmp / "junk.so"
        junk.write_text("not an ELF file\n")
        bad = run(["view", tif, "--out", tmp / "fig.png"], {"BEV_GDAL_MODULE": str(junk)}, check=False)
        assert bad.returncode == 1 and f"BEV_GDAL_MODULE={junk}" in bad.stderr, (bad.returncode, bad.stderr)
        assert "installation problem" in bad.stderr, bad.stderr
        print(f"unloadable module: exit 1, {bad.stderr.strip()}")

        # Labelling never needs it.
        run([*label_args, "--out", tmp / "ego2"], {"BEV_GDAL_MODULE": str(missing)})
        drawn = loaded_objects(["view", tif, "--out", tmp / "fig.png"])
        assert (tmp / "fig.png").stat().st_size > 0
        assert "libbevforge_opencv.so" in drawn and any(f.startswith("libopencv_imgproc") for f in drawn), \
            opencv(drawn)
        print(f"view: loads {opencv(drawn)}")

        # OpenCV's module missing: the figure fails, named, as an installation problem.
        (tmp / "fig.png").unlink()
        no_cv = tmp / "nowhere" / "libbevforge_opencv.so"
        bad = run(["view", tif, "--out", tmp / "fig.png"], {"BEV_OPENCV_MODULE": str(no_cv)}, check=False)
        assert bad.returncode == 1 and f"BEV_OPENCV_MODULE={no_cv}: no such file" in bad.stderr, \
            (bad.returncode, bad.stderr)
        assert "installation problem" in bad.stderr and not (tmp / "fig.png").exists(), bad.stderr
        print(f"missing OpenCV module: exit 1, {bad.stderr.strip()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
