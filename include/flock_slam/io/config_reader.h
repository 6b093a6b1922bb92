// Reading YAML configuration strictly: every key must be one the code knows
// (a typo is an error listing the valid keys), every value must have the
// right type and range, and errors name the file and the key. Used for the
// simulator's scenarios and the SLAM configuration.
#pragma once

#include <yaml-cpp/yaml.h>

#include <set>
#include <stdexcept>
#include <string>

namespace flock_slam::io {

class ConfigReader {
 public:
  explicit ConfigReader(std::string path) : path_(std::move(path)) {}

  // Parses the file; throws std::runtime_error naming it (as a `kind` file)
  // when it is missing or not YAML.
  YAML::Node load(const std::string& kind = "configuration") const;

  [[noreturn]] void fail(const std::string& where, const std::string& what) const {
    throw std::runtime_error(path_ + ": " + where + ": " + what);
  }

  void check_keys(const YAML::Node& node, const std::string& where, const std::set<std::string>& allowed) const;

  template <typename T>
  void get(const YAML::Node& node, const char* key, const std::string& where, T* value) const {
    if (!node[key]) return;
    try {
      *value = node[key].as<T>();
    } catch (const YAML::Exception&) {
      fail(where + "." + key, "has the wrong type");
    }
  }

  double positive(const YAML::Node& node, const char* key, const std::string& where, double value) const;
  double non_negative(const YAML::Node& node, const char* key, const std::string& where, double value) const;
  double in_range(const YAML::Node& node, const char* key, const std::string& where, double value, double lo,
                  double hi) const;
  // A choice among names; the error lists them.
  std::string choice(const YAML::Node& node, const char* key, const std::string& where, std::string value,
                     const std::set<std::string>& choices) const;

  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

}  // namespace flock_slam::io
