#include "flock_slam/io/staged_folder.h"

#include <stdlib.h>
#include <sys/stat.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <vector>

namespace flock_slam::io {
namespace fs = std::filesystem;

namespace {

// A fresh folder beside `target` named .NAME.TAG-XXXXXX.
std::string make_sibling(const fs::path& target, const char* tag) {
  const fs::path parent = target.has_parent_path() ? target.parent_path() : fs::path(".");
  std::string pattern = (parent / ("." + target.filename().string() + "." + tag + "-XXXXXX")).string();
  std::vector<char> name(pattern.begin(), pattern.end());
  name.push_back('\0');
  if (::mkdtemp(name.data()) == nullptr) {
    throw std::runtime_error("cannot create a folder beside '" + target.string() + "' (in '" + parent.string() +
                             "'): " + std::strerror(errno));
  }
  return name.data();
}

// Whether `dir` may be replaced by a run's result: it is empty, or an
// earlier result (the marker every staged folder gets). Anything else may be
// someone's work: `--out ~` must not delete a home folder. (A result of a
// version before the marker is refused too: the message says what to do.)
void check_replaceable(const fs::path& dir, const std::string& name) {
  std::error_code error;
  if (!fs::exists(dir, error)) return;
  if (!fs::is_directory(dir, error)) throw std::runtime_error("output folder '" + name + "' exists and is not a folder");
  if (fs::is_empty(dir, error) || fs::exists(dir / StagedFolder::kMarker, error)) return;
  throw std::runtime_error("output folder '" + name + "' exists, is not empty and is not a result of this tool (no " +
                           StagedFolder::kMarker + " in it): not replacing it; give a new or an empty folder, "
                           "or remove it first");
}

}  // namespace

StagedFolder::StagedFolder(std::string final_path) : final_(std::move(final_path)) {
  while (final_.size() > 1 && final_.back() == '/') final_.pop_back();
  if (final_.empty()) throw std::runtime_error("an empty output folder name");
  const fs::path target(final_);
  std::error_code error;
  check_replaceable(target, final_);
  if (target.has_parent_path()) {
    fs::create_directories(target.parent_path(), error);
    if (error) {
      throw std::runtime_error("cannot create output folder '" + target.parent_path().string() + "': " +
                               error.message());
    }
  }
  staging_ = make_sibling(target, "partial");
  ::chmod(staging_.c_str(), 0755);  // mkdtemp makes 0700; a result folder is read by others
  std::ofstream marker(fs::path(staging_) / kMarker);
  marker << "a result of a flock_slam tool: the next run given this folder replaces it\n";
  if (!marker) {
    std::error_code ignored;
    fs::remove_all(staging_, ignored);  // the destructor does not run for a constructor that throws
    throw std::runtime_error("cannot write in '" + staging_ + "'");
  }
}

StagedFolder::~StagedFolder() {
  if (committed_) return;
  std::error_code error;
  fs::remove_all(staging_, error);
}

void StagedFolder::commit() {
  const fs::path target(final_);
  std::error_code error;
  std::string aside;
  check_replaceable(target, final_);  // again: the folder may have changed during the run
  if (fs::exists(target, error)) {
    // rename() cannot replace a non-empty folder: move the old one aside.
    aside = make_sibling(target, "old");
    fs::remove(aside, error);
    fs::rename(target, aside, error);
    if (error) throw std::runtime_error("cannot replace '" + final_ + "': " + error.message());
  }
  fs::rename(staging_, target, error);
  if (error) {
    std::error_code ignored;
    if (!aside.empty()) fs::rename(aside, target, ignored);
    throw std::runtime_error("cannot move the result into '" + final_ + "': " + error.message());
  }
  committed_ = true;
  if (!aside.empty()) fs::remove_all(aside, error);
}

}  // namespace flock_slam::io
