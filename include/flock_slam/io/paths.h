// Small path helpers for files that name other files (a map YAML its image,
// a scenario its world): relative names are read beside the naming file.
#pragma once

#include <sys/stat.h>

#include <cerrno>
#include <stdexcept>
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

// Like mkdir -p; throws std::runtime_error naming the part that failed.
inline void make_dirs(const std::string& path) {
  for (std::size_t slash = path.find('/', 1);; slash = path.find('/', slash + 1)) {
    const std::string part = path.substr(0, slash);
    if (mkdir(part.c_str(), 0755) != 0 && errno != EEXIST) {
      throw std::runtime_error("cannot create output folder '" + part + "'");
    }
    if (slash == std::string::npos) break;
  }
}

}  // namespace flock_slam::io
