#pragma once

#include <cstddef>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "geom/pose.h"
#include "labels/label_view.h"
#include "pipeline/label_run.h"
#include "scene/sample.h"

namespace bev::pipeline {

// One label of a work item, named before the item's data is read.
struct ItemLabel {
  std::string key;                  // shard key: scene::Camera::key, or the sample's key
  std::filesystem::path stem;       // under OUT, without the extension
};

// The labels of a work item in the run's view, in camera order (one for
// ego/lidar views).
struct ItemLabels {
  std::vector<ItemLabel> labels;
  // Some label's name needs the item's data (a nuScenes sample without one of
  // the cameras' keyframes): the item is never skipped and building it reports
  // the problem.
  bool unnamed = false;
  // Cameras without an image close enough in time (Argoverse): no label.
  std::size_t images_missing = 0;
};

// A scene (nuScenes) or log (Argoverse) of the whole dataset copy.
struct GroupInfo {
  std::string name;
  std::string location;     // nuScenes log location, Argoverse city
  std::string description;  // nuScenes scene description; "" where the dataset has none
  std::string folder;       // Argoverse split folder (train1, val, ...); "" for nuScenes
};

// What `bevforge splits` measures of a group: where its cameras looked and
// what it annotates.
struct GroupSummary {
  GroupInfo info;
  // world_from_camera of each camera image used (nuScenes: every keyframe
  // image through its own ego pose; Argoverse: the ring cameras with an image
  // in time, at the LiDAR time, every sweep_stride-th sweep).
  std::vector<geom::Rigid3> world_from_cameras;
  // Annotations per class of DatasetSource::ClassNames() (unmapped ones not
  // counted), over the same samples.
  std::vector<std::int64_t> class_counts;
};

// A camera as the viewer draws it.
struct CameraLookup {
  std::string name;
  Eigen::Matrix3d intrinsics = Eigen::Matrix3d::Identity();
  int width_px = 0;  // the image's size as the records give it; 0 = not recorded
  int height_px = 0;
  int frustum_width_px = 0;  // the width its field of view is drawn with (rigs)
  geom::Rigid3 ego_from_camera = geom::Rigid3::Identity();
  // Its image for this label, when the dataset copy has one.
  std::optional<std::filesystem::path> image;
};

// The cameras of a ground-view (ego/lidar) label's sample.
struct RigLookup {
  std::vector<CameraLookup> cameras;
  // lidar-frame labels: where the ego lies in the label's frame.
  std::optional<geom::Rigid3> lidar_from_ego;
};

// A label file of a finished run as the lookups see it.
struct LabelRef {
  std::filesystem::path file;  // as the user named it (for messages)
  std::string key;             // its path under OUT without the extension, '/'-separated
};

// A shipped split resolved for this dataset: list files (splits/<dataset>/)
// or, for a dataset whose own split is its folders, the names themselves.
struct PresetSplit {
  std::string train_list, val_list;  // SplitFile names; empty when from_folders
  bool from_folders = false;
  std::vector<std::string> train, val;
};

// Everything bevforge knows of a dataset's layout, behind one interface: the
// generator's work items, keys, output names and samples; the groups and
// summaries `splits` measures; the camera lookups `view` draws; the scene
// tags `eval` breaks results down by. Tools and the generic generator see
// only this; the readers in dataset/ stay behind it.
class DatasetSource {
 public:
  virtual ~DatasetSource() = default;

  // "nuscenes" | "argoverse", as labels.json records it, and the version.
  virtual std::string dataset() const = 0;
  virtual std::string version() const = 0;
  // "scene" | "log": what a group is called in messages and options;
  // "samples" | "sweeps": what a work item is (the progress line).
  virtual std::string group_unit() const = 0;
  virtual std::string item_kind() const = 0;

  // ---- Labelling (GenerateLabels calls these in this order).
  // Reads what the selection needs and checks it against the run's options;
  // returns the selected groups' names in work order (before partitioning).
  virtual std::vector<std::string> SelectGroups(const LabelRunOptions& run) = 0;
  // Opens the groups with in_partition[g] set (indices into SelectGroups())
  // and lists their work items, and loads what labelling needs (maps).
  // Adds to *summary what it counts (invalid map polygons).
  virtual void Open(const std::vector<bool>& in_partition, GenerateSummary* summary) = 0;
  // The selected cameras in the dataset's canonical order.
  virtual std::vector<std::string> cameras() const = 0;
  // labels.json: the label path pattern without extension, and the options
  // this dataset adds (after the shared ones).
  virtual std::string LayoutStem(bool camera_view) const = 0;
  virtual std::vector<std::string> DescribeOptions() const = 0;
  // Unit of the timestamps in the sample records: "us" | "ns".
  virtual std::string timestamp_unit() const = 0;
  // The root camera image paths are relative to.
  virtual std::filesystem::path root() const = 0;
  // Fills the context fields of this dataset (box corner rule, sweeps,
  // prepared rasters); called once, before any item.
  virtual void ConfigureContext(labels::LabelContext* context) = 0;

  virtual std::size_t num_items() const = 0;
  // Item i's group: its index in SelectGroups().
  virtual std::size_t ItemGroup(std::size_t i) const = 0;
  // Names item i in failures.json.
  virtual std::string ItemName(std::size_t i) const = 0;
  // Item i's labels, known without reading its data.
  virtual ItemLabels ItemLabelsOf(std::size_t i, bool camera_view) const = 0;
  // Reads item i; the key of its ground-view label.
  virtual scene::Sample BuildSample(std::size_t i) const = 0;
  virtual std::string SampleKey(std::size_t i) const = 0;
  // Where a label of item i built from `sample` goes (stem under OUT): the
  // camera's (camera views) or, camera == nullptr, the sample's.
  virtual std::filesystem::path LabelStem(std::size_t i, const std::string& key,
                                          const scene::Camera* camera) const = 0;
  // The per-sample context: the map of the sample's location.
  virtual void ContextForSample(const scene::Sample& sample,
                                labels::LabelContext* context) const = 0;

  // ---- The whole dataset copy (splits, eval).
  virtual std::vector<GroupInfo> Groups() = 0;
  // Groups() with their cameras and annotation counts (Argoverse: every
  // sweep_stride-th sweep).
  virtual std::vector<GroupSummary> SummarizeGroups(int sweep_stride) = 0;
  // Whether groups have descriptions (GroupInfo::description) to find
  // weather and time words in.
  virtual bool has_descriptions() const = 0;
  // The class names of GroupSummary::class_counts.
  virtual std::vector<std::string_view> ClassNames() const = 0;
  // A shipped split ("official", "roddick") for this copy.
  virtual PresetSplit ResolvePreset(const std::string& preset) = 0;
  // Every label key the dataset can have (camera keyframe images and
  // samples) -> its group's index in Groups().
  virtual std::map<std::string, std::size_t> KeyGroups() = 0;

  // ---- Finished labels (view).
  // The camera of a camera-view label, its image for that label.
  virtual CameraLookup FindCamera(const LabelRef& label) = 0;
  // The cameras of a ground-view label's sample (`cameras` empty = all).
  virtual RigLookup FindRig(const LabelRef& label, const std::vector<std::string>& cameras,
                            bool lidar_frame) = 0;
  // Of `labels` (paths under OUT), those of group `name`, in time order;
  // `cameras` as labels.json lists them (empty = all).
  virtual std::vector<std::filesystem::path> GroupLabels(
      const std::vector<std::filesystem::path>& labels, const std::string& name, bool ground_view,
      const std::vector<std::string>& cameras) = 0;
};

// Where a source reads from. `labels_json` names the labels.json the version
// came from (view), for the error when it is missing.
struct SourceLocation {
  std::string dataset;  // "nuscenes" | "argoverse"
  std::filesystem::path root;
  std::string version;                // nuScenes tables
  std::filesystem::path labels_json;  // optional
};

// The source of `location.dataset`, or nullptr for a dataset bevforge has no
// reader for. Nothing is read until a method needs it.
std::unique_ptr<DatasetSource> OpenDatasetSource(const SourceLocation& location);

// The generator both datasets share: labels every item of `source`'s
// selection (see GenerateNuScenes / GenerateArgoverse for the layouts and
// guarantees).
GenerateSummary GenerateLabels(DatasetSource& source, const LabelRunOptions& run);

}  // namespace bev::pipeline
