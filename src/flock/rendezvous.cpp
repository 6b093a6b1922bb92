#include "flock_slam/flock/rendezvous.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "flock_slam/common/cpu_time.h"
#include "flock_slam/io/config_reader.h"

namespace flock_slam::flock {
namespace {

AlignVerdict from_match(MatchVerdict v) {
  switch (v) {
    case MatchVerdict::kAccepted: return AlignVerdict::kAccepted;
    case MatchVerdict::kTooFewPoints: return AlignVerdict::kTooFewPoints;
    case MatchVerdict::kWeak: return AlignVerdict::kWeak;
    case MatchVerdict::kAmbiguous: return AlignVerdict::kAmbiguous;
  }
  return AlignVerdict::kBadPeerData;
}

}  // namespace

const char* to_string(AlignVerdict verdict) {
  switch (verdict) {
    case AlignVerdict::kAccepted: return "accepted";
    case AlignVerdict::kBadPeerData: return "bad peer data";
    case AlignVerdict::kEmptyMap: return "empty map";
    case AlignVerdict::kTooFewPoints: return "too few points";
    case AlignVerdict::kWeak: return "weak";
    case AlignVerdict::kAmbiguous: return "ambiguous";
  }
  return "unknown";
}

void validate(const FlockConfig& config) {
  validate(config.relative_pose);
  validate(config.merge);
  validate(config.conflicts);
  validate(config.protocol);
  validate(config.places);
}

FlockConfig load_flock_config(const std::string& path) {
  const io::ConfigReader r(path);
  const YAML::Node root = r.load();
  FlockConfig c;
  if (root.IsNull()) return c;
  r.check_keys(root, "flock", {"relative_pose", "merge", "conflicts", "protocol", "places"});
  if (const YAML::Node n = root["relative_pose"]) {
    const std::string w = "relative_pose";
    r.check_keys(n, w,
                 {"window_translation_m", "window_rotation_rad", "coarsen", "levels", "search_point_spacing_m",
                  "search_max_range_m", "refine_window_m", "refine_window_rad", "refine_point_spacing_m", "polish_evaluations", "polish_sigma_rad", "polish_levels", "polish_max_turn_rad", "polish_seed", "min_score",
                  "max_ambiguity", "ambiguity_min_t", "ambiguity_block_m", "coarse_share", "max_candidates", "runner_up_min_distance_m", "runner_up_min_rotation_rad", "min_points",
                  "unknown_score", "map_query_radius_m", "map_query_rays", "map_query_occupied",
                  "map_query_visible_only", "recent_scans", "recent_spacing_m", "recent_turn_rad", "score_observed_only", "min_observed_share",
                  "hypothesis_tolerance_m", "hypothesis_tolerance_rad", "range_tolerance_m", "range_speed_mps",
                  "range_max_age_s"});
    RelativePoseConfig& p = c.relative_pose;
    p.window_translation_m = r.positive(n, "window_translation_m", w, p.window_translation_m);
    p.window_rotation_rad = r.in_range(n, "window_rotation_rad", w, p.window_rotation_rad, 0.0, M_PI);
    r.get(n, "coarsen", w, &p.coarsen);
    r.get(n, "levels", w, &p.levels);
    p.search_point_spacing_m = r.non_negative(n, "search_point_spacing_m", w, p.search_point_spacing_m);
    p.search_max_range_m = r.non_negative(n, "search_max_range_m", w, p.search_max_range_m);
    p.refine_window_m = r.non_negative(n, "refine_window_m", w, p.refine_window_m);
    p.refine_window_rad = r.non_negative(n, "refine_window_rad", w, p.refine_window_rad);
    p.refine_point_spacing_m = r.non_negative(n, "refine_point_spacing_m", w, p.refine_point_spacing_m);
    r.get(n, "polish_evaluations", w, &p.polish_evaluations);
    p.polish_sigma_rad = r.positive(n, "polish_sigma_rad", w, p.polish_sigma_rad);
    r.get(n, "polish_levels", w, &p.polish_levels);
    p.polish_max_turn_rad = r.non_negative(n, "polish_max_turn_rad", w, p.polish_max_turn_rad);
    r.get(n, "polish_seed", w, &p.polish_seed);
    p.min_score = r.in_range(n, "min_score", w, p.min_score, 0.0, 1.0);
    p.max_ambiguity = r.in_range(n, "max_ambiguity", w, p.max_ambiguity, 0.0, 1.0);
    p.ambiguity_min_t = r.in_range(n, "ambiguity_min_t", w, p.ambiguity_min_t, 0.0, 100.0);
    p.ambiguity_block_m = r.positive(n, "ambiguity_block_m", w, p.ambiguity_block_m);
    p.coarse_share = r.in_range(n, "coarse_share", w, p.coarse_share, 0.0, 1.0);
    r.get(n, "max_candidates", w, &p.max_candidates);
    p.runner_up_min_distance_m = r.positive(n, "runner_up_min_distance_m", w, p.runner_up_min_distance_m);
    p.runner_up_min_rotation_rad = r.positive(n, "runner_up_min_rotation_rad", w, p.runner_up_min_rotation_rad);
    r.get(n, "min_points", w, &p.min_points);
    p.unknown_score = r.in_range(n, "unknown_score", w, p.unknown_score, 0.0, 0.5);
    p.map_query_radius_m = r.non_negative(n, "map_query_radius_m", w, p.map_query_radius_m);
    r.get(n, "map_query_rays", w, &p.map_query_rays);
    p.map_query_occupied = r.in_range(n, "map_query_occupied", w, p.map_query_occupied, 0.5, 1.0);
    r.get(n, "map_query_visible_only", w, &p.map_query_visible_only);
    r.get(n, "recent_scans", w, &p.recent_scans);
    r.get(n, "score_observed_only", w, &p.score_observed_only);
    p.min_observed_share = r.in_range(n, "min_observed_share", w, p.min_observed_share, 0.0, 1.0);
    p.recent_spacing_m = r.non_negative(n, "recent_spacing_m", w, p.recent_spacing_m);
    p.recent_turn_rad = r.non_negative(n, "recent_turn_rad", w, p.recent_turn_rad);
    p.hypothesis_tolerance_m = r.non_negative(n, "hypothesis_tolerance_m", w, p.hypothesis_tolerance_m);
    p.hypothesis_tolerance_rad = r.non_negative(n, "hypothesis_tolerance_rad", w, p.hypothesis_tolerance_rad);
    p.range_tolerance_m = r.non_negative(n, "range_tolerance_m", w, p.range_tolerance_m);
    p.range_speed_mps = r.non_negative(n, "range_speed_mps", w, p.range_speed_mps);
    p.range_max_age_s = r.non_negative(n, "range_max_age_s", w, p.range_max_age_s);
  }
  if (const YAML::Node n = root["merge"]) {
    r.check_keys(n, "merge", {"rule", "conflict_weight", "layers", "track_composed", "refine_every_scans", "refine_window_m",
                              "refine_window_rad", "refine_min_score", "refine_min_samples", "refine_backlog_per_scan", "refine_sigma_m",
                              "refine_sigma_rad", "refine_line_samples", "refine_local_m", "refine_block_m"});
    c.merge.rule = r.choice(n, "rule", "merge", c.merge.rule, {"dempster", "half_sum", "cautious"});
    c.merge.conflict_weight = r.in_range(n, "conflict_weight", "merge", c.merge.conflict_weight, 0.0, 1.0);
    r.get(n, "layers", "merge", &c.merge.layers);
    r.get(n, "track_composed", "merge", &c.merge.track_composed);
    r.get(n, "refine_every_scans", "merge", &c.merge.refine_every_scans);
    r.get(n, "refine_window_m", "merge", &c.merge.refine_window_m);
    r.get(n, "refine_window_rad", "merge", &c.merge.refine_window_rad);
    r.get(n, "refine_min_score", "merge", &c.merge.refine_min_score);
    r.get(n, "refine_min_samples", "merge", &c.merge.refine_min_samples);
    r.get(n, "refine_backlog_per_scan", "merge", &c.merge.refine_backlog_per_scan);
    r.get(n, "refine_sigma_m", "merge", &c.merge.refine_sigma_m);
    r.get(n, "refine_sigma_rad", "merge", &c.merge.refine_sigma_rad);
    r.get(n, "refine_line_samples", "merge", &c.merge.refine_line_samples);
    r.get(n, "refine_local_m", "merge", &c.merge.refine_local_m);
    r.get(n, "refine_block_m", "merge", &c.merge.refine_block_m);
  }
  if (const YAML::Node n = root["conflicts"]) {
    const std::string w = "conflicts";
    r.check_keys(n, w,
                 {"enabled", "orb_features", "occupied", "consistent_tolerance_m", "min_offset_m", "max_offset_m",
                  "cluster_tolerance_m", "cluster_radius_m", "min_cluster_matches", "region_margin_m", "max_hamming",
                  "ratio", "grow_m", "block_m", "seed_min_walls", "seed_explained"});
    ConflictConfig& k = c.conflicts;
    r.get(n, "enabled", w, &c.detect_conflicts);
    r.get(n, "orb_features", w, &k.orb_features);
    k.occupied = r.in_range(n, "occupied", w, k.occupied, 0.5, 1.0);
    k.consistent_tolerance_m = r.positive(n, "consistent_tolerance_m", w, k.consistent_tolerance_m);
    k.min_offset_m = r.positive(n, "min_offset_m", w, k.min_offset_m);
    k.max_offset_m = r.positive(n, "max_offset_m", w, k.max_offset_m);
    k.cluster_tolerance_m = r.positive(n, "cluster_tolerance_m", w, k.cluster_tolerance_m);
    k.cluster_radius_m = r.positive(n, "cluster_radius_m", w, k.cluster_radius_m);
    r.get(n, "min_cluster_matches", w, &k.min_cluster_matches);
    k.region_margin_m = r.non_negative(n, "region_margin_m", w, k.region_margin_m);
    r.get(n, "max_hamming", w, &k.max_hamming);
    k.ratio = r.in_range(n, "ratio", w, k.ratio, 0.0, 1.0);
    k.grow_m = r.non_negative(n, "grow_m", w, k.grow_m);
    k.block_m = r.non_negative(n, "block_m", w, k.block_m);
    r.get(n, "seed_min_walls", w, &k.seed_min_walls);
    k.seed_explained = r.in_range(n, "seed_explained", w, k.seed_explained, 0.0, 1.0);
  }
  if (const YAML::Node n = root["protocol"]) {
    const std::string w = "protocol";
    r.check_keys(n, w,
                 {"exchange_timeout_s", "proximity_max_distance_m", "proximity_min_signal_dbm", "proximity_fresh_s",
                  "cooldown_s", "retry_period_s", "retry_window_s", "schedule_grace_s", "tick_period_s", "offer_wait_s", "hold_max_s"});
    ProtocolConfig& t = c.protocol;
    t.exchange_timeout_s = r.positive(n, "exchange_timeout_s", w, t.exchange_timeout_s);
    t.proximity_max_distance_m = r.non_negative(n, "proximity_max_distance_m", w, t.proximity_max_distance_m);
    r.get(n, "proximity_min_signal_dbm", w, &t.proximity_min_signal_dbm);
    t.proximity_fresh_s = r.positive(n, "proximity_fresh_s", w, t.proximity_fresh_s);
    t.cooldown_s = r.non_negative(n, "cooldown_s", w, t.cooldown_s);
    t.retry_period_s = r.positive(n, "retry_period_s", w, t.retry_period_s);
    t.retry_window_s = r.non_negative(n, "retry_window_s", w, t.retry_window_s);
    t.schedule_grace_s = r.non_negative(n, "schedule_grace_s", w, t.schedule_grace_s);
    t.tick_period_s = r.positive(n, "tick_period_s", w, t.tick_period_s);
    t.offer_wait_s = r.non_negative(n, "offer_wait_s", w, t.offer_wait_s);
    t.hold_max_s = r.non_negative(n, "hold_max_s", w, t.hold_max_s);
  }
  if (const YAML::Node n = root["places"]) {
    const std::string w = "places";
    r.check_keys(n, w,
                 {"enabled", "spacing_m", "radius_m", "orb_features", "min_keypoints", "occupied", "max_hamming", "ratio",
                  "max_matches", "inlier_tolerance_m", "min_inliers", "agree_m", "agree_rad",
                  "max_verifications_per_min", "max_comparisons_per_min", "confirm_m", "confirm_rad", "confirm_separation_m",
                  "max_flagged_share"});
    PlaceConfig& p = c.places;
    r.get(n, "enabled", w, &c.place_recognition);
    p.spacing_m = r.positive(n, "spacing_m", w, p.spacing_m);
    p.radius_m = r.positive(n, "radius_m", w, p.radius_m);
    r.get(n, "orb_features", w, &p.orb_features);
    r.get(n, "min_keypoints", w, &p.min_keypoints);
    p.occupied = r.in_range(n, "occupied", w, p.occupied, 0.5, 1.0);
    r.get(n, "max_hamming", w, &p.max_hamming);
    p.ratio = r.in_range(n, "ratio", w, p.ratio, 0.0, 1.0);
    r.get(n, "max_matches", w, &p.max_matches);
    p.inlier_tolerance_m = r.positive(n, "inlier_tolerance_m", w, p.inlier_tolerance_m);
    r.get(n, "min_inliers", w, &p.min_inliers);
    p.agree_m = r.positive(n, "agree_m", w, p.agree_m);
    p.agree_rad = r.positive(n, "agree_rad", w, p.agree_rad);
    p.max_verifications_per_min = r.positive(n, "max_verifications_per_min", w, p.max_verifications_per_min);
    p.max_comparisons_per_min = r.non_negative(n, "max_comparisons_per_min", w, p.max_comparisons_per_min);
    p.confirm_m = r.positive(n, "confirm_m", w, p.confirm_m);
    p.confirm_rad = r.positive(n, "confirm_rad", w, p.confirm_rad);
    p.confirm_separation_m = r.non_negative(n, "confirm_separation_m", w, p.confirm_separation_m);
    p.max_flagged_share = r.in_range(n, "max_flagged_share", w, p.max_flagged_share, 0.0, 1.0);
  }
  try {
    validate(c);
  } catch (const std::invalid_argument& error) {
    r.fail("flock", error.what());
  }
  return c;
}

TbmGrid copy_map(const TbmGrid& map) {
  TbmGrid out(map.cell_size_m());
  map.for_each_tile([&](int tx, int ty, const TbmGrid::Tile& tile) { out.mutable_tile(tx, ty) = tile; });
  return out;
}

namespace {

// Two relations agree when they put the peer where it is now within the hypothesis tolerances.
bool agree(const geometry::Pose2& a, const geometry::Pose2& b, const geometry::Pose2& peer_pose,
           const RelativePoseConfig& c) {
  return relations_within(a, b, peer_pose, c.hypothesis_tolerance_m, c.hypothesis_tolerance_rad);
}

// An ambiguous match is taken when, of the poses that make it ambiguous,
// the best alone puts the peer where the last merge (or before one, a
// candidate of the last attempt) does: returns why (else empty). Then this
// attempt's best and candidates are what the next one is compared with; a
// weak attempt (no ambiguity test) leaves the memory as it was.
std::string settle_by_memory(const geometry::Pose2& peer_pose, const RelativePoseConfig& c, PeerHypotheses* memory,
                             Alignment* out) {
  RelativePoseResult& m = out->match;
  if (m.verdict != MatchVerdict::kAccepted && m.verdict != MatchVerdict::kAmbiguous) return "";
  std::vector<geometry::Pose2> now, competing;
  for (const RelativePoseResult::Contender& k : m.contenders) {
    now.push_back(k.pose * peer_pose.inverse());
    if (k.competes) competing.push_back(now.back());
  }
  // A merge decided between the candidates of its day: after one, the
  // merged relation alone is what counts (the drift since stays within the
  // tolerance while the two SLAMs hold); before, every candidate of the last
  // attempt, weaker ones too (one may have come up since).
  const std::vector<geometry::Pose2> earlier =
      memory->merged ? std::vector<geometry::Pose2>{*memory->merged} : memory->last_attempt;
  const auto seen = [&](const geometry::Pose2& t) {
    return std::any_of(earlier.begin(), earlier.end(), [&](const geometry::Pose2& e) { return agree(t, e, peer_pose, c); });
  };
  std::string why;
  if (m.verdict == MatchVerdict::kAmbiguous && c.hypothesis_tolerance_m > 0.0 && c.hypothesis_tolerance_rad > 0.0 &&
      m.contenders_complete && seen(out->peer_map_in_this_map) && std::none_of(competing.begin(), competing.end(), seen)) {
    char text[200];
    std::snprintf(text, sizeof(text), "ambiguous alone (%.3f, %zu other poses), but only the best puts the peer where %s",
                  m.ambiguity, competing.size(), memory->merged ? "the last merge did" : "the last attempt did");
    why = text;
    m.accepted = true;
    m.verdict = MatchVerdict::kAccepted;
    m.reason = "accepted: " + why;
  }
  now.push_back(out->peer_map_in_this_map);
  memory->last_attempt = std::move(now);
  if (m.accepted) memory->merged = out->peer_map_in_this_map;
  return why;
}

}  // namespace

std::optional<RangeRing> range_ring(const geometry::Pose2& this_pose, const PeerRange& range,
                                   const RelativePoseConfig& c) {
  if (c.range_tolerance_m <= 0.0 || !std::isfinite(range.distance_m) || range.distance_m < 0.0 ||
      !std::isfinite(range.age_s) || std::abs(range.age_s) > c.range_max_age_s) {
    return std::nullopt;
  }
  const double tolerance = c.range_tolerance_m + c.range_speed_mps * std::abs(range.age_s);
  return RangeRing{this_pose.x(), this_pose.y(), std::max(0.0, range.distance_m - tolerance),
                   range.distance_m + tolerance};
}

Alignment align_peer(const TbmGrid& this_map, const geometry::Pose2& this_pose, const PeerView& peer,
                     const FlockConfig& config, PeerHypotheses* memory, const PeerRange* range) {
  Alignment out;
  out.peer_map_in_this_map = geometry::Pose2();
  out.verdict = AlignVerdict::kBadPeerData;
  if (!peer.map || !peer.scan) {
    out.reason = "bad peer data: no map or no scan from '" + peer.agent_id + "'";
    return out;
  }
  if (std::abs(peer.map->cell_size_m() - this_map.cell_size_m()) > 1e-9) {
    out.reason = "bad peer data: its cells are " + std::to_string(peer.map->cell_size_m()) + " m, ours " +
                 std::to_string(this_map.cell_size_m()) + " m";
    return out;
  }
  if (peer.map->bounds().empty() || this_map.bounds().empty()) {
    out.verdict = AlignVerdict::kEmptyMap;
    out.reason = "nothing to match: a map is empty";
    return out;
  }
  if (!std::isfinite(peer.pose.x()) || !std::isfinite(peer.pose.y()) || !std::isfinite(peer.pose.theta())) {
    out.reason = "bad peer data: its pose is not finite";
    return out;
  }
  const double start = common::thread_cpu_ms();
  const RelativePoseEstimator estimator(this_map, config.relative_pose);
  out.grid_ms = common::thread_cpu_ms() - start;
  const QueryPoints query = make_query(peer.scan, peer.map, peer.pose, config.relative_pose,
                                      config.relative_pose.recent_scans > 0 ? peer.recent : nullptr);
  const std::optional<RangeRing> ring =
      range ? range_ring(this_pose, *range, config.relative_pose) : std::optional<RangeRing>();
  out.match = estimator.estimate(query, this_pose, ring ? &*ring : nullptr);
  out.peer_map_in_this_map = out.match.pose * peer.pose.inverse();
  const std::string settled = memory ? settle_by_memory(peer.pose, config.relative_pose, memory, &out) : "";
  out.settled_by_memory = !settled.empty();
  out.verdict = from_match(out.match.verdict);
  if (!out.match.accepted) {
    out.reason = out.match.reason;
    return out;
  }
  if (config.detect_conflicts) {
    const double conflict_start = common::thread_cpu_ms();
    const TbmGrid peer_here = transform_map(*peer.map, out.peer_map_in_this_map, this_map.cell_size_m());
    out.conflicts = detect_conflicts(this_map, peer_here, config.conflicts);
    out.conflict_ms = common::thread_cpu_ms() - conflict_start;
  }
  out.accepted = true;
  out.reason = settled.empty() ? "merged" : "merged (" + settled + ")";
  return out;
}

}  // namespace flock_slam::flock
