#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "../test_util.h"
#include <filesystem>

#include "flock_slam/io/cli.h"
#include "flock_slam/io/config_reader.h"
#include "flock_slam/io/map_image.h"
#include "flock_slam/io/staged_folder.h"
#include "flock_slam/io/tum.h"
#include "flock_slam/slam/config.h"

namespace flock_slam::io {
namespace {

using flock_slam::testing::read_file;
using flock_slam::testing::temp_dir;
using flock_slam::testing::write_file;

TEST(Tum, RoundTripKeepsStampsExactly) {
  const std::string path = temp_dir() + "/t.tum";
  Trajectory trajectory;
  trajectory.push_back({976052857337530017LL, geometry::Pose2(1.5, -2.25, 3.0)});
  trajectory.push_back({976052857537530017LL, geometry::Pose2(-0.125, 8.0, -1.0)});
  trajectory.push_back({100000000001LL, geometry::Pose2(0.0, 0.0, -M_PI)});
  write_tum(path, trajectory);
  const Trajectory back = read_tum(path);
  ASSERT_EQ(back.size(), trajectory.size());
  for (std::size_t i = 0; i < back.size(); ++i) {
    EXPECT_EQ(back[i].stamp_ns, trajectory[i].stamp_ns);
    EXPECT_NEAR(back[i].pose.x(), trajectory[i].pose.x(), 1e-9);
    EXPECT_NEAR(back[i].pose.y(), trajectory[i].pose.y(), 1e-9);
    EXPECT_NEAR(std::sin(back[i].pose.theta() - trajectory[i].pose.theta()), 0.0, 1e-9);
  }
  EXPECT_NE(read_file(path).find("976052857.337530017 1.500000000"), std::string::npos);
}

TEST(Tum, MalformedLinesNameFileAndLine) {
  const std::string dir = temp_dir();
  const char* bad_files[] = {
      "1.0 0 0 0 0 0 0\n",                // 7 fields
      "1.0 0 0 0 0 0 0 1 9\n",            // 9 fields
      "1.0 a 0 0 0 0 0 1\n",              // not a number
      "x.y 0 0 0 0 0 0 1\n",              // bad stamp
      "1.0 0 0 0 0 0 0.5 0.5\n",          // not a unit quaternion
      "# ok\n1.0 0 0 0 0 0 0 1\n2.0 nan 0 0 0 0 0 1\n",
  };
  int i = 0;
  for (const char* text : bad_files) {
    const std::string path = dir + "/bad" + std::to_string(i++) + ".tum";
    write_file(path, text);
    try {
      read_tum(path);
      ADD_FAILURE() << "accepted: " << text;
    } catch (const std::runtime_error& error) {
      EXPECT_NE(std::string(error.what()).find(path + ":"), std::string::npos) << error.what();
    }
  }
  EXPECT_THROW(read_tum(dir + "/missing.tum"), std::runtime_error);
}

TEST(Tum, CommentsAndBlankLinesAreSkipped) {
  const std::string path = temp_dir() + "/c.tum";
  write_file(path, "# header\n\n  \n1.0 1 2 0 0 0 0 1\n");
  const Trajectory t = read_tum(path);
  ASSERT_EQ(t.size(), 1u);
  EXPECT_EQ(t[0].stamp_ns, 1000000000LL);
  EXPECT_DOUBLE_EQ(t[0].pose.y(), 2.0);
}

TEST(MapImage, WriteLoadRoundTripAndTrinaryRule) {
  const std::string dir = temp_dir();
  MapImage map;
  map.width = 4;
  map.height = 2;
  map.resolution_m = 0.1;
  map.origin_x_m = -1.0;
  map.origin_y_m = 2.0;
  map.pixels = {0, 254, 205, 100, 255, 10, 160, 0};
  write_map_image(dir + "/m.yaml", dir + "/m.pgm", map);
  const MapImage back = load_map_image(dir + "/m.yaml");
  EXPECT_EQ(back.width, 4);
  EXPECT_EQ(back.height, 2);
  EXPECT_DOUBLE_EQ(back.resolution_m, 0.1);
  EXPECT_DOUBLE_EQ(back.origin_x_m, -1.0);
  EXPECT_DOUBLE_EQ(back.origin_y_m, 2.0);
  EXPECT_EQ(back.pixels, map.pixels);
  EXPECT_EQ(back.state(0, 0), CellState::kOccupied);
  EXPECT_EQ(back.state(1, 0), CellState::kFree);
  EXPECT_EQ(back.state(2, 0), CellState::kUnknown);
  EXPECT_NE(read_file(dir + "/m.yaml").find("image: m.pgm"), std::string::npos);
}

TEST(MapImage, ReadsAsciiPgm) {
  const std::string dir = temp_dir();
  write_file(dir + "/a.pgm", "P2\n# comment\n2 1\n15\n0 15\n");
  write_file(dir + "/a.yaml", "image: a.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n");
  const MapImage map = load_map_image(dir + "/a.yaml");
  EXPECT_EQ(map.pixels, (std::vector<std::uint8_t>{0, 255}));
}

TEST(MapImage, BadFilesAreRejectedClearly) {
  const std::string dir = temp_dir();
  EXPECT_THROW(load_map_image(dir + "/nope.yaml"), std::runtime_error);
  write_file(dir + "/noimage.yaml", "resolution: 0.05\norigin: [0, 0, 0]\n");
  EXPECT_THROW(load_map_image(dir + "/noimage.yaml"), std::runtime_error);
  write_file(dir + "/badres.yaml", "image: x.pgm\nresolution: -1\norigin: [0, 0, 0]\n");
  EXPECT_THROW(load_map_image(dir + "/badres.yaml"), std::runtime_error);
  write_file(dir + "/missingpgm.yaml", "image: x.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n");
  EXPECT_THROW(load_map_image(dir + "/missingpgm.yaml"), std::runtime_error);
  write_file(dir + "/t.pgm", "P5\n10 10\n255\nabc");
  write_file(dir + "/trunc.yaml", "image: t.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n");
  try {
    load_map_image(dir + "/trunc.yaml");
    ADD_FAILURE() << "truncated image accepted";
  } catch (const std::runtime_error& error) {
    EXPECT_NE(std::string(error.what()).find("truncated"), std::string::npos);
  }
  write_file(dir + "/p.png", "\x89PNG....");
  write_file(dir + "/png.yaml", "image: p.png\nresolution: 0.05\norigin: [0, 0, 0]\n");
  EXPECT_THROW(load_map_image(dir + "/png.yaml"), std::runtime_error);
}

TEST(CommandLine, ParsesAndRejects) {
  const char* argv[] = {"tool", "--bag", "x.bag", "--seed=4", "--fast"};
  const CommandLine cli(5, const_cast<char**>(argv), {"bag", "seed"}, {"fast"});
  EXPECT_EQ(cli.required("bag"), "x.bag");
  EXPECT_EQ(cli.get_int("seed", 0), 4);
  EXPECT_TRUE(cli.flag("fast"));
  EXPECT_THROW(cli.required("out"), UsageError);
  const char* unknown[] = {"tool", "--bagg", "x"};
  EXPECT_THROW(CommandLine(3, const_cast<char**>(unknown), {"bag"}), UsageError);
  const char* missing[] = {"tool", "--bag"};
  EXPECT_THROW(CommandLine(2, const_cast<char**>(missing), {"bag"}), UsageError);
  const char* notnum[] = {"tool", "--seed", "4x"};
  const CommandLine bad(3, const_cast<char**>(notnum), {"seed"});
  EXPECT_THROW(bad.get_int("seed", 0), UsageError);
}

// The message a call throws ("" when it does not).
template <typename F>
std::string error_of(F&& call) {
  try {
    call();
  } catch (const std::exception& error) {
    return error.what();
  }
  return "";
}

TEST(CommandLine, RangeCheckedValuesNameOptionValueAndRange) {
  const char* argv[] = {"tool", "--max-scans", "-5", "--seed", "3", "--rate", "0"};
  const CommandLine cli(7, const_cast<char**>(argv), {"max-scans", "seed", "rate"});
  EXPECT_EQ(cli.get_int("seed", 1, 0, 100), 3);
  EXPECT_EQ(cli.get_int("absent", 7, 0, 100), 7);  // a default is not checked
  const std::string scans = error_of([&] { cli.get_int("max-scans", -1, 1, std::numeric_limits<long long>::max()); });
  EXPECT_NE(scans.find("--max-scans"), std::string::npos) << scans;
  EXPECT_NE(scans.find("at least 1"), std::string::npos) << scans;
  EXPECT_NE(scans.find("'-5'"), std::string::npos) << scans;
  EXPECT_THROW(cli.get_double("rate", 1.0, 0.01, 100.0), UsageError);
  EXPECT_NE(error_of([&] { cli.get_double("rate", 1.0, 0.01, 100.0); }).find("between 0.01 and 100"), std::string::npos);
}

TEST(ConfigReader, ErrorsNameTheFileKeyValueAndTypeExpected) {
  const std::string dir = temp_dir();
  const std::string path = dir + "/slam.yaml";
  write_file(path, "seed: -3\n");
  std::string error = error_of([&] { slam::load_slam_config(path); });
  EXPECT_NE(error.find(path), std::string::npos) << error;
  EXPECT_NE(error.find("slam.seed"), std::string::npos) << error;
  EXPECT_NE(error.find("'-3'"), std::string::npos) << error;
  EXPECT_NE(error.find("a whole number >= 0"), std::string::npos) << error;
  write_file(path, "matcher:\n  budget_evaluations: 0\n");
  error = error_of([&] { slam::load_slam_config(path); });
  EXPECT_NE(error.find("budget_evaluations"), std::string::npos) << error;
  EXPECT_NE(error.find("is 0, must be >= 1"), std::string::npos) << error;
  write_file(path, "cell_size_m: [1, 2]\n");
  error = error_of([&] { slam::load_slam_config(path); });
  EXPECT_NE(error.find("is a list, expected a number"), std::string::npos) << error;
  error = error_of([&] { slam::load_slam_config(dir); });
  EXPECT_NE(error.find("is a folder, not a"), std::string::npos) << error;
}

TEST(StagedFolder, ReplacesTheFolderOnlyOnCommit) {
  namespace fs = std::filesystem;
  const std::string parent = temp_dir() + "/staged";
  const std::string out = parent + "/run";
  const auto siblings = [&] {
    int n = 0;
    for (const auto& entry : fs::directory_iterator(parent)) n += entry.path().filename() != "run";
    return n;
  };
  {
    StagedFolder staged(out);  // the parent is made
    write_file(staged.path() + "/a.txt", "first");
    EXPECT_FALSE(fs::exists(out));
    staged.commit();
  }
  EXPECT_EQ(read_file(out + "/a.txt"), "first");
  EXPECT_EQ(siblings(), 0);
  {
    // A run that fails: the earlier result stays as it was, nothing else is left.
    StagedFolder staged(out);
    write_file(staged.path() + "/b.txt", "half-written");
  }
  EXPECT_EQ(read_file(out + "/a.txt"), "first");
  EXPECT_FALSE(fs::exists(out + "/b.txt"));
  EXPECT_EQ(siblings(), 0);
  {
    StagedFolder staged(out + "/");
    write_file(staged.path() + "/b.txt", "second");
    staged.commit();
  }
  EXPECT_FALSE(fs::exists(out + "/a.txt"));  // one run's files, not a mix
  EXPECT_EQ(read_file(out + "/b.txt"), "second");
  EXPECT_EQ(siblings(), 0);
  write_file(parent + "/file", "x");
  EXPECT_THROW(StagedFolder(parent + "/file"), std::runtime_error);
}

TEST(StagedFolder, RefusesAFolderThatIsNotAnEarlierResult) {
  namespace fs = std::filesystem;
  const std::string parent = temp_dir() + "/staged_refuse";
  // Someone's folder (`--out ~`): refused before the run, left as it was.
  const std::string work = parent + "/work";
  fs::create_directories(work + "/src");
  write_file(work + "/notes.txt", "mine");
  const std::string error = error_of([&] { StagedFolder staged(work); });
  EXPECT_NE(error.find("'" + work + "'"), std::string::npos) << error;
  EXPECT_NE(error.find("not replacing it"), std::string::npos) << error;
  EXPECT_EQ(read_file(work + "/notes.txt"), "mine");
  EXPECT_TRUE(fs::is_directory(work + "/src"));
  int entries = 0;
  for (const auto& entry : fs::directory_iterator(parent)) entries += entry.path().filename() != "work";
  EXPECT_EQ(entries, 0);  // no staging folder left behind
  // Filled with someone's files while the run went on: the commit refuses too.
  const std::string late = parent + "/late";
  {
    StagedFolder staged(late);
    write_file(staged.path() + "/summary.json", "{}");
    fs::create_directories(late);
    write_file(late + "/notes.txt", "mine");
    EXPECT_THROW(staged.commit(), std::runtime_error);
  }
  EXPECT_EQ(read_file(late + "/notes.txt"), "mine");
  EXPECT_FALSE(fs::exists(late + "/summary.json"));
  // A result without the marker (a version before it, or anyone's
  // summary.json) is refused; an empty folder and a result are replaced.
  const std::string old = parent + "/old";
  fs::create_directories(old);
  write_file(old + "/summary.json", "{}");
  EXPECT_THROW(StagedFolder{old}, std::runtime_error);
  const std::string empty = parent + "/empty";
  fs::create_directories(empty);
  for (const char* content : {"first", "second"}) {
    StagedFolder staged(empty);
    write_file(staged.path() + "/trajectory.tum", content);
    staged.commit();
    EXPECT_EQ(read_file(empty + "/trajectory.tum"), content);
    EXPECT_TRUE(fs::exists(empty + "/" + StagedFolder::kMarker));
  }
}

}  // namespace
}  // namespace flock_slam::io
