#include <gtest/gtest.h>

#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <string>
#include <vector>

#include "core/layer_set.h"
#include "core/files.h"
#include "core/grid.h"
#include "core/input_error.h"
#include "core/npy.h"
#include "core/rounding.h"
#include "testing/testing.h"

namespace bev {
namespace {

TEST(GridSpecTest, DefaultIsThePapersGrid) {
  const GridSpec spec;
  EXPECT_EQ(spec.cols, 200);
  EXPECT_EQ(spec.rows, 196);
  EXPECT_DOUBLE_EQ(spec.x_max_m(), 25.0);
  EXPECT_DOUBLE_EQ(spec.z_max_m(), 50.0);
}

TEST(GridSpecTest, CellAtIsHalfOpen) {
  const GridSpec spec;
  EXPECT_EQ(spec.CellAt(-25.0, 1.0), (CellIndex{0, 0}));
  EXPECT_EQ(spec.CellAt(-24.75, 1.25), (CellIndex{1, 1}));
  EXPECT_EQ(spec.CellAt(24.999, 49.999), (CellIndex{195, 199}));
  EXPECT_FALSE(spec.CellAt(25.0, 10.0).has_value());
  EXPECT_FALSE(spec.CellAt(0.0, 0.999).has_value());
  EXPECT_FALSE(spec.CellAt(std::nan(""), 3.0).has_value());
}

TEST(RoundingTest, HalfGoesToEvenLikeNumpy) {
  EXPECT_EQ(RoundHalfEven(0.5), 0.0);
  EXPECT_EQ(RoundHalfEven(1.5), 2.0);
  EXPECT_EQ(RoundHalfEven(2.5), 2.0);
  EXPECT_EQ(RoundHalfEven(-0.5), -0.0);
  EXPECT_EQ(RoundHalfEven(-1.5), -2.0);
  EXPECT_EQ(RoundHalfEven(2.5000001), 3.0);
}

TEST(LayerSetTest, CategoryPatternsMatchExactlyOrByPrefix) {
  EXPECT_TRUE(CategoryMatches("vehicle.car", "vehicle.car"));
  EXPECT_FALSE(CategoryMatches("vehicle.car", "vehicle.car.x"));
  EXPECT_TRUE(CategoryMatches("vehicle.*", "vehicle.bus.rigid"));
  EXPECT_FALSE(CategoryMatches("vehicle.*", "vehicle"));
  EXPECT_FALSE(CategoryMatches("vehicle.*", "vehicles.car"));
  EXPECT_TRUE(CategoryMatches("*", "animal"));
}

TEST(LayerSetTest, BoxesOfAUnionAndOverlappingLayersSetEveryBit) {
  LayerSet set;
  set.layers = {{"vehicle", {.boxes = {"vehicle.*"}}},
                {"car", {.boxes = {"vehicle.car"}}},
                {"ground", {.map_polygons = {"drivable_area", "carpark_area"}}}};
  EXPECT_EQ(set.invalid_bit(), 3);
  EXPECT_EQ(set.BoxLayers("vehicle.car"), 0b011u);
  EXPECT_EQ(set.BoxLayers("vehicle.truck"), 0b001u);
  EXPECT_EQ(set.BoxLayers("animal"), 0u);
  EXPECT_EQ(set.MapPolygonLayers("carpark_area"), 0b100u);
  EXPECT_EQ(set.MapPolygonLayers("walkway"), 0u);
  EXPECT_EQ(set.IndexOf("car"), 1);
  EXPECT_TRUE(set.FitsSixteenBits());
}

TEST(InputErrorTest, MessageNamesFileRecordAndField) {
  const InputError error("/d/ego_pose.json", 12, "rotation", "expected 4 numbers");
  EXPECT_STREQ(error.what(), "/d/ego_pose.json: record 12: field 'rotation': expected 4 numbers");
}

TEST(FilesTest, AtomicWriteReplacesAndLeavesNoTemp) {
  const std::filesystem::path dir = testing::MakeTempDir("files");
  const std::filesystem::path file = dir / "sub" / "deeper" / "a.txt";  // both created
  WriteFileAtomic(file, std::string_view("first"));
  WriteFileAtomic(file, std::string_view("second"));
  EXPECT_EQ(ReadFileText(file), "second");
  int entries = 0;
  for (const auto& entry : std::filesystem::directory_iterator(file.parent_path())) {
    ++entries;
    EXPECT_FALSE(IsAtomicTempName(entry.path()));
  }
  EXPECT_EQ(entries, 1);
}

TEST(FilesTest, AtomicWriteUnderAFileFailsNamingThePath) {
  const std::filesystem::path dir = testing::MakeTempDir("files-under-file");
  WriteFileAtomic(dir / "plain", std::string_view("x"));
  try {
    WriteFileAtomic(dir / "plain" / "a.txt", std::string_view("y"));
    FAIL();
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find((dir / "plain").string()), std::string::npos) << e.what();
  }
  EXPECT_EQ(ReadFileText(dir / "plain"), "x");
}

TEST(FilesTest, MissingFileIsAnInputErrorNamingIt) {
  try {
    ReadFileBytes("/nonexistent/x.bin");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/x.bin"), std::string::npos);
  }
}

TEST(InputErrorTest, ControlBytesAreEscapedNotCut) {
  // A NUL from a hostile file used to end what() mid-message.
  const InputError error("/d/t.json", "1", "token", std::string("got \"a\0b\x1b[2J\"", 13));
  EXPECT_STREQ(error.what(), "/d/t.json: record 1: field 'token': got \"a\\x00b\\x1b[2J\"");
}

TEST(FilesTest, AtomicWriteNeverFollowsASymlinkAtATempName) {
  const std::filesystem::path dir = testing::MakeTempDir("files-symlink");
  const std::filesystem::path victim = dir / "victim.txt";
  WriteFileAtomic(victim, std::string_view("secret"));
  const std::filesystem::path file = dir / "out" / "label.png";
  std::filesystem::create_directories(file.parent_path());
  // The names the old writer used (<path>.bevtmp.<pid>.<counter>), planted.
  for (int i = 0; i < 200; ++i)
    std::filesystem::create_symlink(
        victim, file.string() + ".bevtmp." + std::to_string(::getpid()) + "." + std::to_string(i));
  WriteFileAtomic(file, std::string_view("label"));
  EXPECT_EQ(ReadFileText(victim), "secret");
  EXPECT_EQ(ReadFileText(file), "label");
  EXPECT_FALSE(std::filesystem::is_symlink(file));
}

// A symlink at the final name is replaced, not written through: the new file
// is linked or renamed in its place.
TEST(FilesTest, AtomicWriteReplacesASymlinkAtTheFinalName) {
  const std::filesystem::path dir = testing::MakeTempDir("files-final-symlink");
  const std::filesystem::path victim = dir / "victim.txt";
  WriteFileAtomic(victim, std::string_view("secret"));
  const std::filesystem::path file = dir / "label.png";
  std::filesystem::create_symlink(victim, file);
  WriteFileAtomic(file, std::string_view("label"), Durability::kProcessCrashSafe);
  EXPECT_EQ(ReadFileText(victim), "secret");
  EXPECT_FALSE(std::filesystem::is_symlink(file));
  EXPECT_EQ(ReadFileText(file), "label");
  int entries = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    ++entries;
    EXPECT_FALSE(IsAtomicTempName(entry.path())) << entry.path();
  }
  EXPECT_EQ(entries, 2);
}

TEST(FilesTest, NonRegularFilesAreRefusedWithoutBlocking) {
  const std::filesystem::path dir = testing::MakeTempDir("files-fifo");
  ASSERT_EQ(::mkfifo((dir / "fifo").c_str(), 0644), 0);
  for (const auto& path : {dir / "fifo", dir}) {
    try {
      ReadFileBytes(path);  // a FIFO used to block here for ever
      FAIL() << path;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("not a regular file"), std::string::npos) << e.what();
    }
  }
}

TEST(FilesTest, ResolvesInsideFollowsDotDotAndSymlinks) {
  const std::filesystem::path root = testing::MakeTempDir("files-root");
  std::filesystem::create_directories(root / "samples");
  std::filesystem::create_symlink("/etc", root / "samples" / "out");
  EXPECT_TRUE(ResolvesInside(root, "samples/a.jpg"));
  EXPECT_TRUE(ResolvesInside(root, "samples/../b.jpg"));
  EXPECT_TRUE(ResolvesInside(root, "not/yet/there.bin"));
  EXPECT_FALSE(ResolvesInside(root, "../x"));
  EXPECT_FALSE(ResolvesInside(root, "samples/../../x"));
  EXPECT_FALSE(ResolvesInside(root, "/etc/passwd"));
  EXPECT_FALSE(ResolvesInside(root, "samples/out/passwd"));
  EXPECT_FALSE(ResolvesInside(root, ""));
  // A sibling whose name starts with the root's is not inside it.
  EXPECT_FALSE(ResolvesInside(root, "../" + root.filename().string() + "x/a"));
}

TEST(FilesTest, LexicallyInside) {
  EXPECT_TRUE(LexicallyInside("samples/CAM_FRONT/a.jpg"));
  EXPECT_TRUE(LexicallyInside("a..b/c"));
  for (const char* bad : {"", "/etc/passwd", "..", "../x", "samples/../../x", "a/.."})
    EXPECT_FALSE(LexicallyInside(bad)) << bad;
}

TEST(FilesTest, PlainFileNames) {
  EXPECT_TRUE(IsPlainFileName("all-000000.tar"));
  EXPECT_TRUE(IsPlainFileName("boston-seaport"));
  for (const std::string& name :
       std::vector<std::string>{"", ".", "..", "../evil.tar", "a/b", "/etc", std::string("a\0b", 3)})
    EXPECT_FALSE(IsPlainFileName(name)) << name;
}

}  // namespace
}  // namespace bev

namespace bev {
namespace {

// What numpy 1.24's np.save writes for these shapes (bytes taken from it).
std::string NumpyHeader(const std::string& dict) {
  std::string padded = dict + std::string(128 - 10 - dict.size() - 1, ' ') + "\n";
  return std::string("\x93NUMPY\x01\x00", 8) + static_cast<char>(padded.size()) + '\0' + padded;
}

std::vector<std::uint8_t> Bytes(const std::string& s) { return {s.begin(), s.end()}; }

TEST(NpyTest, EncodesNumpysBytesForLabelShapes) {
  const std::size_t label[] = {196, 200}, scores[] = {14, 196, 200}, line[] = {5};
  EXPECT_EQ(EncodeNpyHeader("<u4", label),
            Bytes(NumpyHeader("{'descr': '<u4', 'fortran_order': False, 'shape': (196, 200), }")));
  EXPECT_EQ(EncodeNpyHeader("<f2", scores),
            Bytes(NumpyHeader("{'descr': '<f2', 'fortran_order': False, 'shape': (14, 196, 200), }")));
  EXPECT_EQ(EncodeNpyHeader("<f2", line),
            Bytes(NumpyHeader("{'descr': '<f2', 'fortran_order': False, 'shape': (5,), }")));
}

TEST(NpyTest, ParsesWhatNumpyWrites) {
  std::vector<std::uint8_t> file =
      Bytes(NumpyHeader("{'descr': '<f2', 'fortran_order': False, 'shape': (14, 196, 200), }"));
  file.resize(file.size() + 14 * 196 * 200 * 2);
  const NpyHeader npy = ParseNpyHeader(file, "s.npy");
  EXPECT_EQ(npy.dtype.kind, 'f');
  EXPECT_EQ(npy.dtype.item_size, 2);
  EXPECT_EQ(npy.shape, (std::vector<std::size_t>{14, 196, 200}));
  EXPECT_FALSE(npy.fortran_order);
  EXPECT_EQ(npy.header_bytes, 128u);
  EXPECT_EQ(npy.num_items(), 14u * 196 * 200);
  // Keys in another order, a Fortran-order scalar of one byte.
  const NpyHeader scalar = ParseNpyHeader(
      Bytes(NumpyHeader("{'shape': (), 'fortran_order': True, 'descr': '|u1', }") + "x"), "x.npy");
  EXPECT_TRUE(scalar.shape.empty());
  EXPECT_TRUE(scalar.fortran_order);
  EXPECT_EQ(scalar.num_items(), 1u);
}

TEST(NpyTest, MalformedHeadersNameTheField) {
  auto field_of = [](const std::string& file) {
    try {
      ParseNpyHeader(Bytes(file), "bad.npy");
    } catch (const InputError& e) {
      return e.field();
    }
    return std::string("(accepted)");
  };
  const std::string ok = "{'descr': '<u4', 'fortran_order': False, 'shape': (2,), }";
  EXPECT_EQ(field_of(NumpyHeader(ok) + std::string(8, '\0')), "(accepted)");
  EXPECT_EQ(field_of("\x93NUMPX" + NumpyHeader(ok).substr(6)), "magic");
  std::string minor = NumpyHeader(ok) + std::string(8, '\0');
  minor[7] = 1;
  EXPECT_EQ(field_of(minor), "version");
  EXPECT_EQ(field_of(NumpyHeader(ok) + std::string(7, '\0')), "shape");  // truncated body
  EXPECT_EQ(field_of(NumpyHeader("{'descr': '>u4', 'fortran_order': False, 'shape': (2,), }")), "descr");
  EXPECT_EQ(field_of(NumpyHeader("{'descr': '<u3', 'fortran_order': False, 'shape': (2,), }")), "descr");
  EXPECT_EQ(field_of(NumpyHeader("{'descr': '<u4', 'shape': (0,), }")), "fortran_order");
  EXPECT_EQ(field_of(NumpyHeader("{'descr': '<u4', 'descr': '<u4', 'fortran_order': False, 'shape': (0,), }")), "descr");
  EXPECT_EQ(field_of(NumpyHeader("{'descr': '<u4', 'fortran_order': False, 'shape': (-1,), }")), "shape");
  EXPECT_EQ(field_of(NumpyHeader("{'descr': '<u4', 'fortran_order': False, 'shape': (0,), 'x': 1}")), "x");
  EXPECT_EQ(field_of(NumpyHeader(
                "{'descr': '<u4', 'fortran_order': False, 'shape': (4294967296, 4294967296, 4294967296), }")),
            "shape");  // the item count overflows
}

}  // namespace
}  // namespace bev
