// An output folder that always describes one run: a tool writes into a
// hidden sibling (DIR/../.NAME.partial-XXXXXX) and commit() puts it in
// DIR's place only when the run succeeded. Until then DIR, and whatever an
// earlier run left there, is untouched; a run that fails (or throws) leaves
// nothing half-written behind. Used by every tool that writes a folder.
// DIR is replaced only when it is empty or an earlier result (it holds
// kMarker, which every staged folder gets): a folder holding anything else
// is refused before the run starts.
#pragma once

#include <string>

namespace flock_slam::io {

class StagedFolder {
 public:
  static constexpr const char* kMarker = ".flock_slam_result";

  // Creates the sibling (and DIR's parents); throws std::runtime_error
  // naming the folder when it cannot, when DIR exists and is not a folder,
  // or when DIR is neither empty nor an earlier result.
  explicit StagedFolder(std::string final_path);
  // Without commit(): the sibling and everything in it are removed.
  ~StagedFolder();
  StagedFolder(const StagedFolder&) = delete;
  StagedFolder& operator=(const StagedFolder&) = delete;

  // Where to write now.
  const std::string& path() const { return staging_; }
  const std::string& final_path() const { return final_; }
  // Replaces DIR by the sibling: the earlier DIR is renamed aside first and
  // removed only once the new one is in place. Throws on failure (DIR is then
  // as it was), and when DIR was filled with something else during the run.
  void commit();

 private:
  std::string final_;
  std::string staging_;
  bool committed_ = false;
};

}  // namespace flock_slam::io
