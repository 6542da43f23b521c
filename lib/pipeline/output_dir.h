#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "records/labels_json.h"

namespace bev::pipeline {

struct FailedItem {
  std::string item;   // sample token / log + timestamp
  std::string error;
  bool bad_input = true;  // an InputError; false: an internal or I/O failure
};

// Makes `out_dir` ready for a (possibly resumed) run: writes labels.json, or,
// when one is already there, checks that it describes the same options so a
// rerun never mixes labels of two semantics (throws InputError otherwise).
// Temp files that a killed run left behind are removed.
void PrepareOutputDir(const std::filesystem::path& out_dir,
                      const records::LabelSetDescription& description);

// Writes <out>/failures.json listing `failures`, or removes a stale one when
// there are none, so the file always describes the latest run.
void WriteFailures(const std::filesystem::path& out_dir, const std::vector<FailedItem>& failures);

}  // namespace bev::pipeline
