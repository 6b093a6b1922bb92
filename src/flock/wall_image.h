// The walls of a TBM grid as an image for ORB (conflict detection and place
// descriptors): black on white, row 0 = the top (max y), slightly blurred so
// that corners are corners at ORB's scales. Internal to src/flock.
#pragma once

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "flock_slam/flock/map_merge.h"

namespace flock_slam::flock {

inline cv::Mat draw_walls(const TbmGrid& map, const map::CellBounds& b, double occupied) {
  cv::Mat image(b.height(), b.width(), CV_8UC1, cv::Scalar(255));
  for (int y = b.min_y; y <= b.max_y; ++y) {
    unsigned char* row = image.ptr<unsigned char>(b.max_y - y);
    for (int x = b.min_x; x <= b.max_x; ++x) {
      const map::TbmCell& cell = map.at(x, y);
      if (cell.known() && cell.probability() > occupied) row[x - b.min_x] = 0;
    }
  }
  cv::GaussianBlur(image, image, cv::Size(3, 3), 0.0);
  return image;
}

}  // namespace flock_slam::flock
