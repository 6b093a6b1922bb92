#include "flock_slam/flock/place_recognition.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>

#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>

#include "flock_slam/flock/relative_pose.h"
#include "wall_image.h"

namespace flock_slam::flock {

void validate(const PlaceConfig& c) {
  const auto require = [](bool ok, const char* what) {
    if (!ok) throw std::invalid_argument(std::string("place recognition: ") + what);
  };
  require(c.spacing_m > 0.0, "spacing_m must be > 0");
  require(c.radius_m >= 1.0 && c.radius_m <= 50.0, "radius_m must be in [1, 50]");
  require(c.orb_features >= 10, "orb_features must be >= 10");
  require(c.min_keypoints >= 2 && c.min_keypoints <= c.orb_features, "min_keypoints must be in [2, orb_features]");
  require(c.occupied > 0.5 && c.occupied < 1.0, "occupied must be in (0.5, 1)");
  require(c.max_hamming > 0 && c.max_hamming <= 256, "max_hamming must be in (0, 256]");
  require(c.ratio > 0.0 && c.ratio <= 1.0, "ratio must be in (0, 1]");
  require(c.max_matches >= 2, "max_matches must be >= 2");
  require(c.inlier_tolerance_m > 0.0, "inlier_tolerance_m must be > 0");
  require(c.min_inliers >= 3 && c.min_inliers <= c.max_matches, "min_inliers must be in [3, max_matches]");
  require(c.agree_m > 0.0 && c.agree_rad > 0.0, "agree_m and agree_rad must be > 0");
  require(c.max_verifications_per_min > 0.0, "max_verifications_per_min must be > 0");
  require(c.max_comparisons_per_min == 0.0 || c.max_comparisons_per_min >= 1.0,
          "max_comparisons_per_min must be 0 (unbounded) or >= 1 (whole comparisons a minute)");
  require(c.confirm_m > 0.0 && c.confirm_rad > 0.0, "confirm_m and confirm_rad must be > 0");
  require(c.confirm_separation_m >= 0.0, "confirm_separation_m must be >= 0");
  require(c.max_flagged_share >= 0.0 && c.max_flagged_share <= 1.0, "max_flagged_share must be in [0, 1]");
}

PlaceDescriptor describe_place(const TbmGrid& map, const geometry::Pose2& pose, const PlaceConfig& config) {
  PlaceDescriptor out;
  out.pose = pose;
  const double cell = map.cell_size_m();
  const map::CellIndex c = map.index({pose.x(), pose.y()});
  const int r = static_cast<int>(std::ceil(config.radius_m / cell));
  const map::CellBounds b{c.x - r, c.y - r, c.x + r, c.y + r};
  const cv::Mat image = draw_walls(map, b, config.occupied);
  cv::Ptr<cv::ORB> orb = cv::ORB::create(config.orb_features);
  std::vector<cv::KeyPoint> keys;
  cv::Mat desc;
  orb->detectAndCompute(image, cv::noArray(), keys, desc);
  if (static_cast<int>(keys.size()) < config.min_keypoints || desc.empty()) return out;
  for (std::size_t i = 0; i < keys.size(); ++i) {
    out.keypoints.push_back({(b.min_x + keys[i].pt.x + 0.5) * cell, (b.max_y - keys[i].pt.y + 0.5) * cell});
    std::array<std::uint8_t, 32> d;
    std::memcpy(d.data(), desc.ptr<std::uint8_t>(static_cast<int>(i)), d.size());
    out.descriptors.push_back(d);
  }
  // As they travel (1 cm), so that a peer compares what was described.
  out.keypoints = keypoints_from_offsets(pose, keypoint_offsets_cm(out));
  return out;
}

std::vector<std::int16_t> keypoint_offsets_cm(const PlaceDescriptor& place) {
  std::vector<std::int16_t> out;
  out.reserve(2 * place.keypoints.size());
  for (const geometry::Point2& p : place.keypoints) {
    for (const double d : {p.x - place.pose.x(), p.y - place.pose.y()}) {
      const double cm = std::round(d * 100.0);
      if (!(std::abs(cm) <= 32767.0)) throw std::invalid_argument("place keypoint more than 327 m from its pose");
      out.push_back(static_cast<std::int16_t>(cm));
    }
  }
  return out;
}

std::vector<geometry::Point2> keypoints_from_offsets(const geometry::Pose2& pose, const std::vector<std::int16_t>& cm) {
  if (cm.size() % 2 != 0) throw std::invalid_argument("place keypoints: an odd count of offsets");
  std::vector<geometry::Point2> out;
  out.reserve(cm.size() / 2);
  for (std::size_t i = 0; i < cm.size(); i += 2) {
    out.push_back({pose.x() + cm[i] / 100.0, pose.y() + cm[i + 1] / 100.0});
  }
  return out;
}

namespace {

int hamming(const std::array<std::uint8_t, 32>& a, const std::array<std::uint8_t, 32>& b) {
  int n = 0;
  for (std::size_t k = 0; k < a.size(); k += 8) {
    std::uint64_t x, y;
    std::memcpy(&x, a.data() + k, 8);
    std::memcpy(&y, b.data() + k, 8);
    n += __builtin_popcountll(x ^ y);
  }
  return n;
}

struct Pair {
  geometry::Point2 p;  // the peer's keypoint (its map)
  geometry::Point2 q;  // this agent's (its map)
  int distance;
};

// Matches agreeing with q = R p + t within the tolerance.
int count_inliers(const std::vector<Pair>& pairs, double c, double s, double tx, double ty, double tol_sq,
                  std::vector<char>* mask) {
  int n = 0;
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    const Pair& m = pairs[k];
    const double ex = c * m.p.x - s * m.p.y + tx - m.q.x, ey = s * m.p.x + c * m.p.y + ty - m.q.y;
    const bool in = ex * ex + ey * ey <= tol_sq;
    if (mask) (*mask)[k] = in;
    n += in;
  }
  return n;
}

}  // namespace

PlaceMatch match_places(const PlaceDescriptor& own, const PlaceDescriptor& peer, const PlaceConfig& config) {
  PlaceMatch out;
  const std::size_t na = own.descriptors.size(), nb = peer.descriptors.size();
  if (na < 2 || nb < 2) return out;
  // Mutual best with a distinct best (ratio against the second best of the peer's keypoint).
  std::vector<int> best_b(nb, -1), best_a(na, -1);
  std::vector<int> dist_b(nb, 1 << 20), second_b(nb, 1 << 20), dist_a(na, 1 << 20);
  for (std::size_t j = 0; j < nb; ++j) {
    for (std::size_t i = 0; i < na; ++i) {
      const int h = hamming(peer.descriptors[j], own.descriptors[i]);
      if (h < dist_b[j]) {
        second_b[j] = dist_b[j];
        dist_b[j] = h, best_b[j] = static_cast<int>(i);
      } else if (h < second_b[j]) {
        second_b[j] = h;
      }
      if (h < dist_a[i]) dist_a[i] = h, best_a[i] = static_cast<int>(j);
    }
  }
  std::vector<Pair> pairs;
  for (std::size_t j = 0; j < nb; ++j) {
    const int i = best_b[j];
    if (i < 0 || best_a[static_cast<std::size_t>(i)] != static_cast<int>(j)) continue;
    if (dist_b[j] > config.max_hamming || dist_b[j] > config.ratio * second_b[j]) continue;
    pairs.push_back({peer.keypoints[j], own.keypoints[static_cast<std::size_t>(i)], dist_b[j]});
  }
  out.matches = static_cast<int>(pairs.size());
  if (pairs.size() < 2) return out;
  std::stable_sort(pairs.begin(), pairs.end(), [](const Pair& x, const Pair& y) { return x.distance < y.distance; });
  if (static_cast<int>(pairs.size()) > config.max_matches) pairs.resize(static_cast<std::size_t>(config.max_matches));
  // Every pair of matches 1 m or more apart whose lengths agree proposes a transform.
  const double tol = config.inlier_tolerance_m, tol_sq = tol * tol;
  int best = 0;
  double bc = 1.0, bs = 0.0, btx = 0.0, bty = 0.0;
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    for (std::size_t j = i + 1; j < pairs.size(); ++j) {
      const double px = pairs[j].p.x - pairs[i].p.x, py = pairs[j].p.y - pairs[i].p.y;
      const double qx = pairs[j].q.x - pairs[i].q.x, qy = pairs[j].q.y - pairs[i].q.y;
      const double lp = std::hypot(px, py), lq = std::hypot(qx, qy);
      if (lp < 1.0 || std::abs(lp - lq) > 2.0 * tol) continue;
      const double angle = std::atan2(qy, qx) - std::atan2(py, px);
      const double c = std::cos(angle), s = std::sin(angle);
      const double mpx = 0.5 * (pairs[i].p.x + pairs[j].p.x), mpy = 0.5 * (pairs[i].p.y + pairs[j].p.y);
      const double mqx = 0.5 * (pairs[i].q.x + pairs[j].q.x), mqy = 0.5 * (pairs[i].q.y + pairs[j].q.y);
      const double tx = mqx - (c * mpx - s * mpy), ty = mqy - (s * mpx + c * mpy);
      const int n = count_inliers(pairs, c, s, tx, ty, tol_sq, nullptr);
      if (n > best) best = n, bc = c, bs = s, btx = tx, bty = ty;
    }
  }
  if (best < 2) return out;
  // Least squares (2D Procrustes) on the inliers, twice.
  std::vector<char> mask(pairs.size(), 0);
  int inliers = count_inliers(pairs, bc, bs, btx, bty, tol_sq, &mask);
  for (int round = 0; round < 2; ++round) {
    double cpx = 0, cpy = 0, cqx = 0, cqy = 0;
    int n = 0;
    for (std::size_t k = 0; k < pairs.size(); ++k) {
      if (!mask[k]) continue;
      cpx += pairs[k].p.x, cpy += pairs[k].p.y, cqx += pairs[k].q.x, cqy += pairs[k].q.y, ++n;
    }
    cpx /= n, cpy /= n, cqx /= n, cqy /= n;
    double sxx = 0, sxy = 0;
    for (std::size_t k = 0; k < pairs.size(); ++k) {
      if (!mask[k]) continue;
      const double ax = pairs[k].p.x - cpx, ay = pairs[k].p.y - cpy, bx = pairs[k].q.x - cqx, by = pairs[k].q.y - cqy;
      sxx += ax * bx + ay * by;
      sxy += ax * by - ay * bx;
    }
    const double angle = std::atan2(sxy, sxx), c = std::cos(angle), s = std::sin(angle);
    const double tx = cqx - (c * cpx - s * cpy), ty = cqy - (s * cpx + c * cpy);
    std::vector<char> refit(pairs.size(), 0);
    const int m = count_inliers(pairs, c, s, tx, ty, tol_sq, &refit);
    if (m < inliers) break;
    inliers = m, mask = std::move(refit), bc = c, bs = s, btx = tx, bty = ty;
  }
  double sq = 0.0;
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    if (!mask[k]) continue;
    const Pair& m = pairs[k];
    const double ex = bc * m.p.x - bs * m.p.y + btx - m.q.x, ey = bs * m.p.x + bc * m.p.y + bty - m.q.y;
    sq += ex * ex + ey * ey;
  }
  out.inliers = inliers;
  out.rms_m = std::sqrt(sq / inliers);
  out.peer_map_in_this_map = geometry::Pose2(btx, bty, std::atan2(bs, bc));
  return out;
}

int confirmed_by(const std::vector<VerifiedPlace>& earlier, const VerifiedPlace& now, const PlaceConfig& config) {
  const auto close = [&](const geometry::Pose2& a, const geometry::Pose2& b, const geometry::Pose2& at) {
    return relations_within(a, b, at, config.confirm_m, config.confirm_rad);
  };
  for (std::size_t i = 0; i < earlier.size(); ++i) {
    const VerifiedPlace& e = earlier[i];
    if (e.own_place == now.own_place) continue;
    if (e.peer_place_pose.between(now.peer_place_pose).translation_norm() < config.confirm_separation_m) continue;
    if (close(e.relation, now.relation, e.peer_place_pose) && close(e.relation, now.relation, now.peer_place_pose)) {
      return static_cast<int>(i);
    }
  }
  return -1;
}

}  // namespace flock_slam::flock
