#include "flock_slam/io/config_reader.h"

#include <cmath>
#include <cstdio>
#include <filesystem>

namespace flock_slam::io {
namespace {

std::string join(const std::set<std::string>& names) {
  std::string list;
  for (const std::string& name : names) list += (list.empty() ? "" : ", ") + name;
  return list;
}

}  // namespace

std::string format_number(double value) {
  char text[32];
  std::snprintf(text, sizeof(text), "%g", value);
  return text;
}

std::string ConfigReader::describe(const YAML::Node& value) {
  if (value.IsScalar()) return "'" + value.Scalar() + "'";
  if (value.IsSequence()) return "a list";
  if (value.IsMap()) return "a mapping";
  return "empty";
}

YAML::Node ConfigReader::load(const std::string& kind) const {
  std::error_code error;
  if (std::filesystem::is_directory(path_, error)) {
    throw std::runtime_error("'" + path_ + "' is a folder, not a " + kind + " file");
  }
  try {
    return YAML::LoadFile(path_);
  } catch (const YAML::BadFile&) {
    throw std::runtime_error("cannot open " + kind + " file '" + path_ + "'");
  } catch (const YAML::Exception& error) {
    throw std::runtime_error("'" + path_ + "' is not valid YAML: " + error.what());
  }
}

void ConfigReader::check_keys(const YAML::Node& node, const std::string& where,
                              const std::set<std::string>& allowed) const {
  if (!node.IsMap()) fail(where, "expected a mapping");
  for (const auto& item : node) {
    const std::string key = item.first.as<std::string>();
    if (!allowed.count(key)) fail(where, "unknown key '" + key + "' (valid: " + join(allowed) + ")");
  }
}

double ConfigReader::positive(const YAML::Node& node, const char* key, const std::string& where, double value) const {
  get(node, key, where, &value);
  if (!(value > 0.0) || !std::isfinite(value)) fail(where + "." + key, "is " + format_number(value) + ", must be positive");
  return value;
}

double ConfigReader::non_negative(const YAML::Node& node, const char* key, const std::string& where,
                                  double value) const {
  get(node, key, where, &value);
  if (!(value >= 0.0) || !std::isfinite(value)) fail(where + "." + key, "is " + format_number(value) + ", must be >= 0");
  return value;
}

double ConfigReader::in_range(const YAML::Node& node, const char* key, const std::string& where, double value,
                              double lo, double hi) const {
  get(node, key, where, &value);
  if (!(value >= lo && value <= hi)) {
    fail(where + "." + key, "is " + format_number(value) + ", must be in [" + format_number(lo) + ", " + format_number(hi) + "]");
  }
  return value;
}

std::string ConfigReader::choice(const YAML::Node& node, const char* key, const std::string& where,
                                 std::string value, const std::set<std::string>& choices) const {
  get(node, key, where, &value);
  if (!choices.count(value)) fail(where + "." + key, "'" + value + "' is not one of: " + join(choices));
  return value;
}

}  // namespace flock_slam::io
