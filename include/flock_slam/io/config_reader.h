// Reading YAML configuration strictly: every key must be one the code knows
// (a typo is an error listing the valid keys), every value must have the
// right type and range, and errors name the file and the key. Used for the
// simulator's scenarios and the SLAM configuration.
#pragma once

#include <yaml-cpp/yaml.h>

#include <set>
#include <stdexcept>
#include <string>
#include <type_traits>

namespace flock_slam::io {

// %g of a number, for error messages.
std::string format_number(double value);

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

  // Reads node[key] into *value when present; a value of the wrong type
  // fails with the value as written and the type expected.
  template <typename T>
  void get(const YAML::Node& node, const char* key, const std::string& where, T* value) const {
    if (!node[key]) return;
    try {
      *value = node[key].as<T>();
    } catch (const YAML::Exception&) {
      fail(where + "." + key, "is " + describe(node[key]) + ", expected " + type_name<T>());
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
  // "'-3'", "a list", "a mapping", "empty": the value as the error shows it.
  static std::string describe(const YAML::Node& value);
  template <typename T>
  static const char* type_name() {
    if constexpr (std::is_same_v<T, bool>) {
      return "true or false";
    } else if constexpr (std::is_integral_v<T> && std::is_unsigned_v<T>) {
      return "a whole number >= 0";
    } else if constexpr (std::is_integral_v<T>) {
      return "a whole number";
    } else if constexpr (std::is_floating_point_v<T>) {
      return "a number";
    } else if constexpr (std::is_same_v<T, std::string>) {
      return "a string";
    } else {
      return "another type";
    }
  }

  std::string path_;
};

}  // namespace flock_slam::io
