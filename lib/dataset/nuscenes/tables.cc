#include "dataset/nuscenes/tables.h"

#include <exception>
#include <string>
#include <thread>
#include <unordered_map>
#include <unordered_set>
#include <utility>

#include "core/check.h"
#include "core/files.h"
#include "core/input_error.h"
#include "dataset/nuscenes/categories.h"
#include "dataset/nuscenes/json_records.h"
#include "scene/validate.h"

namespace bev::dataset::nuscenes {
namespace {

namespace fs = std::filesystem;
namespace od = simdjson::ondemand;
using internal::CheckRequired;
using internal::ForEachRecord;
using internal::GetBool;
using internal::GetDouble;
using internal::GetInt64;
using internal::GetNumbers;
using internal::GetString;
using internal::GetToken;
using internal::RecordContext;

// The shared rule for poses (scene/validate.h): finite, unit quaternion,
// translation within bounds. The quaternion is kept as read: MakeRigid3
// normalises it where it is used, so labels keep their bytes.
void ValidatePose(std::array<double, 4>* rotation_wxyz, const std::array<double, 3>& translation,
                  const fs::path& file, std::size_t record) {
  const scene::ValueSource source{file, std::to_string(record)};
  scene::ValidatedQuaternion(*rotation_wxyz, source, "rotation");
  scene::ValidateTranslation(translation.data(), 3, source, "translation");
}

// "12 (token 0123...)": errors name a record by index and token.
std::string RecordName(std::size_t index, const Token& token) {
  return std::to_string(index) + " (token " + token.Hex() + ")";
}

[[noreturn]] void ThrowDangling(const fs::path& file, std::size_t index, const Token& token,
                                const char* field, const Token& target,
                                std::string_view target_table) {
  throw InputError(file, RecordName(index, token), field,
                   "token " + target.Hex() + " names no record in " + std::string(target_table));
}

// Registers a record's token; a second record with the same token is bad data.
void AddToken(TokenIndex* index, const Token& token, std::size_t record, const fs::path& file) {
  if (!index->Insert(token, static_cast<Index>(record)))
    throw InputError(file, RecordName(record, token), "token", "duplicate token");
}

// Resolves `target` in `index`; "" gives kNone when `allow_empty`.
Index Resolve(const TokenIndex& index, const Token& target, const fs::path& file,
              std::size_t record, const Token& own_token, const char* field,
              std::string_view target_table, bool allow_empty = false) {
  if (target.IsNull()) {
    if (allow_empty) return kNone;
    throw InputError(file, RecordName(record, own_token), field, "empty token");
  }
  const Index found = index.Find(target);
  if (found == kNone) ThrowDangling(file, record, own_token, field, target, target_table);
  return found;
}

std::string StringField(od::value& value, const RecordContext& where, const char* field) {
  return std::string(GetString(value, where, field));
}

struct Paths {
  explicit Paths(const fs::path& dir) : dir(dir) {}
  fs::path Of(std::string_view table) const { return dir / (std::string(table) + ".json"); }
  fs::path dir;
};

// The record-by-record parsers. Each checks required fields, parses tokens,
// and resolves foreign keys into tables loaded before it.

struct SmallIndices {
  TokenIndex sensor, calibrated_sensor, log, scene, sample, category, instance, attribute;
  std::unordered_map<std::string, std::uint8_t> visibility_bin;  // token "1".."4" -> bin
};

void LoadSensors(const fs::path& file, Tables* t, SmallIndices* ix) {
  ForEachRecord(file, [&](od::object& object, const RecordContext& where) {
    Sensor sensor;
    std::uint64_t seen = 0;
    for (od::field field : object) {
      const std::string_view key = field.unescaped_key();
      od::value value = field.value();
      if (key == "token") {
        sensor.token = GetToken(value, where, "token");
        seen |= 1;
      } else if (key == "channel") {
        sensor.channel = StringField(value, where, "channel");
        seen |= 2;
      } else if (key == "modality") {
        sensor.modality = StringField(value, where, "modality");
        seen |= 4;
      }
    }
    CheckRequired(seen, {"token", "channel", "modality"}, where);
    AddToken(&ix->sensor, sensor.token, where.record, file);
    t->sensors.push_back(std::move(sensor));
  });
}

void LoadCalibratedSensors(const fs::path& file, Tables* t, SmallIndices* ix) {
  ForEachRecord(file, [&](od::object& object, const RecordContext& where) {
    CalibratedSensor cs;
    Token sensor_token;
    std::uint64_t seen = 0;
    for (od::field field : object) {
      const std::string_view key = field.unescaped_key();
      od::value value = field.value();
      if (key == "token") {
        cs.token = GetToken(value, where, "token");
        seen |= 1;
      } else if (key == "sensor_token") {
        sensor_token = GetToken(value, where, "sensor_token");
        seen |= 2;
      } else if (key == "translation") {
        GetNumbers(value, where, "translation", 3, cs.translation.data());
        seen |= 4;
      } else if (key == "rotation") {
        GetNumbers(value, where, "rotation", 4, cs.rotation_wxyz.data());
        seen |= 8;
      } else if (key == "camera_intrinsic") {
        // [] for non-cameras, else 3 rows of 3 numbers.
        od::array rows;
        if (value.get_array().get(rows))
          throw InputError(file, where.record, "camera_intrinsic", "expected [] or a 3x3 matrix");
        std::size_t row = 0;
        for (auto row_value : rows) {
          od::value row_v;
          if (row >= 3 || row_value.get(row_v))
            throw InputError(file, where.record, "camera_intrinsic", "expected [] or a 3x3 matrix");
          GetNumbers(row_v, where, "camera_intrinsic", 3, cs.intrinsics_rowmajor.data() + 3 * row);
          ++row;
        }
        if (row != 0 && row != 3)
          throw InputError(file, where.record, "camera_intrinsic", "expected [] or a 3x3 matrix");
        cs.has_intrinsics = row == 3;
        seen |= 16;
      }
    }
    CheckRequired(seen, {"token", "sensor_token", "translation", "rotation", "camera_intrinsic"},
                  where);
    ValidatePose(&cs.rotation_wxyz, cs.translation, file, where.record);
    if (cs.has_intrinsics) {
      const scene::ValueSource source{file, std::to_string(where.record)};
      for (double v : cs.intrinsics_rowmajor) scene::ValidateFinite(v, source, "camera_intrinsic");
      scene::ValidateFocalLength(cs.intrinsics_rowmajor[0], source, "camera_intrinsic");
      scene::ValidateFocalLength(cs.intrinsics_rowmajor[4], source, "camera_intrinsic");
    }
    cs.sensor = Resolve(ix->sensor, sensor_token, file, where.record, cs.token, "sensor_token",
                        "sensor.json");
    AddToken(&ix->calibrated_sensor, cs.token, where.record, file);
    t->calibrated_sensors.push_back(cs);
  });
}

void LoadLogs(const fs::path& file, Tables* t, SmallIndices* ix) {
  ForEachRecord(file, [&](od::object& object, const RecordContext& where) {
    Log log;
    std::uint64_t seen = 0;
    for (od::field field : object) {
      const std::string_view key = field.unescaped_key();
      od::value value = field.value();
      if (key == "token") {
        log.token = GetToken(value, where, "token");
        seen |= 1;
      } else if (key == "logfile") {
        log.logfile = StringField(value, where, "logfile");
        seen |= 2;
      } else if (key == "location") {
        log.location = StringField(value, where, "location");
        seen |= 4;
      }
    }
    CheckRequired(seen, {"token", "logfile", "location"}, where);
    if (!IsPlainFileName(log.location))
      throw InputError(file, where.record, "location",
                       "\"" + log.location +
                           "\" is not a plain name (it names maps/expansion/<location>.json)");
    AddToken(&ix->log, log.token, where.record, file);
    t->logs.push_back(std::move(log));
  });
}

// map.json is only validated: its log_tokens must name logs.
void CheckMaps(const fs::path& file, const SmallIndices& ix) {
  ForEachRecord(file, [&](od::object& object, const RecordContext& where) {
    Token token;
    std::vector<Token> log_tokens;
    std::uint64_t seen = 0;
    for (od::field field : object) {
      const std::string_view key = field.unescaped_key();
      od::value value = field.value();
      if (key == "token") {
        token = GetToken(value, where, "token");
        seen |= 1;
      } else if (key == "log_tokens") {
        od::array array;
        if (value.get_array().get(array))
          throw InputError(file, where.record, "log_tokens", "expected an array of tokens");
        for (od::value element : array) log_tokens.push_back(GetToken(element, where, "log_tokens"));
        seen |= 2;
      }
    }
    CheckRequired(seen, {"token", "log_tokens"}, where);
    for (const Token& log : log_tokens)
      Resolve(ix.log, log, file, where.record, token, "log_tokens", "log.json");
  });
}

void LoadAttributes(const fs::path& file, SmallIndices* ix) {
  ForEachRecord(file, [&](od::object& object, const RecordContext& where) {
    Token token;
    std::uint64_t seen = 0;
    for (od::field field : object) {
      const std::string_view key = field.unescaped_key();
      od::value value = field.value();
      if (key == "token") {
        token = GetToken(value, where, "token");
        seen |= 1;
      }
    }
    CheckRequired(seen, {"token"}, where);
    AddToken(&ix->attribute, token, where.record, file);
  });
}

void LoadVisibility(const fs::path& file, SmallIndices* ix) {
  ForEachRecord(file, [&](od::object& object, const RecordContext& where) {
    std::string token;
    std::uint64_t seen = 0;
    for (od::field field : object) {
      const std::string_view key = field.unescaped_key();
      od::value value = field.value();
      if (key == "token") {
        token = StringField(value, where, "token");
        seen |= 1;
      }
    }
    CheckRequired(seen, {"token"}, where);
    // nuScenes visibility tokens are the bin numbers themselves.
    if (token.size() != 1 || token[0] < '1' || token[0] > '4')
      throw InputError(file, where.record, "token", "expected \"1\"..\"4\", got \"" + token + "\"");
    if (!ix->visibility_bin.emplace(token, static_cast<std::uint8_t>(token[0] - '0')).second)
      throw InputError(file, where.record, "token", "duplicate token");
  });
}

void LoadCategories(const fs::path& file, Tables* t, SmallIndices* ix) {
  ForEachRecord(file, [&](od::object& object, const RecordContext& where) {
    Category category;
    std::uint64_t seen = 0;
    for (od::field field : object) {
      const std::string_view key = field.unescaped_key();
      od::value value = field.value();
      if (key == "token") {
        category.token = GetToken(value, where, "token");
        seen |= 1;
      } else if (key == "name") {
        category.name = StringField(value, where, "name");
        seen |= 2;
      }
    }
    CheckRequired(seen, {"token", "name"}, where);
    category.class_index = DetectionClassIndex(category.name);
    AddToken(&ix->category, category.token, where.record, file);
    t->categories.push_back(std::move(category));
  });
}

void LoadScenes(const fs::path& file, Tables* t, SmallIndices* ix,
                std::vector<std::pair<Token, Token>>* first_last) {
  ForEachRecord(file, [&](od::object& object, const RecordContext& where) {
    Scene scene;
    Token log_token, first, last;
    std::uint64_t seen = 0;
    for (od::field field : object) {
      const std::string_view key = field.unescaped_key();
      od::value value = field.value();
      if (key == "token") {
        scene.token = GetToken(value, where, "token");
        seen |= 1;
      } else if (key == "name") {
        scene.name = StringField(value, where, "name");
        seen |= 2;
      } else if (key == "log_token") {
        log_token = GetToken(value, where, "log_token");
        seen |= 4;
      } else if (key == "first_sample_token") {
        first = GetToken(value, where, "first_sample_token");
        seen |= 8;
      } else if (key == "last_sample_token") {
        last = GetToken(value, where, "last_sample_token");
        seen |= 16;
      } else if (key == "nbr_samples") {
        scene.nbr_samples = static_cast<int>(GetInt64(value, where, "nbr_samples"));
        seen |= 32;
      } else if (key == "description") {
        scene.description = StringField(value, where, "description");
      }
    }
    CheckRequired(seen,
                  {"token", "name", "log_token", "first_sample_token", "last_sample_token",
                   "nbr_samples"},
                  where);
    scene.log = Resolve(ix->log, log_token, file, where.record, scene.token, "log_token", "log.json");
    AddToken(&ix->scene, scene.token, where.record, file);
    first_last->emplace_back(first, last);
    t->scenes.push_back(std::move(scene));
  });
}

void LoadSamples(const fs::path& file, Tables* t, SmallIndices* ix,
                 std::vector<std::pair<Token, Token>>* prev_next) {
  ForEachRecord(file, [&](od::object& object, const RecordContext& where) {
    SampleRecord sample;
    Token scene_token, prev, next;
    std::uint64_t seen = 0;
    for (od::field field : object) {
      const std::string_view key = field.unescaped_key();
      od::value value = field.value();
      if (key == "token") {
        sample.token = GetToken(value, where, "token");
        seen |= 1;
      } else if (key == "timestamp") {
        sample.timestamp_us = GetInt64(value, where, "timestamp");
        seen |= 2;
      } else if (key == "scene_token") {
        scene_token = GetToken(value, where, "scene_token");
        seen |= 4;
      } else if (key == "prev") {
        prev = GetToken(value, where, "prev", /*allow_empty=*/true);
        seen |= 8;
      } else if (key == "next") {
        next = GetToken(value, where, "next", /*allow_empty=*/true);
        seen |= 16;
      }
    }
    CheckRequired(seen, {"token", "timestamp", "scene_token", "prev", "next"}, where);
    sample.scene = Resolve(ix->scene, scene_token, file, where.record, sample.token, "scene_token",
                           "scene.json");
    AddToken(&ix->sample, sample.token, where.record, file);
    prev_next->emplace_back(prev, next);
    t->samples.push_back(std::move(sample));
  });
  for (std::size_t i = 0; i < t->samples.size(); ++i) {
    SampleRecord& s = t->samples[i];
    s.prev = Resolve(ix->sample, (*prev_next)[i].first, file, i, s.token, "prev", "sample.json", true);
    s.next = Resolve(ix->sample, (*prev_next)[i].second, file, i, s.token, "next", "sample.json", true);
  }
}

void LoadInstances(const fs::path& file, Tables* t, SmallIndices* ix,
                   std::vector<std::pair<Token, Token>>* first_last) {
  ForEachRecord(file, [&](od::object& object, const RecordContext& where) {
    Instance instance;
    Token category_token, first, last;
    std::uint64_t seen = 0;
    for (od::field field : object) {
      const std::string_view key = field.unescaped_key();
      od::value value = field.value();
      if (key == "token") {
        instance.token = GetToken(value, where, "token");
        seen |= 1;
      } else if (key == "category_token") {
        category_token = GetToken(value, where, "category_token");
        seen |= 2;
      } else if (key == "first_annotation_token") {
        first = GetToken(value, where, "first_annotation_token");
        seen |= 4;
      } else if (key == "last_annotation_token") {
        last = GetToken(value, where, "last_annotation_token");
        seen |= 8;
      }
    }
    CheckRequired(seen, {"token", "category_token", "first_annotation_token", "last_annotation_token"},
                  where);
    instance.category = Resolve(ix->category, category_token, file, where.record, instance.token,
                                "category_token", "category.json");
    AddToken(&ix->instance, instance.token, where.record, file);
    first_last->emplace_back(first, last);
    t->instances.push_back(instance);
  });
}

// ---- the three large tables ----

struct EgoPoseResult {
  std::vector<EgoPose> poses;
  std::vector<Token> tokens;
  TokenIndex index;
};

// An upper bound on the records of a table file whose records take at least
// `min_record_bytes`: reserving it up front saves the copies (and page
// faults) of growing multi-million-entry vectors; untouched capacity costs
// address space, not memory.
std::size_t RecordCountBound(const fs::path& file, std::size_t min_record_bytes) {
  std::error_code error;
  const std::uintmax_t size = fs::file_size(file, error);
  return error ? 0 : static_cast<std::size_t>(size / min_record_bytes) + 1;
}

// Builds a large table's token index once its record count is known, so the
// index is sized once instead of growing.
void BuildIndex(const std::vector<Token>& tokens, const fs::path& file, TokenIndex* index) {
  index->Reserve(tokens.size());
  for (std::size_t r = 0; r < tokens.size(); ++r) AddToken(index, tokens[r], r, file);
}

void LoadEgoPoses(const fs::path& file, EgoPoseResult* out) {
  // A record holds at least its keys, a token and 8 numbers: > 100 bytes.
  const std::size_t bound = RecordCountBound(file, 100);
  internal::ReserveHuge(&out->poses, bound);
  internal::ReserveHuge(&out->tokens, bound);
  ForEachRecord(file, [&](od::object& object, const RecordContext& where) {
    EgoPose pose;
    Token token;
    std::uint64_t seen = 0;
    for (od::field field : object) {
      const std::string_view key = field.unescaped_key();
      od::value value = field.value();
      if (key == "token") {
        token = GetToken(value, where, "token");
        seen |= 1;
      } else if (key == "timestamp") {
        pose.timestamp_us = GetInt64(value, where, "timestamp");
        seen |= 2;
      } else if (key == "rotation") {
        GetNumbers(value, where, "rotation", 4, pose.rotation_wxyz.data());
        seen |= 4;
      } else if (key == "translation") {
        GetNumbers(value, where, "translation", 3, pose.translation.data());
        seen |= 8;
      }
    }
    CheckRequired(seen, {"token", "timestamp", "rotation", "translation"}, where);
    ValidatePose(&pose.rotation_wxyz, pose.translation, file, where.record);
    out->tokens.push_back(token);
    out->poses.push_back(pose);
  });
  BuildIndex(out->tokens, file, &out->index);
  out->tokens = std::vector<Token>();
}

// Every sample_data record's links, kept or not, for resolving after the
// parallel parse (ego_pose may still be loading while sample_data parses).
struct SampleDataResult {
  std::vector<SampleData> kept;
  std::string filename_pool;
  TokenIndex index;                 // token -> file record index, all records
  std::vector<Token> tokens;        // per file record
  std::vector<Token> ego_pose;      // per file record
  std::vector<Token> prev, next;    // per file record
  std::vector<Index> kept_of_record;  // file record -> kept index, kNone if dropped
};

void LoadSampleData(const fs::path& file, const Tables& t, const SmallIndices& ix,
                    const std::vector<bool>& sample_selected, const LoadOptions& options,
                    SampleDataResult* out) {
  // 13 keys and 5 tokens: > 250 bytes a record.
  const std::size_t bound = RecordCountBound(file, 250);
  for (std::vector<Token>* v : {&out->tokens, &out->ego_pose, &out->prev, &out->next})
    internal::ReserveHuge(v, bound);
  internal::ReserveHuge(&out->kept_of_record, bound);
  ForEachRecord(file, [&](od::object& object, const RecordContext& where) {
    SampleData data;
    Token sample_token, ego_token, cs_token, prev, next;
    std::string_view filename;
    std::int64_t width = 0, height = 0;
    std::uint64_t seen = 0;
    for (od::field field : object) {
      const std::string_view key = field.unescaped_key();
      od::value value = field.value();
      if (key == "token") {
        data.token = GetToken(value, where, "token");
        seen |= 1;
      } else if (key == "sample_token") {
        sample_token = GetToken(value, where, "sample_token");
        seen |= 2;
      } else if (key == "ego_pose_token") {
        ego_token = GetToken(value, where, "ego_pose_token");
        seen |= 4;
      } else if (key == "calibrated_sensor_token") {
        cs_token = GetToken(value, where, "calibrated_sensor_token");
        seen |= 8;
      } else if (key == "timestamp") {
        data.timestamp_us = GetInt64(value, where, "timestamp");
        seen |= 16;
      } else if (key == "is_key_frame") {
        data.is_key_frame = GetBool(value, where, "is_key_frame");
        seen |= 32;
      } else if (key == "filename") {
        if (seen & 64) throw InputError(file, where.record, "filename", "duplicate field");
        filename = GetString(value, where, "filename");
        // The view dies with the next field; keep-or-drop is decided below.
        out->filename_pool.append(filename);
        seen |= 64;
      } else if (key == "width") {
        width = GetInt64(value, where, "width");
        seen |= 128;
      } else if (key == "height") {
        height = GetInt64(value, where, "height");
        seen |= 256;
      } else if (key == "prev") {
        prev = GetToken(value, where, "prev", true);
        seen |= 512;
      } else if (key == "next") {
        next = GetToken(value, where, "next", true);
        seen |= 1024;
      }
    }
    CheckRequired(seen,
                  {"token", "sample_token", "ego_pose_token", "calibrated_sensor_token",
                   "timestamp", "is_key_frame", "filename", "width", "height", "prev", "next"},
                  where);
    const std::size_t filename_size = filename.size();
    const std::size_t filename_offset = out->filename_pool.size() - filename_size;
    if (width < 0 || width > 65535)
      throw InputError(file, RecordName(where.record, data.token), "width", "out of range");
    if (height < 0 || height > 65535)
      throw InputError(file, RecordName(where.record, data.token), "height", "out of range");
    data.width_px = static_cast<std::uint16_t>(width);
    data.height_px = static_cast<std::uint16_t>(height);
    data.sample = Resolve(ix.sample, sample_token, file, where.record, data.token, "sample_token",
                          "sample.json");
    data.calibrated_sensor = Resolve(ix.calibrated_sensor, cs_token, file, where.record,
                                     data.token, "calibrated_sensor_token",
                                     "calibrated_sensor.json");
    data.sensor = t.calibrated_sensors[data.calibrated_sensor].sensor;
    out->tokens.push_back(data.token);
    out->ego_pose.push_back(ego_token);
    out->prev.push_back(prev);
    out->next.push_back(next);

    const std::string& modality = t.sensors[data.sensor].modality;
    const bool wanted = modality == "lidar" ||
                        (modality == "camera" && (data.is_key_frame || options.keep_camera_sweeps)) ||
                        (modality != "lidar" && modality != "camera" && options.keep_radar);
    if (!wanted || !sample_selected[data.sample]) {
      out->filename_pool.resize(filename_offset);
      out->kept_of_record.push_back(kNone);
      return;
    }
    BEV_CHECK(out->filename_pool.size() < 0xFFFFFFFFu);
    data.filename_offset = static_cast<std::uint32_t>(filename_offset);
    data.filename_size = static_cast<std::uint32_t>(filename_size);
    out->kept_of_record.push_back(static_cast<Index>(out->kept.size()));
    out->kept.push_back(data);
  });
  BuildIndex(out->tokens, file, &out->index);
}

struct AnnotationResult {
  std::vector<Annotation> kept;
  TokenIndex index;  // all records
  std::vector<Token> tokens, prev, next;
  std::vector<Index> kept_of_record;
};

void LoadAnnotations(const fs::path& file, const Tables& t, const SmallIndices& ix,
                     const std::vector<bool>& sample_selected, AnnotationResult* out) {
  // 14 keys, 5 tokens, 10 numbers: > 250 bytes a record.
  const std::size_t bound = RecordCountBound(file, 250);
  for (std::vector<Token>* v : {&out->tokens, &out->prev, &out->next})
    internal::ReserveHuge(v, bound);
  internal::ReserveHuge(&out->kept_of_record, bound);
  internal::ReserveHuge(&out->kept, bound);
  ForEachRecord(file, [&](od::object& object, const RecordContext& where) {
    Annotation ann;
    Token sample_token, instance_token, prev, next;
    std::string_view visibility;
    std::vector<Token> attributes;
    std::uint64_t seen = 0;
    for (od::field field : object) {
      const std::string_view key = field.unescaped_key();
      od::value value = field.value();
      if (key == "token") {
        ann.token = GetToken(value, where, "token");
        seen |= 1;
      } else if (key == "sample_token") {
        sample_token = GetToken(value, where, "sample_token");
        seen |= 2;
      } else if (key == "instance_token") {
        instance_token = GetToken(value, where, "instance_token");
        seen |= 4;
      } else if (key == "visibility_token") {
        const std::string_view text = GetString(value, where, "visibility_token");
        if (!text.empty()) {
          const auto it = ix.visibility_bin.find(std::string(text));
          if (it == ix.visibility_bin.end())
            throw InputError(file, where.record, "visibility_token",
                             "token \"" + std::string(text) + "\" names no record in visibility.json");
          ann.visibility_bin = it->second;
        }
        seen |= 8;
      } else if (key == "attribute_tokens") {
        od::array array;
        if (value.get_array().get(array))
          throw InputError(file, where.record, "attribute_tokens", "expected an array of tokens");
        for (od::value element : array)
          attributes.push_back(GetToken(element, where, "attribute_tokens"));
        seen |= 16;
      } else if (key == "translation") {
        GetNumbers(value, where, "translation", 3, ann.translation.data());
        seen |= 32;
      } else if (key == "size") {
        GetNumbers(value, where, "size", 3, ann.size_wlh.data());
        seen |= 64;
      } else if (key == "rotation") {
        GetNumbers(value, where, "rotation", 4, ann.rotation_wxyz.data());
        seen |= 128;
      } else if (key == "prev") {
        prev = GetToken(value, where, "prev", true);
        seen |= 256;
      } else if (key == "next") {
        next = GetToken(value, where, "next", true);
        seen |= 512;
      } else if (key == "num_lidar_pts") {
        ann.num_lidar_pts = static_cast<std::int32_t>(GetInt64(value, where, "num_lidar_pts"));
        seen |= 1024;
      } else if (key == "num_radar_pts") {
        ann.num_radar_pts = static_cast<std::int32_t>(GetInt64(value, where, "num_radar_pts"));
        seen |= 2048;
      }
    }
    CheckRequired(seen,
                  {"token", "sample_token", "instance_token", "visibility_token",
                   "attribute_tokens", "translation", "size", "rotation", "prev", "next",
                   "num_lidar_pts", "num_radar_pts"},
                  where);
    ValidatePose(&ann.rotation_wxyz, ann.translation, file, where.record);
    {
      const scene::ValueSource source{file, std::to_string(where.record)};
      for (double extent : ann.size_wlh) scene::ValidateBoxSize(extent, source, "size");
    }
    ann.sample = Resolve(ix.sample, sample_token, file, where.record, ann.token, "sample_token",
                         "sample.json");
    ann.instance = Resolve(ix.instance, instance_token, file, where.record, ann.token,
                           "instance_token", "instance.json");
    ann.category = t.instances[ann.instance].category;
    for (const Token& attribute : attributes)
      Resolve(ix.attribute, attribute, file, where.record, ann.token, "attribute_tokens",
              "attribute.json");
    out->tokens.push_back(ann.token);
    out->prev.push_back(prev);
    out->next.push_back(next);
    if (!sample_selected[ann.sample]) {
      out->kept_of_record.push_back(kNone);
      return;
    }
    out->kept_of_record.push_back(static_cast<Index>(out->kept.size()));
    out->kept.push_back(ann);
  });
  BuildIndex(out->tokens, file, &out->index);
}

// Runs `work` on a thread; the exception (if any) is kept for the caller.
class Worker {
 public:
  template <typename F>
  explicit Worker(F work)
      : thread_([this, work]() {
          try {
            work();
          } catch (...) {
            error_ = std::current_exception();
          }
        }) {}
  // Joins; rethrows the worker's exception.
  void Finish() {
    if (thread_.joinable()) thread_.join();
    if (error_) std::rethrow_exception(error_);
  }
  ~Worker() {
    if (thread_.joinable()) thread_.join();
  }

 private:
  std::exception_ptr error_;
  std::thread thread_;
};

void BuildSceneOrder(const fs::path& file, const std::vector<std::pair<Token, Token>>& first_last,
                     const SmallIndices& ix, Tables* t) {
  for (std::size_t i = 0; i < t->scenes.size(); ++i) {
    Scene& scene = t->scenes[i];
    scene.first_sample = Resolve(ix.sample, first_last[i].first, file, i, scene.token,
                                 "first_sample_token", "sample.json");
    scene.last_sample = Resolve(ix.sample, first_last[i].second, file, i, scene.token,
                                "last_sample_token", "sample.json");
    for (Index s = scene.first_sample; s != kNone; s = t->samples[s].next) {
      if (t->samples[s].scene != i)
        throw InputError(file, RecordName(i, scene.token), "first_sample_token",
                         "the sample chain reaches sample " + t->samples[s].token.Hex() +
                             " of another scene");
      if (scene.samples.size() >= t->samples.size())
        throw InputError(file, RecordName(i, scene.token), "first_sample_token",
                         "the sample chain loops");
      scene.samples.push_back(s);
    }
    if (scene.samples.back() != scene.last_sample)
      throw InputError(file, RecordName(i, scene.token), "last_sample_token",
                       "is not the end of the chain from first_sample_token");
  }
}

}  // namespace

Index Tables::SensorByChannel(std::string_view channel) const {
  for (std::size_t i = 0; i < sensors.size(); ++i)
    if (sensors[i].channel == channel) return static_cast<Index>(i);
  return kNone;
}

Index Tables::SampleDataOf(Index sample, std::string_view channel) const {
  const Index sensor = SensorByChannel(channel);
  if (sensor == kNone) return kNone;
  const std::vector<Index>& by_sensor = samples[sample].data_by_sensor;
  return sensor < by_sensor.size() ? by_sensor[sensor] : kNone;
}

Tables LoadTables(const fs::path& dataroot, const std::string& version,
                  const LoadOptions& options) {
  const Paths paths(dataroot / version);
  if (!fs::is_directory(paths.dir)) throw InputError(paths.dir, "no such table directory");
  Tables t;
  t.dataroot = dataroot;
  t.version = version;
  SmallIndices ix;

  // Small tables first, in dependency order; each resolves into the earlier ones.
  LoadAttributes(paths.Of("attribute"), &ix);
  LoadVisibility(paths.Of("visibility"), &ix);
  LoadCategories(paths.Of("category"), &t, &ix);
  LoadSensors(paths.Of("sensor"), &t, &ix);
  LoadCalibratedSensors(paths.Of("calibrated_sensor"), &t, &ix);
  LoadLogs(paths.Of("log"), &t, &ix);
  CheckMaps(paths.Of("map"), ix);
  std::vector<std::pair<Token, Token>> scene_first_last;
  LoadScenes(paths.Of("scene"), &t, &ix, &scene_first_last);
  std::vector<std::pair<Token, Token>> sample_prev_next;
  LoadSamples(paths.Of("sample"), &t, &ix, &sample_prev_next);
  BuildSceneOrder(paths.Of("scene"), scene_first_last, ix, &t);
  std::vector<std::pair<Token, Token>> instance_first_last;
  LoadInstances(paths.Of("instance"), &t, &ix, &instance_first_last);

  // Scene selection decides which large-table records are kept.
  std::vector<bool> scene_selected(t.scenes.size(), options.scene_names.empty());
  for (const std::string& name : options.scene_names) {
    bool found = false;
    for (std::size_t i = 0; i < t.scenes.size(); ++i) {
      if (t.scenes[i].name == name) {
        scene_selected[i] = true;
        found = true;
      }
    }
    if (!found) throw InputError(paths.Of("scene"), "", "name", "no scene named " + name);
  }
  for (std::size_t i = 0; i < t.scenes.size(); ++i)
    if (scene_selected[i]) t.selected_scenes.push_back(static_cast<Index>(i));
  std::vector<bool> sample_selected(t.samples.size());
  for (std::size_t i = 0; i < t.samples.size(); ++i)
    sample_selected[i] = scene_selected[t.samples[i].scene];

  // The three large tables in parallel: they depend only on the small ones.
  SampleDataResult data;
  AnnotationResult anns;
  EgoPoseResult ego;
  {
    Worker data_worker([&] {
      LoadSampleData(paths.Of("sample_data"), t, ix, sample_selected, options, &data);
    });
    Worker ann_worker([&] {
      LoadAnnotations(paths.Of("sample_annotation"), t, ix, sample_selected, &anns);
    });
    // The calling thread takes the smallest table, then the caller's work:
    // its allocations stay in the main thread's malloc arena, whose memory
    // is already mapped (a worker's fresh arena faults in every page).
    std::exception_ptr ego_error, alongside_error;
    try {
      LoadEgoPoses(paths.Of("ego_pose"), &ego);
    } catch (...) {
      ego_error = std::current_exception();
    }
    try {
      if (options.alongside_large_tables) options.alongside_large_tables(std::as_const(t));
    } catch (...) {
      alongside_error = std::current_exception();
    }
    // Report errors in a fixed table order, whichever thread failed first.
    data_worker.Finish();
    ann_worker.Finish();
    if (ego_error) std::rethrow_exception(ego_error);
    if (alongside_error) std::rethrow_exception(alongside_error);
  }

  // Resolve the links that span the large tables, in file order.
  const fs::path sd_file = paths.Of("sample_data");
  for (std::size_t r = 0; r < data.tokens.size(); ++r) {
    const Index ego_index = Resolve(ego.index, data.ego_pose[r], sd_file, r, data.tokens[r],
                                    "ego_pose_token", "ego_pose.json");
    const Index prev = Resolve(data.index, data.prev[r], sd_file, r, data.tokens[r], "prev",
                               "sample_data.json", true);
    Resolve(data.index, data.next[r], sd_file, r, data.tokens[r], "next", "sample_data.json", true);
    const Index kept = data.kept_of_record[r];
    if (kept == kNone) continue;
    data.kept[kept].ego_pose = ego_index;
    data.kept[kept].prev = prev == kNone ? kNone : data.kept_of_record[prev];
  }
  const fs::path ann_file = paths.Of("sample_annotation");
  for (std::size_t r = 0; r < anns.tokens.size(); ++r) {
    const Index prev = Resolve(anns.index, anns.prev[r], ann_file, r, anns.tokens[r], "prev",
                               "sample_annotation.json", true);
    const Index next = Resolve(anns.index, anns.next[r], ann_file, r, anns.tokens[r], "next",
                               "sample_annotation.json", true);
    const Index kept = anns.kept_of_record[r];
    if (kept == kNone) continue;
    anns.kept[kept].prev = prev == kNone ? kNone : anns.kept_of_record[prev];
    anns.kept[kept].next = next == kNone ? kNone : anns.kept_of_record[next];
  }
  const fs::path instance_file = paths.Of("instance");
  for (std::size_t i = 0; i < t.instances.size(); ++i) {
    Resolve(anns.index, instance_first_last[i].first, instance_file, i, t.instances[i].token,
            "first_annotation_token", "sample_annotation.json");
    Resolve(anns.index, instance_first_last[i].second, instance_file, i, t.instances[i].token,
            "last_annotation_token", "sample_annotation.json");
  }

  t.ego_poses = std::move(ego.poses);
  t.sample_data = std::move(data.kept);
  t.filename_pool = std::move(data.filename_pool);
  t.annotations = std::move(anns.kept);

  // Per-sample indices, only for the selected scenes' samples.
  for (std::size_t s = 0; s < t.samples.size(); ++s)
    if (sample_selected[s]) t.samples[s].data_by_sensor.assign(t.sensors.size(), kNone);
  for (std::size_t k = 0; k < t.sample_data.size(); ++k) {
    const SampleData& d = t.sample_data[k];
    if (!d.is_key_frame) continue;
    Index& slot = t.samples[d.sample].data_by_sensor[d.sensor];
    if (slot != kNone)
      throw InputError(sd_file, "(token " + d.token.Hex() + ")", "sample_token",
                       "sample " + t.samples[d.sample].token.Hex() +
                           " already has a key frame of " + t.sensors[d.sensor].channel);
    slot = static_cast<Index>(k);
  }
  for (std::size_t k = 0; k < t.annotations.size(); ++k)
    t.samples[t.annotations[k].sample].annotations.push_back(static_cast<Index>(k));
  return t;
}

}  // namespace bev::dataset::nuscenes
