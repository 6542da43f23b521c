#include "pipeline/label_spec.h"

#include <gtest/gtest.h>

#include <stdexcept>

#include "core/files.h"
#include "core/input_error.h"
#include "dataset/argoverse/log_files.h"
#include "dataset/class_tables.h"
#include "dataset/nuscenes/categories.h"
#include "testing/testing.h"

namespace bev::pipeline {
namespace {

std::string ErrorOf(const std::string& json) {
  const auto dir = testing::MakeTempDir("layerset");
  WriteFileAtomic(dir / "set.json", json);
  try {
    ReadLayerSetFile(dir / "set.json", "nuscenes");
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

// The shipped paper set must map every category exactly as the dataset
// reader's detection-class table (nuscenes-devkit's category_to_detection_name
// and the paper's Argoverse list) does: two independent statements of one rule.
TEST(ShippedLayerSetTest, PonSetsAgreeWithTheDatasetTables) {
  const LayerSet nu = ShippedLayerSet("nuscenes-pon", "nuscenes");
  ASSERT_EQ(nu.num_layers(), 14);
  for (int k = 0; k < nu.num_layers(); ++k) {
    EXPECT_EQ(nu.layers[k].name, dataset::kNuScenesClasses.names[k]);
    for (const std::string& category : nu.layers[k].sources.boxes)
      EXPECT_EQ(dataset::nuscenes::DetectionClassIndex(category), k) << category;
  }
  for (const char* category : {"vehicle.car", "vehicle.bus.bendy", "human.pedestrian.police_officer",
                               "movable_object.barrier", "animal", "vehicle.emergency.police",
                               "movable_object.debris", "static_object.bicycle_rack"}) {
    const int index = dataset::nuscenes::DetectionClassIndex(category);
    EXPECT_EQ(nu.BoxLayers(category), index < 0 ? 0u : std::uint64_t{1} << index) << category;
  }
  const LayerSet av = ShippedLayerSet("argoverse-pon", "argoverse");
  ASSERT_EQ(av.num_layers(), 8);
  for (int k = 0; k < av.num_layers(); ++k) EXPECT_EQ(av.layers[k].name, dataset::kArgoverseClasses.names[k]);
  for (const char* label : {"VEHICLE", "EMERGENCY_VEHICLE", "BICYCLIST", "MOPED", "BUS", "ANIMAL",
                            "ON_ROAD_OBSTACLE", "STROLLER"}) {
    const int index = dataset::argoverse::ArgoverseClassIndex(label);
    EXPECT_EQ(av.BoxLayers(label), index < 0 ? 0u : std::uint64_t{1} << index) << label;
  }
  EXPECT_EQ(av.RasterLayers("drivable_area"), 1u);
}

TEST(ShippedLayerSetTest, LssTakesEveryVehicleAndPedestrian) {
  const LayerSet lss = ShippedLayerSet("nuscenes-lss", "nuscenes");
  EXPECT_EQ(lss.BoxLayers("vehicle.emergency.ambulance"), 1u);
  EXPECT_EQ(lss.BoxLayers("vehicle.bus.rigid"), 1u);
  EXPECT_EQ(lss.BoxLayers("human.pedestrian.wheelchair"), 2u);
  EXPECT_EQ(lss.BoxLayers("movable_object.barrier"), 0u);
  EXPECT_EQ(lss.MapPolygonLayers("carpark_area"), 1u << 5);
}

TEST(LayerSetFileTest, BadFilesNameTheLayerAndField) {
  EXPECT_NE(ErrorOf("[1]").find("expected a JSON object"), std::string::npos);
  EXPECT_NE(ErrorOf(R"({"format":"bevforge-layer-set-v1","name":"x","layers":[],"extra":1})")
                .find("'extra'"),
            std::string::npos);
  EXPECT_NE(ErrorOf(R"({"format":"bevforge-layer-set-v1","name":"x","layers":[{"name":"a"}]})")
                .find("has no source"),
            std::string::npos);
  const std::string duplicate =
      ErrorOf(R"({"format":"bevforge-layer-set-v1","name":"x","layers":[{"name":"a","boxes":["b"]},)"
              R"({"name":"a","boxes":["c"]}]})");
  EXPECT_NE(duplicate.find("layers[1]"), std::string::npos) << duplicate;
  EXPECT_NE(duplicate.find("duplicate"), std::string::npos) << duplicate;
  EXPECT_NE(ErrorOf(R"({"format":"bevforge-layer-set-v1","name":"x","layers":[{"name":"a","boxes":[]}]})")
                .find("'boxes'"),
            std::string::npos);
  EXPECT_NE(ErrorOf(R"({"format":"bevforge-layer-set-v1","name":"x","dataset":"argoverse",)"
                    R"("layers":[{"name":"a","boxes":["VEHICLE"]}]})")
                .find("not nuscenes"),
            std::string::npos);
  std::string many = R"({"format":"bevforge-layer-set-v1","name":"x","layers":[)";
  for (int k = 0; k < 64; ++k) many += (k ? "," : "") + std::string(R"({"name":"l)") + std::to_string(k) + R"(","boxes":["c"]})";
  EXPECT_NE(ErrorOf(many + "]}").find("at most 63"), std::string::npos);
}

TEST(LayerSetFileTest, AUnionOfSourcesIsOneLayer) {
  const auto dir = testing::MakeTempDir("layerset");
  WriteFileAtomic(dir / "set.json",
                  std::string(R"({"format":"bevforge-layer-set-v1","name":"u","layers":[)"
                              R"({"name":"ground","map_polygons":["drivable_area","carpark_area"]},)"
                              R"({"name":"vehicle","boxes":["vehicle.*"],"map_polygons":["parked"]}]})"));
  const LayerSet set = ReadLayerSetFile(dir / "set.json", "nuscenes");
  EXPECT_EQ(set.MapPolygonLayers("drivable_area"), 1u);
  EXPECT_EQ(set.MapPolygonLayers("carpark_area"), 1u);
  EXPECT_EQ(set.MapPolygonLayers("parked"), 2u);
  EXPECT_EQ(set.BoxLayers("vehicle.car"), 2u);
}

TEST(ResolveLabelSpecTest, PresetsAndOverrides) {
  const LabelSpec pon = ResolveLabelSpec({}, "nuscenes");
  EXPECT_TRUE(pon.is_paper_label());
  EXPECT_EQ(pon.label_grid(), GridSpec{});
  LabelSpecRequest lss_request;
  lss_request.preset = "lss";
  const LabelSpec lss = ResolveLabelSpec(lss_request, "nuscenes");
  EXPECT_EQ(lss.frame, geom::ViewFrame::kEgo);
  EXPECT_EQ(lss.label_grid().rows, 200);
  EXPECT_EQ(lss.label_grid().cols, 200);
  EXPECT_EQ(lss.layers.name, "nuscenes-lss");
  EXPECT_EQ(ResolveLabelSpec(lss_request, "argoverse").layers.name, "argoverse-pon");

  LabelSpecRequest custom;
  custom.view = "lidar";
  custom.extent = "-30,30,-15,15";
  custom.resolution_m = 0.15;
  const LabelSpec c = ResolveLabelSpec(custom, "nuscenes");
  EXPECT_EQ(c.preset, "custom");
  EXPECT_EQ(c.frame, geom::ViewFrame::kLidar);
  EXPECT_EQ(c.label_grid().rows, 400);  // x: 60 m / 0.15
  EXPECT_EQ(c.label_grid().cols, 200);  // y: 30 m / 0.15

  LabelSpecRequest bad = custom;
  bad.extent = "-30,30,-15,15.1";
  EXPECT_THROW(ResolveLabelSpec(bad, "nuscenes"), std::invalid_argument);
  bad.extent = "30,-30,-15,15";
  EXPECT_THROW(ResolveLabelSpec(bad, "nuscenes"), std::invalid_argument);
  LabelSpecRequest huge;
  huge.view = "ego";
  huge.resolution_m = 0.01;  // 10 000 x 10 000 cells
  EXPECT_THROW(ResolveLabelSpec(huge, "nuscenes"), std::invalid_argument);
  huge.force_grid = true;
  EXPECT_EQ(ResolveLabelSpec(huge, "nuscenes").label_grid().rows, 10000);
  LabelSpecRequest unknown;
  unknown.preset = "maptr";
  EXPECT_THROW(ResolveLabelSpec(unknown, "nuscenes"), std::invalid_argument);
  LabelSpecRequest bevfusion;
  bevfusion.preset = "bevfusion-map";
  const LabelSpec map = ResolveLabelSpec(bevfusion, "nuscenes");
  EXPECT_EQ(map.frame, geom::ViewFrame::kLidar);
  EXPECT_EQ(map.layers.LayerNames(),
            (std::vector<std::string>{"drivable_area", "ped_crossing", "walkway", "stop_line",
                                      "carpark_area", "divider"}));
  EXPECT_EQ(map.layers.MapLineLayers("lane_divider"), 1u << 5);
  EXPECT_DOUBLE_EQ(map.layers.layers[5].sources.line_width_m, 1.0);
  EXPECT_THROW(ResolveLabelSpec(bevfusion, "argoverse"), std::invalid_argument);
}

TEST(LabelSpecTest, HdMapNetPresetAndLineWidth) {
  LabelSpecRequest request;
  request.preset = "hdmapnet";
  LabelSpec spec = ResolveLabelSpec(request, "nuscenes");
  EXPECT_EQ(spec.frame, geom::ViewFrame::kEgo);
  EXPECT_EQ(spec.preset, "hdmapnet");
  // x in [-30, 30), y in [-15, 15) at 0.15 m: 400 x 200.
  EXPECT_EQ(spec.label_grid().rows, 400);
  EXPECT_EQ(spec.label_grid().cols, 200);
  EXPECT_EQ(spec.layers.LayerNames(), (std::vector<std::string>{"divider", "ped_crossing", "boundary"}));
  EXPECT_EQ(spec.layers.layers[2].sources.map_polygon_boundaries,
            (std::vector<std::string>{"road_segment", "lane"}));
  EXPECT_EQ(spec.layers.MapLineSources(), (std::vector<std::string>{"road_divider", "lane_divider"}));
  // The reader must load every polygon layer an outline is made of.
  EXPECT_EQ(spec.layers.MapPolygonSources(), (std::vector<std::string>{"ped_crossing", "road_segment", "lane"}));
  for (const Layer& layer : spec.layers.layers) EXPECT_DOUBLE_EQ(layer.sources.line_width_m, 0.75);
  request.line_width_m = 0.3;
  spec = ResolveLabelSpec(request, "nuscenes");
  EXPECT_EQ(spec.preset, "hdmapnet") << "the width is the preset's own knob";
  for (const Layer& layer : spec.layers.layers) EXPECT_DOUBLE_EQ(layer.sources.line_width_m, 0.3);
  LabelSpecRequest pon;
  pon.line_width_m = 0.5;  // the paper's set has no line to widen
  EXPECT_THROW(ResolveLabelSpec(pon, "nuscenes"), std::invalid_argument);
  EXPECT_THROW(ResolveLabelSpec(request, "argoverse"), std::invalid_argument);
}

TEST(LayerSetFileTest, BoundarySourcesAreReadAndWidthNeedsALineKind) {
  const auto dir = testing::MakeTempDir("layerset");
  WriteFileAtomic(dir / "set.json", R"({"format": "bevforge-layer-set-v1", "name": "b", "layers": [
      {"name": "edge", "map_polygon_boundaries": ["road_segment"], "width_m": 0.4}]})");
  const LayerSet set = ReadLayerSetFile(dir / "set.json", "nuscenes");
  EXPECT_EQ(set.layers[0].sources.map_polygon_boundaries, std::vector<std::string>{"road_segment"});
  EXPECT_DOUBLE_EQ(set.layers[0].sources.line_width_m, 0.4);
  EXPECT_NE(ErrorOf(R"({"format": "bevforge-layer-set-v1", "name": "b", "layers": [
      {"name": "edge", "map_polygons": ["road_segment"], "width_m": 0.4}]})").find("width_m"), std::string::npos);
  EXPECT_NE(ErrorOf(R"({"format": "bevforge-layer-set-v1", "name": "b", "layers": [
      {"name": "edge", "map_polygon_boundaries": []}]})").find("map_polygon_boundaries"), std::string::npos);
}

TEST(LayerSetFileTest, WhereFiltersKeepTheirValuesAndTypes) {
  const auto dir = testing::MakeTempDir("layerset");
  WriteFileAtomic(dir / "set.json", R"({"format": "bevforge-layer-set-v1", "name": "w", "layers": [
      {"name": "junction", "map_polygons": ["road_segment"], "where": {"is_intersection": true}},
      {"name": "stops", "map_polygons": ["stop_line"],
       "where": {"stop_line_type": ["PED_CROSSING", "TURN_STOP"]}}]})");
  const LayerSet set = ReadLayerSetFile(dir / "set.json", "nuscenes");
  ASSERT_EQ(set.layers[0].sources.where.size(), 1u);
  EXPECT_EQ(set.layers[0].sources.where[0].field, "is_intersection");
  EXPECT_EQ(set.layers[0].sources.where[0].values, (std::vector<RecordField>{{"is_intersection", "true", true}}));
  EXPECT_EQ(set.layers[1].sources.where[0].values,
            (std::vector<RecordField>{{"stop_line_type", "PED_CROSSING", false},
                                      {"stop_line_type", "TURN_STOP", false}}));
  EXPECT_EQ(set.RecordFilterFields(), (std::vector<std::string>{"is_intersection", "stop_line_type"}));
  const std::vector<RecordField> junction = {{"is_intersection", "true", true}};
  const std::vector<RecordField> text_true = {{"is_intersection", "true", false}};
  EXPECT_TRUE(set.layers[0].sources.MatchesRecord(junction));
  EXPECT_FALSE(set.layers[0].sources.MatchesRecord(text_true)) << "a string is not a boolean";
  EXPECT_FALSE(set.layers[0].sources.MatchesRecord({})) << "a record without the field";
  for (const char* bad : {R"("where": {"lane_type": 3})", R"("where": {"lane_type": []})", R"("where": {})",
                          R"("where": ["CAR"])"})
    EXPECT_NE(ErrorOf(std::string(R"({"format": "bevforge-layer-set-v1", "name": "w", "layers": [
        {"name": "x", "map_polygons": ["lane"], )") + bad + "}]}").find("where"), std::string::npos) << bad;
  EXPECT_NE(ErrorOf(R"({"format": "bevforge-layer-set-v1", "name": "w", "layers": [
      {"name": "x", "boxes": ["vehicle.*"], "where": {"lane_type": "CAR"}}]})").find("map sources"),
            std::string::npos);
}

}  // namespace
}  // namespace bev::pipeline
