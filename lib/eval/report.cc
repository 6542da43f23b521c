#include "eval/report.h"

#include <cstdio>
#include <nlohmann/json.hpp>
#include <sstream>

namespace bev::eval {
namespace {

using Json = nlohmann::ordered_json;

std::optional<double> Ratio(std::uint64_t num, std::uint64_t den) {
  if (den == 0) return std::nullopt;
  return static_cast<double>(num) / static_cast<double>(den);
}

Json OrNull(const std::optional<double>& v) { return v ? Json(*v) : Json(nullptr); }

std::string Fixed(const std::optional<double>& v, int digits = 4) {
  if (!v) return "-";
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.*f", digits, *v);
  return buffer;
}

std::string Percent(int hundredths) {
  char buffer[16];
  std::snprintf(buffer, sizeof buffer, "%.2f", hundredths / 100.0);
  return buffer;
}

Json GroupJson(const GroupCounts& g, const EvalOptions& options) {
  Json j;
  j["name"] = g.name;
  j["samples"] = g.samples;
  if (options.pon) {
    j["pon_mean_iou"] = OrNull(PonMean(g.classes));
    Json iou = Json::array();
    for (const ClassCounts& c : g.classes) iou.push_back(OrNull(ScorePon(c).iou));
    j["pon_iou"] = iou;
  }
  if (options.bevfusion) {
    j["bevfusion_mean_iou"] = BevFusionMean(g.classes);
    Json iou = Json::array();
    for (const ClassCounts& c : g.classes) iou.push_back(ScoreBevFusion(c).max_iou);
    j["bevfusion_max_iou"] = iou;
  }
  return j;
}

std::string GroupLine(const std::string& name, std::size_t samples, const std::vector<ClassCounts>& classes,
                      const EvalOptions& options) {
  char line[200];
  std::snprintf(line, sizeof line, "  %-28s %8zu %10s %12s\n", name.c_str(), samples,
                options.pon ? Fixed(PonMean(classes)).c_str() : "",
                options.bevfusion ? Fixed(BevFusionMean(classes)).c_str() : "");
  return line;
}

std::string OriginName(const records::LabelSetSpec& spec) {
  return spec.frame == "camera" ? "camera" : spec.frame + " origin";
}

}  // namespace

PonClassScore ScorePon(const ClassCounts& counts) {
  PonClassScore s;
  s.tp = counts.pon_tp;
  s.fp = counts.pon_pos - counts.pon_tp;
  s.fn = counts.gt_visible - counts.pon_tp;
  s.present = counts.gt_visible > 0;
  s.iou = Ratio(s.tp, s.tp + s.fp + s.fn);
  s.precision = Ratio(s.tp, s.tp + s.fp);
  s.recall = Ratio(s.tp, s.tp + s.fn);
  return s;
}

BevFusionClassScore ScoreBevFusion(const ClassCounts& counts) {
  BevFusionClassScore s;
  s.present = counts.gt_all > 0;
  for (std::size_t k = 0; k < kNumBevFusionThresholds; ++k) {
    s.tp[k] = counts.bev_tp[k];
    s.fp[k] = counts.bev_pos[k] - counts.bev_tp[k];
    s.fn[k] = counts.gt_all - counts.bev_tp[k];
    s.iou[k] = static_cast<double>(s.tp[k]) / (static_cast<double>(s.tp[k] + s.fp[k] + s.fn[k]) + 1e-7);
    // The first threshold wins a tie, as torch's max returns the first index.
    if (k == 0 || s.iou[k] > s.max_iou) {
      s.max_iou = s.iou[k];
      s.best_threshold = kBevFusionThresholdsPercent[k] / 100.0;
    }
  }
  return s;
}

std::optional<double> PonMean(const std::vector<ClassCounts>& classes) {
  double sum = 0;
  int present = 0;
  for (const ClassCounts& c : classes) {
    const PonClassScore s = ScorePon(c);
    if (!s.present) continue;
    sum += *s.iou;
    ++present;
  }
  if (present == 0) return std::nullopt;
  return sum / present;
}

double BevFusionMean(const std::vector<ClassCounts>& classes) {
  if (classes.empty()) return 0;
  double sum = 0;
  for (const ClassCounts& c : classes) sum += ScoreBevFusion(c).max_iou;
  return sum / static_cast<double>(classes.size());
}

PrCurve ComputePrCurve(const ClassHistogram& h) {
  PrCurve curve;
  std::uint64_t gt = 0;
  for (int b = 0; b <= kPrBins; ++b) gt += h.positive[b];
  // Cumulative from the top: cells passing at least b thresholds.
  std::vector<std::uint64_t> tp(kPrBins + 2, 0), pos(kPrBins + 2, 0);
  for (int b = kPrBins; b >= 0; --b) {
    tp[b] = tp[b + 1] + h.positive[b];
    pos[b] = pos[b + 1] + h.positive[b] + h.negative[b];
  }
  for (int b = 1; b <= kPrBins; ++b) {
    curve.threshold.push_back(static_cast<double>(b) / kPrBins);
    curve.precision.push_back(Ratio(tp[b], pos[b]));
    curve.recall.push_back(gt ? static_cast<double>(tp[b]) / gt : 0.0);
  }
  if (gt > 0) {
    double ap = 0;
    for (int i = 0; i < kPrBins; ++i) {
      const double next_recall = i + 1 < kPrBins ? curve.recall[i + 1] : 0.0;
      ap += (curve.recall[i] - next_recall) * curve.precision[i].value_or(0.0);
    }
    curve.ap = ap;
  }
  return curve;
}

std::string EvalTable(const EvalResult& r) {
  std::ostringstream out;
  const EvalOptions& o = r.options;
  const records::LabelSetSpec& spec = r.spec;
  out << "labels: " << r.labels_source << " (v" << spec.format_version << ", " << spec.frame
      << " view, " << spec.rows << "x" << spec.cols << ", " << spec.num_layers()
      << " layers); predictions: " << r.predictions_source << "\n";
  out << "samples scored: " << r.samples;
  if (!r.missing_keys.empty()) out << "; labels without a prediction (skipped): " << r.missing_keys.size();
  if (!r.extra_keys.empty()) out << "; predictions without a label (ignored): " << r.extra_keys.size();
  if (!r.unscored_by_filter.empty()) out << "; outside the split: " << r.unscored_by_filter.size();
  out << "\n";
  char line[256];
  if (o.pon) {
    out << "\nPON protocol (score > " << o.threshold
        << ", visible cells only, counts summed over the split)\n";
    std::snprintf(line, sizeof line, "  %-22s %8s %10s %8s  %s\n", "class", "IoU", "precision",
                  "recall", "note");
    out << line;
    for (int c = 0; c < spec.num_layers(); ++c) {
      const PonClassScore s = ScorePon(r.totals.classes[c]);
      std::string note;
      if (!s.present) note = "absent from the ground truth: not in the mean";
      else if (s.tp + s.fp == 0) note = "no positive prediction: IoU 0, precision undefined";
      std::snprintf(line, sizeof line, "  %-22s %8s %10s %8s  %s\n", spec.layer_names[c].c_str(),
                    Fixed(s.iou).c_str(), Fixed(s.precision).c_str(), Fixed(s.recall).c_str(),
                    note.c_str());
      out << line;
    }
    out << "  mean IoU (the paper's figure, over classes present): " << Fixed(PonMean(r.totals.classes))
        << "\n";
  }
  if (o.bevfusion) {
    out << "\nBEVFusion protocol (score >= t, all cells, IoU = tp / (tp + fp + fn + 1e-7))\n";
    std::snprintf(line, sizeof line, "  %-22s", "class");
    out << line;
    for (int t : kBevFusionThresholdsPercent) {
      std::snprintf(line, sizeof line, "%8s", Percent(t).c_str());
      out << line;
    }
    out << "     max\n";
    for (int c = 0; c < spec.num_layers(); ++c) {
      const BevFusionClassScore s = ScoreBevFusion(r.totals.classes[c]);
      std::snprintf(line, sizeof line, "  %-22s", spec.layer_names[c].c_str());
      out << line;
      for (double v : s.iou) {
        std::snprintf(line, sizeof line, "%8.4f", v);
        out << line;
      }
      std::snprintf(line, sizeof line, "%8.4f%s\n", s.max_iou, s.present ? "" : "  (absent)");
      out << line;
    }
    out << "  mean of the per-class maxima (BEVFusion's mIoU): " << Fixed(BevFusionMean(r.totals.classes))
        << "\n";
    for (const ClassCounts& c : r.totals.classes)
      if (c.gt_all == 0) {
        out << "  (classes marked absent have no ground truth: IoU 0, and BEVFusion's mean counts them)\n";
        break;
      }
  }

  auto header = [&](const std::string& title) {
    out << "\n" << title << "\n";
    std::snprintf(line, sizeof line, "  %-28s %8s %10s %12s\n", "", "samples", o.pon ? "PON mIoU" : "",
                  o.bevfusion ? "BEVF mIoU" : "");
    out << line;
  };
  header("by distance from the " + OriginName(spec) + " (" + Fixed(r.totals.by_distance.empty() ? 0 : o.distance_bin_m, 0) +
         " m bins; 'samples' = cells)");
  for (std::size_t b = 0; b < r.totals.by_distance.size(); ++b) {
    const auto& classes = r.totals.by_distance[b];
    if (classes.empty() || classes[0].cells_all == 0) continue;
    const std::string name = Fixed(b * o.distance_bin_m, 0) + "-" + Fixed((b + 1) * o.distance_bin_m, 0) + " m";
    out << GroupLine(name, classes[0].cells_all, classes, o);
  }
  if (r.has_scenes) {
    header("by scene");
    for (const GroupCounts& g : r.by_scene) out << GroupLine(g.name, g.samples, g.classes, o);
  }
  if (r.has_locations) {
    header("by location");
    for (const GroupCounts& g : r.by_location) out << GroupLine(g.name, g.samples, g.classes, o);
  }
  if (r.has_conditions) {
    header("by condition (scene description)");
    for (const GroupCounts& g : r.by_condition) out << GroupLine(g.name, g.samples, g.classes, o);
  }
  if (!r.has_scenes || !r.has_locations || !r.has_conditions) {
    out << "\nskipped:";
    if (!r.has_scenes) out << " per-scene";
    if (!r.has_locations) out << " per-location";
    if (!r.has_conditions) out << " day/night/rain";
    out << " breakdown(s): no scene information for every label (give --dataroot D";
    out << (r.labels_source == "shards" ? "; shards name only the scene)" : ")") << "\n";
  }
  return out.str();
}

std::string EvalJson(const EvalResult& r) {
  const EvalOptions& o = r.options;
  const records::LabelSetSpec& spec = r.spec;
  Json j;
  j["format"] = "bevforge-eval-v1";
  j["labels"] = {{"source", r.labels_source},   {"format_version", spec.format_version},
                 {"frame", spec.frame},         {"rows", spec.rows},
                 {"cols", spec.cols},           {"resolution_m", spec.resolution_m},
                 {"layers", spec.layer_names}, {"listed", r.labels_listed}};
  j["predictions"] = {{"source", r.predictions_source}};
  j["samples"] = r.samples;
  j["missing"] = {{"count", r.missing_keys.size()}, {"keys", r.missing_keys}};
  j["extra"] = {{"count", r.extra_keys.size()}, {"keys", r.extra_keys}};
  j["outside_split"] = r.unscored_by_filter.size();
  Json counts = Json::array();
  for (int c = 0; c < spec.num_layers(); ++c) {
    const ClassCounts& k = r.totals.classes[c];
    counts.push_back({{"name", spec.layer_names[c]},
                      {"cells_all", k.cells_all},
                      {"cells_visible", k.cells_visible},
                      {"gt_all", k.gt_all},
                      {"gt_visible", k.gt_visible}});
  }
  j["cells"] = counts;
  if (o.pon) {
    Json pon;
    pon["threshold"] = o.threshold;
    pon["rule"] = "score > threshold; visible cells; IoU = tp / (tp + fp + fn); mean over classes present";
    pon["mean_iou"] = OrNull(PonMean(r.totals.classes));
    Json classes = Json::array(), absent = Json::array(), no_positive = Json::array();
    for (int c = 0; c < spec.num_layers(); ++c) {
      const PonClassScore s = ScorePon(r.totals.classes[c]);
      classes.push_back({{"name", spec.layer_names[c]}, {"present", s.present}, {"tp", s.tp},
                         {"fp", s.fp}, {"fn", s.fn}, {"iou", OrNull(s.iou)},
                         {"precision", OrNull(s.precision)}, {"recall", OrNull(s.recall)}});
      if (!s.present) absent.push_back(spec.layer_names[c]);
      else if (s.tp + s.fp == 0) no_positive.push_back(spec.layer_names[c]);
    }
    pon["classes"] = classes;
    pon["absent_classes"] = absent;
    pon["no_positive_predictions"] = no_positive;
    j["pon"] = pon;
  }
  if (o.bevfusion) {
    Json bev;
    Json thresholds = Json::array();
    for (int t : kBevFusionThresholdsPercent) thresholds.push_back(t / 100.0);
    bev["thresholds"] = thresholds;
    bev["rule"] = "score >= t; all cells; IoU = tp / (tp + fp + fn + 1e-7); max over t; mean of maxima";
    bev["mean_iou"] = BevFusionMean(r.totals.classes);
    Json classes = Json::array();
    for (int c = 0; c < spec.num_layers(); ++c) {
      const BevFusionClassScore s = ScoreBevFusion(r.totals.classes[c]);
      classes.push_back({{"name", spec.layer_names[c]}, {"present", s.present}, {"tp", s.tp},
                         {"fp", s.fp}, {"fn", s.fn}, {"iou", s.iou}, {"max_iou", s.max_iou},
                         {"best_threshold", s.best_threshold}});
    }
    bev["classes"] = classes;
    j["bevfusion"] = bev;
  }
  Json bins = Json::array();
  for (std::size_t b = 0; b < r.totals.by_distance.size(); ++b) {
    GroupCounts g{"", 0, r.totals.by_distance[b]};
    g.samples = g.classes.empty() ? 0 : g.classes[0].cells_all;
    Json bin = GroupJson(g, o);
    bin.erase("name");
    bin.erase("samples");
    bin["min_m"] = b * o.distance_bin_m;
    bin["max_m"] = (b + 1) * o.distance_bin_m;
    bin["cells"] = g.samples;
    bins.push_back(bin);
  }
  j["by_distance"] = {{"bin_m", o.distance_bin_m}, {"from", OriginName(spec)}, {"bins", bins}};
  auto groups = [&](const std::vector<GroupCounts>& list, bool available) {
    if (!available) return Json(nullptr);
    Json a = Json::array();
    for (const GroupCounts& g : list) a.push_back(GroupJson(g, o));
    return a;
  };
  j["by_scene"] = groups(r.by_scene, r.has_scenes);
  j["by_location"] = groups(r.by_location, r.has_locations);
  j["by_condition"] = groups(r.by_condition, r.has_conditions);
  if (!r.totals.pr.empty()) {
    Json curves = Json::array();
    for (int c = 0; c < spec.num_layers(); ++c) {
      const PrCurve curve = ComputePrCurve(r.totals.pr[c]);
      Json precision = Json::array();
      for (const auto& p : curve.precision) precision.push_back(OrNull(p));
      curves.push_back({{"name", spec.layer_names[c]}, {"ap", OrNull(curve.ap)},
                        {"thresholds", curve.threshold}, {"precision", precision},
                        {"recall", curve.recall}});
    }
    j["pr_curves"] = {{"population", "visible cells"}, {"rule", "positive when score >= threshold"},
                      {"classes", curves}};
  }
  return j.dump(2) + "\n";
}

}  // namespace bev::eval
