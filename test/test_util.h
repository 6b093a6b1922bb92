// Helpers shared by the tests: temporary folders, file contents, and where
// the shared datasets are.
#pragma once

#include <cstdlib>
#include <fstream>
#include <iterator>
#include <string>

#include <unistd.h>

namespace flock_slam::testing {

inline std::string temp_dir() {
  char pattern[] = "/tmp/flock_test_XXXXXX";
  const char* dir = mkdtemp(pattern);
  return dir ? dir : "/tmp";
}

inline void write_file(const std::string& path, const std::string& text) {
  std::ofstream(path) << text;
}

inline std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

inline bool exists(const std::string& path) { return access(path.c_str(), F_OK) == 0; }

inline std::string source_dir() { return FLOCK_SOURCE_DIR; }

// $FLOCK_DATASETS, else ../shared/datasets beside the clone.
inline std::string datasets_dir() {
  const char* env = std::getenv("FLOCK_DATASETS");
  return env && *env ? env : FLOCK_DATASETS_DIR;
}

}  // namespace flock_slam::testing
