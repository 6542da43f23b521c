"""Checks that every #include "module/..." in lib/ follows the dependency table of
lib/CMakeLists.txt (the architecture diagram): a module includes only itself and
what it depends on, directly or transitively. Tests may also include testing/."""
import pathlib
import re
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
LIB = ROOT / "lib"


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


def main():
    table = module_table()
    assert {"core", "geom", "raster", "visibility", "dataset", "labels"} <= set(table), table
    # The brief's rule, stated independently of the table: these never see datasets or files.
    for pure in ("geom", "raster", "visibility"):
        assert "dataset" not in closure(table, pure) and "records" not in closure(table, pure)
    assert "dataset" not in closure(table, "records"), "records must never see a dataset"
    # The log-odds fusion is geometry over grids: no files, datasets or GDAL (fusemap has those).
    assert closure(table, "fuse") <= {"core", "geom"}, closure(table, "fuse")
    violations = []
    checked = 0
    for path in sorted(LIB.rglob("*")):
        if path.suffix not in (".h", ".cc"):
            continue
        module = path.relative_to(LIB).parts[0]
        if module not in table:
            continue
        allowed = {module} | closure(table, module)
        if path.name.endswith(("_test.cc", "_benchmark.cc")):
            allowed |= {"testing"}
        for line_no, line in enumerate(path.read_text().splitlines(), 1):
            m = re.match(r'\s*#\s*include\s+"([\w]+)/', line)
            if not m:
                continue
            checked += 1
            target = m.group(1)
            if target in table or target == "testing":
                if target not in allowed:
                    violations.append(f"{path.relative_to(ROOT)}:{line_no}: {module} includes {target}/")
    for v in violations:
        print(v)
    print(f"{checked} includes checked, {len(violations)} violations")
    return 1 if violations else 0


if __name__ == "__main__":
    sys.exit(main())
