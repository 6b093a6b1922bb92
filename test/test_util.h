// Helpers shared by the tests: temporary folders, file contents, where the
// shared datasets are, and simple worlds.
#pragma once

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <system_error>
#include <vector>

#include <sys/wait.h>
#include <unistd.h>

#include "flock_slam/io/map_image.h"

namespace flock_slam::testing {

// Removed when the test program exits (kept with FLOCK_KEEP_TEST_DIRS set,
// to look at a failure's files): a suite run left hundreds behind before.
inline std::string temp_dir() {
  struct Made {
    std::vector<std::string> dirs;
    ~Made() {
      if (std::getenv("FLOCK_KEEP_TEST_DIRS")) return;
      std::error_code ignored;
      for (const std::string& d : dirs) std::filesystem::remove_all(d, ignored);
    }
  };
  static Made made;
  char pattern[] = "/tmp/flock_test_XXXXXX";
  const char* dir = mkdtemp(pattern);
  if (!dir) return "/tmp";
  made.dirs.push_back(dir);
  return dir;
}

inline void write_file(const std::string& path, const std::string& text) {
  std::ofstream(path) << text;
}

inline std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// A shell command's exit code and its stdout and stderr together.
struct RunResult {
  int exit_code = -1;
  std::string output;
};

inline RunResult run(const std::string& command) {
  RunResult result;
  FILE* pipe = popen((command + " 2>&1").c_str(), "r");
  if (!pipe) return result;
  char buffer[4096];
  std::size_t n;
  while ((n = fread(buffer, 1, sizeof(buffer), pipe)) > 0) result.output.append(buffer, n);
  const int status = pclose(pipe);
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return result;
}

inline bool exists(const std::string& path) { return access(path.c_str(), F_OK) == 0; }

inline std::string source_dir() { return FLOCK_SOURCE_DIR; }

// $FLOCK_DATASETS, else ../shared/datasets beside the clone.
inline std::string datasets_dir() {
  const char* env = std::getenv("FLOCK_DATASETS");
  return env && *env ? env : FLOCK_DATASETS_DIR;
}

// An empty rectangle of `width` × `height` 0.05 m pixels whose border pixels
// are walls (map_server trinary values: 0 wall, 254 free).
inline io::MapImage walled_rectangle(int width, int height) {
  io::MapImage image;
  image.width = width;
  image.height = height;
  image.resolution_m = 0.05;
  image.pixels.assign(static_cast<std::size_t>(width) * height, 254);
  for (int x = 0; x < width; ++x) image.pixels[x] = image.pixels[static_cast<std::size_t>(height - 1) * width + x] = 0;
  for (int y = 0; y < height; ++y) {
    image.pixels[static_cast<std::size_t>(y) * width] = image.pixels[static_cast<std::size_t>(y) * width + width - 1] = 0;
  }
  return image;
}

}  // namespace flock_slam::testing
