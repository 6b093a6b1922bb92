// flock_bench_corridor: recall and false-positive rate of the corridor
// detector (method.md §3, §4.4) on simulated 1040-beam scans labelled from
// the office world's geometry: poses in its corridors heading along them
// (±15°) are corridor scans, poses in its rooms with any heading are not.
#include <cmath>
#include <cstdio>
#include <iostream>
#include <string>
#include <vector>

#include "flock_slam/common/random.h"
#include "flock_slam/filter/correlation_filter.h"
#include "flock_slam/io/cli.h"
#include "flock_slam/sim/simulator.h"
#include "flock_slam/sim/world.h"

namespace {

struct Region {
  double x0, y0, x1, y1;
  double heading_rad;  // corridor direction (either way along it); NAN for rooms
};

}  // namespace

int main(int argc, char** argv) {
  using namespace flock_slam;
  try {
    const io::CommandLine cli(argc, argv, {"world", "samples", "accuracy", "threshold", "max-width", "min-length", "max-beams"});
    const sim::World world = sim::World::load(cli.get("world", "bags/worlds/office.yaml"));
    const int samples = static_cast<int>(cli.get_int("samples", 400));
    const double accuracy = cli.get_double("accuracy", 0.03);
    const double threshold = cli.get_double("threshold", 0.5);
    filter::CorridorConfig config;
    config.range_accuracy_m = accuracy;
    config.threshold = threshold;
    config.max_width_m = cli.get_double("max-width", 2.5);
    config.min_length_m = cli.get_double("min-length", config.min_length_m);
    // The filter's reading of a scan (correlation_filter.max_beams): 0 signs every beam.
    const int max_beams = static_cast<int>(cli.get_int("max-beams", filter::FilterConfig().max_beams));
    // The office world of scripts/make_worlds.py: ring corridor and cross corridor, and rooms.
    const std::vector<Region> corridors = {{6.5, 4.5, 23.5, 5.5, 0.0},        {6.5, 14.5, 23.5, 15.5, 0.0},
                                           {4.5, 6.5, 5.5, 13.5, M_PI / 2},  {24.5, 6.5, 25.5, 13.5, M_PI / 2},
                                           {14.5, 6.5, 15.5, 13.5, M_PI / 2}};
    const std::vector<Region> rooms = {{0.5, 0.5, 3.5, 3.5, NAN},   {10.5, 0.5, 14.5, 3.5, NAN},
                                       {20.5, 0.5, 29.5, 3.5, NAN}, {6.5, 6.5, 13.5, 13.5, NAN},
                                       {16.5, 6.5, 23.5, 13.5, NAN}, {0.5, 16.5, 9.5, 19.5, NAN}};
    sim::LidarConfig lidar;
    common::Random random(1);
    auto sample = [&](const std::vector<Region>& regions, int flagged[3], int* total) {
      for (int i = 0; i < samples; ++i) {
        const Region& r = regions[static_cast<std::size_t>(random.uniform() * regions.size())];
        const double x = r.x0 + random.uniform() * (r.x1 - r.x0), y = r.y0 + random.uniform() * (r.y1 - r.y0);
        if (world.is_wall({x, y})) continue;
        double heading = std::isnan(r.heading_rad) ? random.uniform() * 2 * M_PI
                                                   : r.heading_rad + (random.uniform() < 0.5 ? 0.0 : M_PI) +
                                                         (random.uniform() - 0.5) * (30.0 * M_PI / 180);
        const geometry::Pose2 pose(x, y, heading);
        const std::vector<float> ranges = sim::simulate_scan(world, lidar, pose * lidar.mount, &random);
        const geometry::LaserScan scan = geometry::make_scan(0, "laser", lidar.angle_min_rad(), lidar.angle_increment_rad(),
                                                             lidar.range_min_m, lidar.range_max_m, ranges, lidar.mount);
        ++*total;
        const filter::CorridorVerdict v = filter::check_corridor(scan, config, nullptr, max_beams);
        if (std::abs(v.score) > threshold) ++flagged[0];
        if (v.width_m < config.max_width_m && v.along_m >= config.min_length_m) ++flagged[1];
        if (v.corridor) ++flagged[2];
      }
    };
    int corridor_hits[3] = {0, 0, 0}, room_hits[3] = {0, 0, 0}, corridor_total = 0, room_total = 0;
    sample(corridors, corridor_hits, &corridor_total);
    sample(rooms, room_hits, &room_total);
    const char* names[3] = {"score (4.4)", "width", "either (the filter's)"};
    for (int k = 0; k < 3; ++k) {
      std::printf("%-22s corridor scans: %d of %d flagged (recall %.1f %%); room scans: %d of %d flagged (false positives %.1f %%)\n",
                  names[k], corridor_hits[k], corridor_total, 100.0 * corridor_hits[k] / corridor_total, room_hits[k],
                  room_total, 100.0 * room_hits[k] / room_total);
    }
    return 0;
  } catch (const std::exception& error) {
    std::cerr << "flock bench_corridor: error: " << error.what() << "\n";
    return 1;
  }
}
