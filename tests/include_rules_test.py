"""Checks that every #include "module/..." in lib/ follows the dependency table of
lib/CMakeLists.txt (the architecture diagram): a module includes only itself and
what it depends on, directly or transitively. Tests may also include testing/.

tools/ (the CLI) may include the modules its target links (tools/CMakeLists.txt)
and what they depend on, but never dataset/: dataset layouts are known only
behind pipeline/dataset_source.h, so a subcommand cannot re-derive them."""
import pathlib
import re
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
LIB = ROOT / "lib"
TOOLS = ROOT / "tools"
# Modules the CLI must reach only through another module's interface.
TOOLS_FORBIDDEN = {"dataset", "testing"}


def module_table():
    text = (LIB / "CMakeLists.txt").read_text()
    table = {}
    for m in re.finditer(r"^bev_module\((\w+)([^)]*)\)", text, re.M):
        deps = set(re.findall(r"\bbev_(\w+)", m.group(2)))
        table[m.group(1)] = deps
    return table


def closure(table, name, seen=None):
    seen = set() if seen is None else seen
    for dep in table.get(name, ()):
        if dep not in seen:
            seen.add(dep)
            closure(table, dep, seen)
    return seen


def tool_modules(table):
    """The modules tools/ may include: those its target links, with their closure."""
    text = (TOOLS / "CMakeLists.txt").read_text()
    m = re.search(r"target_link_libraries\(bevforge([^)]*)\)", text)
    assert m, "tools/CMakeLists.txt: no target_link_libraries(bevforge ...)"
    linked = {d for d in re.findall(r"\bbev_(\w+)", m.group(1)) if d in table}
    allowed = set(linked)
    for name in linked:
        allowed |= closure(table, name)
    return allowed - TOOLS_FORBIDDEN


def check_file(path, allowed, table, module, violations):
    checked = 0
    for line_no, line in enumerate(path.read_text().splitlines(), 1):
        m = re.match(r'\s*#\s*include\s+"([\w]+)/', line)
        if not m:
            continue
        checked += 1
        target = m.group(1)
        if target in table or target == "testing":
            if target not in allowed:
                violations.append(f"{path.relative_to(ROOT)}:{line_no}: {module} includes {target}/")
    return checked


def main():
    table = module_table()
    assert {"core", "geom", "raster", "visibility", "dataset", "labels"} <= set(table), table
    # The brief's rule, stated independently of the table: these never see datasets or files.
    for pure in ("geom", "raster", "visibility"):
        assert "dataset" not in closure(table, pure) and "records" not in closure(table, pure)
    assert "dataset" not in closure(table, "records"), "records must never see a dataset"
    # The log-odds fusion is geometry over grids: no files, datasets or GDAL (fusemap has those).
    assert closure(table, "fuse") <= {"core", "geom"}, closure(table, "fuse")
    # GDAL (~110 shared libraries) is linked by the dlopened module alone, and only
    # its sources include GDAL headers (gdalio/gdal_io.h): other runs never load it.
    cmake_text = "".join((ROOT / d / "CMakeLists.txt").read_text() for d in ("lib", "tools", "tests"))
    assert cmake_text.count("GDAL::GDAL") == 1 and "LOADABLE_DEPS GDAL::GDAL" in cmake_text, \
        "GDAL::GDAL must be linked only by gdalio's module (LOADABLE_DEPS)"
    # OpenCV likewise (drawing/drawing.h): its module links it, and one test's oracle.
    assert "LOADABLE_DEPS bev_opencv" in cmake_text and cmake_text.count("bev_opencv") == 2, \
        "bev_opencv must be linked only by drawing's module (LOADABLE_DEPS) and raster's test"
    violations = []
    checked = 0
    gdal_header = re.compile(r'\s*#\s*include\s+[<"](gdal[\w.]*|cpl_\w+\.h|ogr_\w+\.h)[>"]', re.M)
    opencv_header = re.compile(r'\s*#\s*include\s+[<"]opencv2/', re.M)
    for path in sorted(list(LIB.rglob("*")) + list(TOOLS.rglob("*"))):
        if path.suffix not in (".h", ".cc", ".inc"):
            continue
        text = path.read_text()
        where = path.relative_to(ROOT).parts[:3]
        if gdal_header.search(text) and where != ("lib", "gdalio", "module"):
            violations.append(f"{path.relative_to(ROOT)}: includes a GDAL header outside lib/gdalio/module/")
        if opencv_header.search(text) and where != ("lib", "drawing", "module") and not path.name.endswith("_test.cc"):
            violations.append(f"{path.relative_to(ROOT)}: includes an OpenCV header outside lib/drawing/module/")
    for path in sorted(LIB.rglob("*")):
        if path.suffix not in (".h", ".cc", ".inc"):  # .inc: textual includes (lidar_trace_kernels.inc)
            continue
        module = path.relative_to(LIB).parts[0]
        if module not in table:
            continue
        allowed = {module} | closure(table, module)
        if path.name.endswith(("_test.cc", "_benchmark.cc")):
            allowed |= {"testing"}
        checked += check_file(path, allowed, table, module, violations)
    # The CLI: thin files over the modules, none of which reads a dataset itself.
    tools_allowed = tool_modules(table)
    assert "dataset" not in tools_allowed and "pipeline" in tools_allowed, tools_allowed
    tool_files = sorted(p for p in TOOLS.rglob("*") if p.suffix in (".h", ".cc"))
    assert tool_files, "no tools/ sources found"
    for path in tool_files:
        checked += check_file(path, tools_allowed | {"tools"}, table, "tools", violations)
    for v in violations:
        print(v)
    print(f"{checked} includes checked, {len(violations)} violations")
    return 1 if violations else 0


if __name__ == "__main__":
    sys.exit(main())
