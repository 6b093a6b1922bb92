// Small path helpers for files that name other files (a map YAML its image,
// a scenario its world): relative names are read beside the naming file.
#pragma once

#include <string>

namespace flock_slam::io {

inline std::string folder_of(const std::string& file) {
  const std::size_t slash = file.find_last_of('/');
  return slash == std::string::npos ? std::string(".") : file.substr(0, slash);
}

// `name` as given when absolute, else relative to the folder of `file`.
inline std::string resolve_beside(const std::string& file, const std::string& name) {
  return !name.empty() && name[0] == '/' ? name : folder_of(file) + "/" + name;
}

}  // namespace flock_slam::io
