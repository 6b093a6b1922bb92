#include "flock_slam/io/staged_folder.h"

#include <stdlib.h>
#include <sys/stat.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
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

}  // namespace

StagedFolder::StagedFolder(std::string final_path) : final_(std::move(final_path)) {
  while (final_.size() > 1 && final_.back() == '/') final_.pop_back();
  if (final_.empty()) throw std::runtime_error("an empty output folder name");
  const fs::path target(final_);
  std::error_code error;
  if (fs::exists(target, error) && !fs::is_directory(target, error)) {
    throw std::runtime_error("output folder '" + final_ + "' exists and is not a folder");
  }
  if (target.has_parent_path()) {
    fs::create_directories(target.parent_path(), error);
    if (error) {
      throw std::runtime_error("cannot create output folder '" + target.parent_path().string() + "': " +
                               error.message());
    }
  }
  staging_ = make_sibling(target, "partial");
  ::chmod(staging_.c_str(), 0755);  // mkdtemp makes 0700; a result folder is read by others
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
