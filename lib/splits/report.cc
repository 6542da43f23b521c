#include "splits/report.h"

#include <algorithm>
#include <cstdio>
#include <nlohmann/json.hpp>

namespace bev::splits {
namespace {

// Keys in the order written, so a report reads top-down.
using json = nlohmann::ordered_json;

std::string Format(const char* format, auto... args) {
  char buffer[256];
  const int n = std::snprintf(buffer, sizeof buffer, format, args...);
  return std::string(buffer, static_cast<std::size_t>(std::clamp(n, 0, 255)));
}

json BalanceRowsJson(const std::vector<BalanceRow>& rows) {
  json out = json::array();
  for (const BalanceRow& row : rows)
    out.push_back({{"name", row.name},
                   {"train", row.train},
                   {"val", row.val},
                   {"val_fraction", row.val_fraction()}});
  return out;
}

void AppendBalanceRows(const char* title, const std::vector<BalanceRow>& rows, std::string* out) {
  *out += Format("%-28s %10s %10s %8s\n", title, "train", "val", "val %");
  for (const BalanceRow& row : rows)
    *out += Format("  %-26s %10lld %10lld %7.1f%%\n", row.name.c_str(),
                   static_cast<long long>(row.train), static_cast<long long>(row.val),
                   100.0 * row.val_fraction());
}

}  // namespace

std::string OverlapReportJson(const OverlapReport& report) {
  json locations = json::array();
  for (const LocationOverlap& row : report.locations)
    locations.push_back({{"location", row.location},
                         {"num_train", row.num_train},
                         {"num_val", row.num_val},
                         {"train_area_m2", row.train_area_m2},
                         {"val_area_m2", row.val_area_m2},
                         {"overlap_area_m2", row.overlap_area_m2}});
  json scenes = json::array();
  for (const ValSceneOverlap& scene : report.overlapping_val_scenes)
    scenes.push_back({{"name", scene.name},
                      {"location", scene.location},
                      {"area_m2", scene.area_m2},
                      {"shared_area_m2", scene.shared_area_m2}});
  const json out = {{"tolerance_m2", report.tolerance_m2},
                    {"val_area_m2", report.val_area_m2},
                    {"overlap_area_m2", report.overlap_area_m2},
                    {"overlap_fraction", report.overlap_fraction()},
                    {"exceeds_tolerance", report.ExceedsTolerance()},
                    {"locations", locations},
                    {"overlapping_val_scenes", scenes}};
  return out.dump(2) + "\n";
}

std::string OverlapReportTable(const OverlapReport& report) {
  std::string out = Format("%-26s %6s %6s %14s %14s %14s %7s\n", "location", "train", "val",
                           "train m2", "val m2", "overlap m2", "ovl %");
  for (const LocationOverlap& row : report.locations)
    out += Format("%-26s %6d %6d %14.1f %14.1f %14.1f %6.1f%%\n", row.location.c_str(),
                  row.num_train, row.num_val, row.train_area_m2, row.val_area_m2,
                  row.overlap_area_m2,
                  row.val_area_m2 > 0 ? 100.0 * row.overlap_area_m2 / row.val_area_m2 : 0.0);
  out += Format("total: %.1f m2 of %.1f m2 val area also seen in train (%.2f%%), tolerance %.1f m2\n",
                report.overlap_area_m2, report.val_area_m2, 100.0 * report.overlap_fraction(),
                report.tolerance_m2);
  if (!report.overlapping_val_scenes.empty()) {
    out += Format("%zu val scenes overlap train:\n", report.overlapping_val_scenes.size());
    out += Format("  %-40s %-26s %12s %12s\n", "scene", "location", "shared m2", "area m2");
    for (const ValSceneOverlap& scene : report.overlapping_val_scenes)
      out += Format("  %-40s %-26s %12.1f %12.1f\n", scene.name.c_str(), scene.location.c_str(),
                    scene.shared_area_m2, scene.area_m2);
  }
  return out;
}

std::string SplitSummaryJson(const SplitSummary& summary) {
  json groups = json::array();
  std::size_t largest = 0;
  for (const std::vector<std::string>& group : summary.groups) {
    largest = std::max(largest, group.size());
    if (group.size() > 1) groups.push_back(group);
  }
  const json out = {{"dataset", summary.dataset},
                    {"name", summary.name},
                    {"val_fraction_target", summary.val_fraction_target},
                    {"seed", summary.seed},
                    {"tolerance_m2", summary.tolerance_m2},
                    {"objective", summary.objective},
                    {"overlap_area_m2", summary.overlap_area_m2},
                    {"num_groups", summary.groups.size()},
                    {"largest_group", largest},
                    {"groups", groups},
                    {"num_train", summary.train.size()},
                    {"num_val", summary.val.size()},
                    {"balance",
                     {{"locations", BalanceRowsJson(summary.balance.locations)},
                      {"classes", BalanceRowsJson(summary.balance.classes)},
                      {"conditions", BalanceRowsJson(summary.balance.conditions)}}},
                    {"train", summary.train},
                    {"val", summary.val}};
  return out.dump(2) + "\n";
}

std::string BalanceTable(const Balance& balance) {
  std::string out;
  AppendBalanceRows("location (scenes)", balance.locations, &out);
  AppendBalanceRows("class (annotations)", balance.classes, &out);
  AppendBalanceRows("condition (scenes)", balance.conditions, &out);
  return out;
}

}  // namespace bev::splits
