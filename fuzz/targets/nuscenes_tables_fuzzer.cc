// The 13 nuScenes tables (dataset/nuscenes/tables.h), every record kind. The
// input's first line names a table ("sample_data"), the rest is that table's
// file; it replaces the table in a small consistent dataroot made by the
// synthetic generator (fuzz/data/nuscenes, see fuzz/make_seeds.sh), so the
// cross-table checks run against valid neighbours. An accepted load must give
// tables whose every index is in range.
#include <array>
#include <cstring>

#include "dataset/nuscenes/tables.h"
#include "fuzz_support.h"

namespace {

namespace fs = std::filesystem;
namespace nu = bev::dataset::nuscenes;

constexpr std::array<const char*, 13> kTables = {
    "attribute", "visibility", "category", "sensor", "calibrated_sensor", "log", "map",
    "scene", "sample", "instance", "sample_data", "sample_annotation", "ego_pose"};
constexpr const char* kVersion = "v1.0-mini";

struct Dataroot {
  fs::path root;
  std::array<std::string, kTables.size()> base;  // each table's valid content
};

const Dataroot& TheDataroot() {
  static const Dataroot dataroot = [] {
    Dataroot d;
    d.root = bev::fuzz::ScratchDir() / "dataroot";
    const fs::path source = fs::path(BEV_FUZZ_DATA_DIR) / "nuscenes" / kVersion;
    fs::create_directories(d.root / kVersion);
    for (std::size_t i = 0; i < kTables.size(); ++i) {
      const fs::path from = source / (std::string(kTables[i]) + ".json");
      std::ifstream in(from, std::ios::binary);
      if (!in) {
        std::fprintf(stderr, "fuzz harness: cannot read %s\n", from.c_str());
        std::abort();
      }
      d.base[i].assign(std::istreambuf_iterator<char>(in), {});
      bev::fuzz::WriteBytes(d.root / kVersion / (std::string(kTables[i]) + ".json"),
                            {reinterpret_cast<const std::uint8_t*>(d.base[i].data()),
                             d.base[i].size()});
    }
    return d;
  }();
  return dataroot;
}

bool InRange(nu::Index index, std::size_t size, bool allow_none) {
  return index == nu::kNone ? allow_none : index < size;
}

// The invariants every consumer of Tables relies on.
void CheckTables(const nu::Tables& t) {
  bool ok = true;
  for (const nu::CalibratedSensor& cs : t.calibrated_sensors)
    ok &= InRange(cs.sensor, t.sensors.size(), false);
  for (const nu::Scene& scene : t.scenes) {
    ok &= InRange(scene.log, t.logs.size(), false) && !scene.samples.empty();
    for (nu::Index s : scene.samples) ok &= InRange(s, t.samples.size(), false);
  }
  for (const nu::Instance& instance : t.instances)
    ok &= InRange(instance.category, t.categories.size(), false);
  for (const nu::SampleRecord& sample : t.samples) {
    ok &= InRange(sample.scene, t.scenes.size(), false) &&
          InRange(sample.prev, t.samples.size(), true) && InRange(sample.next, t.samples.size(), true);
    for (nu::Index d : sample.data_by_sensor) ok &= InRange(d, t.sample_data.size(), true);
    for (nu::Index a : sample.annotations) ok &= InRange(a, t.annotations.size(), false);
  }
  for (const nu::SampleData& d : t.sample_data) {
    ok &= InRange(d.sample, t.samples.size(), false) &&
          InRange(d.ego_pose, t.ego_poses.size(), false) &&
          InRange(d.calibrated_sensor, t.calibrated_sensors.size(), false) &&
          InRange(d.sensor, t.sensors.size(), false) && InRange(d.prev, t.sample_data.size(), true) &&
          std::size_t{d.filename_offset} + d.filename_size <= t.filename_pool.size();
  }
  for (const nu::Annotation& a : t.annotations)
    ok &= InRange(a.sample, t.samples.size(), false) &&
          InRange(a.instance, t.instances.size(), false) &&
          InRange(a.category, t.categories.size(), false) &&
          InRange(a.prev, t.annotations.size(), true) && InRange(a.next, t.annotations.size(), true);
  for (nu::Index s : t.selected_scenes) ok &= InRange(s, t.scenes.size(), false);
  if (!ok) {
    std::fprintf(stderr, "FINDING: LoadTables accepted tables with an index out of range\n");
    std::abort();
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const Dataroot& dataroot = TheDataroot();
  const std::uint8_t* newline = static_cast<const std::uint8_t*>(std::memchr(data, '\n', size));
  if (newline == nullptr) return -1;
  const std::string_view name = bev::fuzz::AsText(data, static_cast<std::size_t>(newline - data));
  std::size_t table = kTables.size();
  for (std::size_t i = 0; i < kTables.size(); ++i)
    if (name == kTables[i]) table = i;
  if (table == kTables.size()) return -1;  // not a table name: not worth keeping
  const fs::path file = dataroot.root / kVersion / (std::string(name) + ".json");
  bev::fuzz::WriteBytes(file, {newline + 1, static_cast<std::size_t>(data + size - newline - 1)});

  // Both the keyframe-only load that `generate` does and the keep-everything one.
  nu::LoadOptions options;
  options.keep_camera_sweeps = options.keep_radar = (size & 1) != 0;
  if ((size & 2) != 0) options.scene_names = {"scene-0001"};
  bev::fuzz::ExpectOnlyInputErrors(
      [&] { CheckTables(nu::LoadTables(dataroot.root, kVersion, options)); });

  const std::string& base = dataroot.base[table];
  bev::fuzz::WriteBytes(file, {reinterpret_cast<const std::uint8_t*>(base.data()), base.size()});
  return 0;
}
