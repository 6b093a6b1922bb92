#include "flock_slam/slam/config.h"

#include "flock_slam/io/config_reader.h"

namespace flock_slam::slam {

SlamConfig load_slam_config(const std::string& path) {
  const io::ConfigReader r(path);
  const YAML::Node root = r.load();
  SlamConfig c;
  if (root.IsNull()) return c;  // an empty file means the defaults
  r.check_keys(root, "slam",
               {"input", "cell_model", "cell_size_m", "use_odometry", "seed", "filter", "correlation_filter", "map_update", "scan_points", "matcher", "odometry_gate", "young_map", "loop_closure",
                "min_valid_points", "max_odom_jump_m", "max_odom_jump_rad", "min_update_travel_m",
                "min_update_rotation_rad", "occupied_threshold", "free_threshold"});
  c.cell_model = r.choice(root, "cell_model", "slam", c.cell_model, {"tbm", "bayes"});
  c.cell_size_m = r.in_range(root, "cell_size_m", "slam", c.cell_size_m, 0.005, 1.0);
  r.get(root, "use_odometry", "slam", &c.use_odometry);
  r.get(root, "seed", "slam", &c.seed);
  r.get(root, "min_valid_points", "slam", &c.min_valid_points);
  if (c.min_valid_points < 1) r.fail("slam.min_valid_points", "is " + std::to_string(c.min_valid_points) + ", must be >= 1");
  c.max_odom_jump_m = r.positive(root, "max_odom_jump_m", "slam", c.max_odom_jump_m);
  c.max_odom_jump_rad = r.positive(root, "max_odom_jump_rad", "slam", c.max_odom_jump_rad);
  c.min_update_travel_m = r.non_negative(root, "min_update_travel_m", "slam", c.min_update_travel_m);
  c.min_update_rotation_rad = r.non_negative(root, "min_update_rotation_rad", "slam", c.min_update_rotation_rad);
  c.occupied_threshold = r.in_range(root, "occupied_threshold", "slam", c.occupied_threshold, 0.0, 1.0);
  c.free_threshold = r.in_range(root, "free_threshold", "slam", c.free_threshold, 0.0, 1.0);
  if (c.free_threshold >= c.occupied_threshold) r.fail("slam", "free_threshold must be below occupied_threshold");

  if (const YAML::Node n = root["input"]) {
    const std::string w = "input";
    r.check_keys(n, w, {"scan_topic", "odom_source", "odom_topic", "odom_frame", "base_frame"});
    r.get(n, "scan_topic", w, &c.input.scan_topic);
    if (n["odom_source"]) c.input.odom_source = r.choice(n, "odom_source", w, "auto", {"auto", "tf", "odom_topic", "none"});
    r.get(n, "odom_topic", w, &c.input.odom_topic);
    r.get(n, "odom_frame", w, &c.input.odom_frame);
    r.get(n, "base_frame", w, &c.input.base_frame);
  }
  c.filter = r.choice(root, "filter", "slam", c.filter, {"none", "correlation"});
  if (const YAML::Node n = root["correlation_filter"]) {
    const std::string w = "correlation_filter";
    r.check_keys(n, w,
                 {"histogram", "bins", "window", "max_window", "p_pair", "p_common", "max_consecutive_drops",
                  "max_travel_m", "max_turn_rad", "max_range_m", "travel_smoothing", "max_beams", "corridor", "corridor_range_accuracy_m",
                  "corridor_threshold", "corridor_max_width_m", "corridor_min_length_m"});
    auto& f = c.correlation_filter;
    const std::string kind = r.choice(n, "histogram", w, filter::to_string(f.kind),
                                      {"range_count", "range_median", "angle_mean", "angle_variance"});
    f.kind = filter::histogram_kind_from_string(kind);
    r.get(n, "bins", w, &f.bins);
    if (f.bins < 2) r.fail(w + ".bins", "is " + std::to_string(f.bins) + ", must be >= 2");
    r.get(n, "window", w, &f.window);
    if (f.window < 0) r.fail(w + ".window", "is " + std::to_string(f.window) + ", must be >= 0 (0 = automatic)");
    r.get(n, "max_window", w, &f.max_window);
    if (f.max_window < 1) r.fail(w + ".max_window", "is " + std::to_string(f.max_window) + ", must be >= 1");
    f.p_pair = r.in_range(n, "p_pair", w, f.p_pair, -1.0, 1.0);
    f.p_common = r.in_range(n, "p_common", w, f.p_common, -1.0, 1.0);
    r.get(n, "max_consecutive_drops", w, &f.max_consecutive_drops);
    if (f.max_consecutive_drops < 0) r.fail(w + ".max_consecutive_drops", "is " + std::to_string(f.max_consecutive_drops) + ", must be >= 0");
    f.max_travel_m = r.non_negative(n, "max_travel_m", w, f.max_travel_m);
    f.max_turn_rad = r.non_negative(n, "max_turn_rad", w, f.max_turn_rad);
    f.max_range_m = r.non_negative(n, "max_range_m", w, f.max_range_m);
    f.travel_smoothing = r.in_range(n, "travel_smoothing", w, f.travel_smoothing, 0.0, 1.0);
    r.get(n, "max_beams", w, &f.max_beams);
    if (f.max_beams < 0) r.fail(w + ".max_beams", "is " + std::to_string(f.max_beams) + ", must be >= 0 (0 = every beam)");
    r.get(n, "corridor", w, &f.corridor.enabled);
    f.corridor.range_accuracy_m = r.positive(n, "corridor_range_accuracy_m", w, f.corridor.range_accuracy_m);
    f.corridor.threshold = r.in_range(n, "corridor_threshold", w, f.corridor.threshold, 0.0, 1.0);
    f.corridor.max_width_m = r.non_negative(n, "corridor_max_width_m", w, f.corridor.max_width_m);
    f.corridor.min_length_m = r.non_negative(n, "corridor_min_length_m", w, f.corridor.min_length_m);
  }
  if (const YAML::Node n = root["map_update"]) {
    const std::string w = "map_update";
    r.check_keys(n, w,
                 {"hit_probability", "hit_quality", "free_probability", "free_quality", "beam_split",
                  "min_hit_fraction", "blur_m", "blur_strength", "no_return_free_m", "max_range_m",
                  "free_once_per_scan"});
    auto& m = c.map_update;
    m.hit_probability = r.in_range(n, "hit_probability", w, m.hit_probability, 0.5, 1.0);
    m.hit_quality = r.in_range(n, "hit_quality", w, m.hit_quality, 0.0, 1.0);
    m.free_probability = r.in_range(n, "free_probability", w, m.free_probability, 0.0, 0.5);
    m.free_quality = r.in_range(n, "free_quality", w, m.free_quality, 0.0, 1.0);
    r.get(n, "beam_split", w, &m.beam_split);
    m.min_hit_fraction = r.in_range(n, "min_hit_fraction", w, m.min_hit_fraction, 0.0, 1.0);
    m.blur_m = r.non_negative(n, "blur_m", w, m.blur_m);
    m.blur_strength = r.in_range(n, "blur_strength", w, m.blur_strength, 0.0, 1.0);
    m.no_return_free_m = r.non_negative(n, "no_return_free_m", w, m.no_return_free_m);
    m.max_range_m = r.non_negative(n, "max_range_m", w, m.max_range_m);
    r.get(n, "free_once_per_scan", w, &m.free_once_per_scan);
  }
  if (const YAML::Node n = root["scan_points"]) {
    const std::string w = "scan_points";
    r.check_keys(n, w, {"weighted", "ahead_cos", "ahead_weight", "near_ahead_cos", "near_ahead_weight", "min_spacing_m",
                        "max_range_m", "merge_within_m"});
    r.get(n, "weighted", w, &c.scan_points.weighted);
    auto& p = c.scan_points;
    p.ahead_cos = r.in_range(n, "ahead_cos", w, p.ahead_cos, 0.0, 1.0);
    p.ahead_weight = r.positive(n, "ahead_weight", w, p.ahead_weight);
    p.near_ahead_cos = r.in_range(n, "near_ahead_cos", w, p.near_ahead_cos, 0.0, 1.0);
    p.near_ahead_weight = r.positive(n, "near_ahead_weight", w, p.near_ahead_weight);
    if (p.near_ahead_cos > p.ahead_cos) r.fail(w + ".near_ahead_cos", "must not be above ahead_cos");
    c.scan_points.min_spacing_m = r.non_negative(n, "min_spacing_m", w, c.scan_points.min_spacing_m);
    c.scan_points.max_range_m = r.non_negative(n, "max_range_m", w, c.scan_points.max_range_m);
    p.merge_within_m = r.non_negative(n, "merge_within_m", w, p.merge_within_m);
  }
  if (const YAML::Node n = root["matcher"]) {
    const std::string w = "matcher";
    r.check_keys(n, w,
                 {"budget_evaluations", "sigma_translation_m", "sigma_rotation_rad", "failures_per_level", "levels",
                  "bilinear", "prior_translation_weight", "prior_rotation_weight", "prior_translation_scale_m",
                  "prior_rotation_scale_rad", "prior_min_share", "far_restarts", "far_translation_m",
                  "far_rotation_rad", "refine_iterations"});
    auto& m = c.matcher;
    r.get(n, "budget_evaluations", w, &m.budget_evaluations);
    if (m.budget_evaluations < 1) r.fail(w + ".budget_evaluations", "is " + std::to_string(m.budget_evaluations) + ", must be >= 1");
    m.sigma_translation_m = r.positive(n, "sigma_translation_m", w, m.sigma_translation_m);
    m.sigma_rotation_rad = r.positive(n, "sigma_rotation_rad", w, m.sigma_rotation_rad);
    r.get(n, "failures_per_level", w, &m.failures_per_level);
    if (m.failures_per_level < 1) r.fail(w + ".failures_per_level", "is " + std::to_string(m.failures_per_level) + ", must be >= 1");
    r.get(n, "levels", w, &m.levels);
    if (m.levels < 0) r.fail(w + ".levels", "is " + std::to_string(m.levels) + ", must be >= 0");
    r.get(n, "bilinear", w, &m.bilinear);
    m.prior_translation_weight = r.non_negative(n, "prior_translation_weight", w, m.prior_translation_weight);
    m.prior_rotation_weight = r.non_negative(n, "prior_rotation_weight", w, m.prior_rotation_weight);
    m.prior_translation_scale_m = r.non_negative(n, "prior_translation_scale_m", w, m.prior_translation_scale_m);
    m.prior_rotation_scale_rad = r.non_negative(n, "prior_rotation_scale_rad", w, m.prior_rotation_scale_rad);
    m.prior_min_share = r.non_negative(n, "prior_min_share", w, m.prior_min_share);
    if (m.prior_min_share > 1.0) r.fail(w + ".prior_min_share", "is " + io::format_number(m.prior_min_share) + ", must be <= 1");
    r.get(n, "far_restarts", w, &m.far_restarts);
    if (m.far_restarts < 0) r.fail(w + ".far_restarts", "is " + std::to_string(m.far_restarts) + ", must be >= 0");
    m.far_translation_m = r.positive(n, "far_translation_m", w, m.far_translation_m);
    m.far_rotation_rad = r.positive(n, "far_rotation_rad", w, m.far_rotation_rad);
    r.get(n, "refine_iterations", w, &m.refine_iterations);
    if (m.refine_iterations < 0) r.fail(w + ".refine_iterations", "is " + std::to_string(m.refine_iterations) + ", must be >= 0");
  }
  if (const YAML::Node n = root["odometry_gate"]) {
    const std::string w = "odometry_gate";
    r.check_keys(n, w, {"enabled", "translation_per_m", "translation_per_rad", "rotation_per_rad", "rotation_per_m",
                        "scan_sigma_m", "scan_sigma_rad", "sigmas", "constant_velocity"});
    auto& g = c.odometry_gate;
    r.get(n, "enabled", w, &g.enabled);
    g.translation_per_m = r.non_negative(n, "translation_per_m", w, g.translation_per_m);
    g.translation_per_rad = r.non_negative(n, "translation_per_rad", w, g.translation_per_rad);
    g.rotation_per_rad = r.non_negative(n, "rotation_per_rad", w, g.rotation_per_rad);
    g.rotation_per_m = r.non_negative(n, "rotation_per_m", w, g.rotation_per_m);
    g.scan_sigma_m = r.positive(n, "scan_sigma_m", w, g.scan_sigma_m);
    g.scan_sigma_rad = r.positive(n, "scan_sigma_rad", w, g.scan_sigma_rad);
    g.sigmas = r.positive(n, "sigmas", w, g.sigmas);
    r.get(n, "constant_velocity", w, &g.constant_velocity);
  }
  if (const YAML::Node n = root["young_map"]) {
    const std::string w = "young_map";
    r.check_keys(n, w, {"travel_m", "prior_translation_weight"});
    c.young_map.travel_m = r.non_negative(n, "travel_m", w, c.young_map.travel_m);
    c.young_map.prior_translation_weight =
        r.non_negative(n, "prior_translation_weight", w, c.young_map.prior_translation_weight);
  }
  if (const YAML::Node n = root["loop_closure"]) {
    const std::string w = "loop_closure";
    r.check_keys(n, w,
                 {"enabled", "submap_scans", "search_every_scans", "query_scans", "query_spacing_m", "query_max_range_m",
                  "min_travel_m", "window_m", "window_per_m", "window_max_m", "window_rad", "window_rad_per_m",
                  "window_max_rad", "near_m", "max_candidates", "min_score", "max_ambiguity", "runner_up_distance_m",
                  "runner_up_rotation_rad", "sequential_sigma_m", "sequential_sigma_per_m", "sequential_sigma_rad",
                  "sequential_sigma_rad_per_m", "loop_sigma_m", "loop_sigma_rad", "spread_cells", "spread_share", "agree_chi2", "confirmations", "confirm_m", "confirm_rad",
                  "confirm_within_searches", "max_loop_chi2", "rerender_m",
                  "cached_submap_grids", "submap_range_m", "background", "apply_after_scans"});
    auto& l = c.loop_closure;
    r.get(n, "enabled", w, &l.enabled);
    const auto at_least_one = [&](const char* key, int* value) {
      r.get(n, key, w, value);
      if (*value < 1) r.fail(w + "." + key, "is " + std::to_string(*value) + ", must be >= 1");
    };
    at_least_one("submap_scans", &l.submap_scans);
    at_least_one("search_every_scans", &l.search_every_scans);
    at_least_one("query_scans", &l.query_scans);
    at_least_one("max_candidates", &l.max_candidates);
    at_least_one("cached_submap_grids", &l.cached_submap_grids);
    at_least_one("confirmations", &l.confirmations);
    at_least_one("confirm_within_searches", &l.confirm_within_searches);
    l.confirm_m = r.positive(n, "confirm_m", w, l.confirm_m);
    l.confirm_rad = r.positive(n, "confirm_rad", w, l.confirm_rad);
    l.query_spacing_m = r.positive(n, "query_spacing_m", w, l.query_spacing_m);
    l.query_max_range_m = r.non_negative(n, "query_max_range_m", w, l.query_max_range_m);
    l.min_travel_m = r.non_negative(n, "min_travel_m", w, l.min_travel_m);
    l.window_m = r.positive(n, "window_m", w, l.window_m);
    l.window_per_m = r.non_negative(n, "window_per_m", w, l.window_per_m);
    l.window_max_m = r.positive(n, "window_max_m", w, l.window_max_m);
    l.window_rad = r.positive(n, "window_rad", w, l.window_rad);
    l.window_rad_per_m = r.non_negative(n, "window_rad_per_m", w, l.window_rad_per_m);
    l.window_max_rad = r.in_range(n, "window_max_rad", w, l.window_max_rad, 0.0, 3.15);
    l.near_m = r.non_negative(n, "near_m", w, l.near_m);
    l.min_score = r.in_range(n, "min_score", w, l.min_score, 0.0, 1.0);
    l.max_ambiguity = r.in_range(n, "max_ambiguity", w, l.max_ambiguity, 0.0, 1.0);
    l.runner_up_distance_m = r.positive(n, "runner_up_distance_m", w, l.runner_up_distance_m);
    l.runner_up_rotation_rad = r.positive(n, "runner_up_rotation_rad", w, l.runner_up_rotation_rad);
    l.sequential_sigma_m = r.positive(n, "sequential_sigma_m", w, l.sequential_sigma_m);
    l.sequential_sigma_per_m = r.non_negative(n, "sequential_sigma_per_m", w, l.sequential_sigma_per_m);
    l.sequential_sigma_rad = r.positive(n, "sequential_sigma_rad", w, l.sequential_sigma_rad);
    l.sequential_sigma_rad_per_m = r.non_negative(n, "sequential_sigma_rad_per_m", w, l.sequential_sigma_rad_per_m);
    l.loop_sigma_m = r.positive(n, "loop_sigma_m", w, l.loop_sigma_m);
    l.loop_sigma_rad = r.positive(n, "loop_sigma_rad", w, l.loop_sigma_rad);
    l.max_loop_chi2 = r.positive(n, "max_loop_chi2", w, l.max_loop_chi2);
    at_least_one("spread_cells", &l.spread_cells);
    l.spread_share = r.in_range(n, "spread_share", w, l.spread_share, 0.0, 1.0);
    l.agree_chi2 = r.non_negative(n, "agree_chi2", w, l.agree_chi2);
    l.rerender_m = r.non_negative(n, "rerender_m", w, l.rerender_m);
    l.submap_range_m = r.non_negative(n, "submap_range_m", w, l.submap_range_m);
    r.get(n, "background", w, &l.background);
    at_least_one("apply_after_scans", &l.apply_after_scans);
  }
  return c;
}

}  // namespace flock_slam::slam
