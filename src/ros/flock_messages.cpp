#include "flock_slam/ros/flock_messages.h"

#include <ros/serialization.h>

#include <cmath>
#include <limits>
#include <stdexcept>

#include "flock_slam/ros/conversions.h"
#include "flock_slam/ros/param_reader.h"

namespace flock_slam::ros_bridge {
namespace {

constexpr double kMaxCoordinate_m = 1e5;  // a pose from a peer beyond this is nonsense
constexpr std::size_t kMaxConflictBoxes = 1000;
constexpr std::size_t kMaxRecentPoints = 200000;  // 20 scans of 1 000 returns, ten times over: make_offer sends at most this

template <typename M>
std::uint64_t wire_bytes(const M& msg) {
  return ros::serialization::serializationLength(msg);
}

bool within_reach(const geometry_msgs::Pose2D& p) {
  return std::abs(p.x) < kMaxCoordinate_m && std::abs(p.y) < kMaxCoordinate_m && std::isfinite(p.theta);
}

}  // namespace

geometry::Pose2 from_pose2d(const geometry_msgs::Pose2D& p) { return geometry::Pose2(p.x, p.y, p.theta); }

geometry_msgs::Pose2D to_pose2d(const geometry::Pose2& p) {
  geometry_msgs::Pose2D out;
  out.x = p.x();
  out.y = p.y();
  out.theta = p.theta();
  return out;
}

FlockNodeParams read_flock_params(const ros::NodeHandle& pnh, const std::string& map_frame) {
  FlockNodeParams p;
  p.map_frame = map_frame;
  ParamReader r(pnh);
  r.param("agent_id", &p.agent_id);
  r.param("flock_config", &p.flock_config);
  r.param("flock/exchange_topic", &p.exchange_topic);
  r.param("flock/rendezvous_topic", &p.rendezvous_topic);
  r.param("flock/reports_topic", &p.reports_topic);
  r.param("flock/rendezvous_file", &p.rendezvous_file);
  r.param("flock/max_peer_map_mb", &p.max_peer_map_mb);
  r.param("flock/presence_topic", &p.presence_topic);
  r.param("flock/presence_period_s", &p.presence_period_s);
  if (p.agent_id.find_first_of(" /\t\n") != std::string::npos) {
    throw std::runtime_error("~agent_id '" + p.agent_id + "' must be one name (no '/' or spaces)");
  }
  if (!p.flock_config.empty()) p.flock = flock::load_flock_config(p.flock_config);
  // The protocol's timings come from the flock config; a ~flock/ parameter of
  // the same name overrides one (a launch file, a test).
  flock::ProtocolConfig& t = p.flock.protocol;
  r.param("flock/exchange_timeout_s", &t.exchange_timeout_s);
  r.param("flock/proximity_max_distance_m", &t.proximity_max_distance_m);
  r.param("flock/proximity_min_signal_dbm", &t.proximity_min_signal_dbm);
  r.param("flock/proximity_fresh_s", &t.proximity_fresh_s);
  r.param("flock/cooldown_s", &t.cooldown_s);
  r.param("flock/retry_period_s", &t.retry_period_s);
  r.param("flock/retry_window_s", &t.retry_window_s);
  r.param("flock/schedule_grace_s", &t.schedule_grace_s);
  r.param("flock/tick_period_s", &t.tick_period_s);
  r.param("flock/offer_wait_s", &t.offer_wait_s);
  r.param("flock/hold_max_s", &t.hold_max_s);
  r.param("flock/place_recognition", &p.flock.place_recognition);
  try {
    flock::validate(t);
  } catch (const std::invalid_argument& error) {
    throw std::runtime_error(std::string("~flock/ or ~flock_config ") + error.what());
  }
  if (!p.rendezvous_file.empty()) {
    try {
      p.schedule = flock::read_rendezvous_file(p.rendezvous_file);
    } catch (const std::exception& error) {
      throw std::runtime_error(std::string("~flock/rendezvous_file: ") + error.what());
    }
  }
  if (!(p.max_peer_map_mb > 0.0)) throw std::runtime_error("~flock/max_peer_map_mb must be positive");
  if (!(p.presence_period_s > 0.0)) throw std::runtime_error("~flock/presence_period_s must be positive");
  if (p.exchange_topic.empty() || p.rendezvous_topic.empty() || p.reports_topic.empty() || p.presence_topic.empty()) {
    throw std::runtime_error("~flock/*_topic must not be empty");
  }
  return p;
}

PeerOffer decode_offer(const flock_slam::FlockExchange& offer, const MapMsgLimits& limits) {
  if (!within_reach(offer.scan.pose) || !within_reach(offer.scan.mount)) {
    throw std::runtime_error("its pose or laser mount is not finite or beyond " +
                             std::to_string(static_cast<int>(kMaxCoordinate_m)) + " m");
  }
  const std::vector<float>& xy = offer.recent_points;
  if (xy.size() % 2 != 0 || xy.size() > 2 * kMaxRecentPoints) {
    throw std::runtime_error(std::to_string(xy.size()) + " recent point coordinates (2 a point, at most " +
                             std::to_string(kMaxRecentPoints) + " points)");
  }
  PeerOffer out{from_map_msg(offer.map, limits), from_msg(offer.scan.scan, from_pose2d(offer.scan.mount)),
                from_pose2d(offer.scan.pose), {}};
  out.recent.reserve(xy.size() / 2);
  for (std::size_t i = 0; i < xy.size(); i += 2) {
    if (!std::isfinite(xy[i]) || !std::isfinite(xy[i + 1]) || std::abs(xy[i]) > kMaxCoordinate_m ||
        std::abs(xy[i + 1]) > kMaxCoordinate_m) {
      throw std::runtime_error("a recent point is not finite or beyond " +
                               std::to_string(static_cast<int>(kMaxCoordinate_m)) + " m");
    }
    out.recent.push_back({xy[i], xy[i + 1]});
  }
  return out;
}

PeerReply decode_reply(const flock_slam::FlockExchange& reply, const MapMsgLimits& limits) {
  const auto& c = reply.conflict_boxes;
  if (c.size() % 4 != 0 || c.size() > 4 * kMaxConflictBoxes) {
    throw std::runtime_error(std::to_string(c.size()) + " conflict box numbers (4 a box, at most " +
                             std::to_string(kMaxConflictBoxes) + " boxes)");
  }
  if (!within_reach(reply.report.relative_pose)) {
    throw std::runtime_error("its relative pose is not finite or beyond " +
                             std::to_string(static_cast<int>(kMaxCoordinate_m)) + " m");
  }
  PeerReply out{from_map_msg(reply.map, limits), {}, from_pose2d(reply.report.relative_pose).inverse()};
  for (std::size_t i = 0; i < c.size(); i += 4) {
    if (c[i] > c[i + 2] || c[i + 1] > c[i + 3]) throw std::runtime_error("a conflict box with min > max");
    out.conflicts.boxes.push_back({c[i], c[i + 1], c[i + 2], c[i + 3]});
  }
  return out;
}

void fill_report(const flock::Alignment& alignment, flock_slam::MergeReport* report) {
  report->reason = alignment.reason;
  report->relative_pose = to_pose2d(alignment.peer_map_in_this_map);
  report->score = alignment.match.score;
  report->runner_up_score = alignment.match.runner_up_score;
  report->ambiguity = alignment.match.ambiguity;
  report->match_ms = alignment.grid_ms + alignment.match.cpu_ms + alignment.conflict_ms;
  report->conflict_regions = static_cast<std::uint32_t>(alignment.conflicts.regions.size());
}

double excluded_fraction(const flock::MergeStats& stats) {
  const std::size_t offered = stats.cells_combined + stats.cells_added + stats.cells_excluded;
  return offered ? static_cast<double>(stats.cells_excluded) / offered : 0.0;
}

flock_slam::Rendezvous rendezvous_msg(const flock::Action& announce, double stamp_s) {
  flock_slam::Rendezvous r;
  r.stamp = std::isfinite(stamp_s) ? ros::Time(stamp_s) : ros::Time::now();
  r.agent_a = announce.agent_a;
  r.agent_b = announce.agent_b;
  r.source = flock::to_string(announce.source);
  r.distance_m = std::numeric_limits<double>::quiet_NaN();
  return r;
}

flock_slam::FlockExchange make_offer(FlockMapOwner* owner, const FlockNodeParams& params, const std::string& peer,
                                     std::uint32_t session) {
  flock_slam::FlockExchange offer;
  offer.kind = flock_slam::FlockExchange::OFFER;
  offer.from_agent = params.agent_id;
  offer.to_agent = peer;
  offer.session = session;
  FlockMapOwner::Snapshot own;
  if (!owner->snapshot(&own, peer)) {
    offer.note = "no map yet";
    return offer;
  }
  offer.map = to_map_msg(own.to_send(), params.agent_id, own.map_version, params.map_frame, own.scan_msg.header.stamp);
  offer.scan.agent_id = params.agent_id;
  offer.scan.seq = own.map_version;
  offer.scan.scan = own.scan_msg;
  offer.scan.pose = to_pose2d(own.pose);
  offer.scan.mount = to_pose2d(own.mount);
  // Newest first: past the receivers' limit, the oldest scans' points are left out.
  if (own.recent.size() > kMaxRecentPoints) own.recent.resize(kMaxRecentPoints);
  offer.recent_points.reserve(2 * own.recent.size());
  for (const geometry::Point2& p : own.recent) {
    offer.recent_points.push_back(static_cast<float>(p.x));
    offer.recent_points.push_back(static_cast<float>(p.y));
  }
  return offer;
}

flock_slam::Presence presence_msg(FlockMapOwner* owner, const FlockNodeParams& params) {
  flock_slam::Presence presence;
  geometry::Pose2 pose;
  presence.has_map = owner->state(&pose, &presence.map_version);
  presence.header.stamp = ros::Time::now();
  presence.header.frame_id = params.map_frame;
  presence.agent_id = params.agent_id;
  presence.pose = to_pose2d(pose);
  return presence;
}

flock_slam::MergeReport abandoned_report(const FlockNodeParams& params, const flock::Action& abandoned) {
  flock_slam::MergeReport r = blank_report(params, abandoned.peer);
  r.reason = std::string("no ") + (abandoned.waited_for_offer ? "offer" : "reply") + " from '" + abandoned.peer +
             "' within " + std::to_string(params.flock.protocol.exchange_timeout_s).substr(0, 4) + " s (" +
             flock::to_string(abandoned.source) + " rendezvous): exchange abandoned";
  r.exchange_ms = abandoned.elapsed_s * 1e3;
  return r;
}

flock_slam::MergeReport blank_report(const FlockNodeParams& params, const std::string& peer) {
  flock_slam::MergeReport r;
  r.header.stamp = ros::Time::now();
  r.header.frame_id = params.map_frame;
  r.agent_id = params.agent_id;
  r.peer_id = peer;
  return r;
}

const RangeReading* reading_for(const std::vector<RangeReading>& readings, double scan_s) {
  if (readings.empty()) return nullptr;
  const RangeReading* pick = &readings.front();
  for (const RangeReading& r : readings) {
    if (r.stamp_s <= scan_s + flock::kStampTolerance_s) pick = &r;
  }
  return pick;
}

geometry_msgs::TransformStamped map_frames_tf(const FlockNodeParams& params, const std::string& peer,
                                             const std::string& peer_frame_id, const geometry::Pose2& peer_map_in_this_map) {
  // Always from the smaller name's frame to the greater's, so that the
  // flock's frames form a tree whoever computes.
  const std::string peer_frame = peer_frame_id.empty() ? peer + "/map" : peer_frame_id;
  geometry_msgs::TransformStamped t;
  t.header.stamp = ros::Time::now();
  const bool me_parent = params.agent_id < peer;
  t.header.frame_id = me_parent ? params.map_frame : peer_frame;
  t.child_frame_id = me_parent ? peer_frame : params.map_frame;
  t.transform = to_transform(me_parent ? peer_map_in_this_map : peer_map_in_this_map.inverse());
  return t;
}

std::uint64_t message_bytes(const flock_slam::FlockExchange& msg) { return wire_bytes(msg); }

geometry_msgs::TransformStamped merge_accepted(const std::string& peer, const std::string& peer_frame_id,
                                              const flock::TbmGrid& peer_map, const geometry::Pose2& peer_map_in_this_map,
                                              const flock::CellRegions& conflicts, const FlockMapOwner::Snapshot& own,
                                              FlockMapOwner* owner, const FlockNodeParams& params,
                                              flock_slam::MergeReport* report, flock_slam::FlockExchange* reply) {
  const flock::MergeStats stats = owner->merge_peer(peer, peer_map, peer_map_in_this_map, conflicts, {});
  report->excluded_fraction = excluded_fraction(stats);
  report->merge_ms = stats.cpu_ms;
  report->accepted = true;
  // The peer merges this map as it was before: the same evidence both ways
  // (with layers, without the peer's own).
  reply->map = to_map_msg(own.to_send(), params.agent_id, own.map_version, params.map_frame, report->header.stamp);
  for (const map::CellBounds& box : conflicts.boxes) {
    reply->conflict_boxes.insert(reply->conflict_boxes.end(), {box.min_x, box.min_y, box.max_x, box.max_y});
  }
  return map_frames_tf(params, peer, peer_frame_id, peer_map_in_this_map);
}

Answer answer_offer(const flock_slam::FlockExchange& offer_msg, FlockMapOwner* owner, const FlockNodeParams& params,
                    const MapMsgLimits& peer_limits, flock::PeerHypotheses* memory,
                    const std::vector<RangeReading>* readings) {
  const flock_slam::FlockExchange* offer = &offer_msg;
  const std::string& me = params.agent_id;
  const std::string peer = offer->from_agent;
  Answer out;
  flock_slam::MergeReport& report = out.report;
  flock_slam::FlockExchange& reply = out.reply;
  report = blank_report(params, peer);
  report.peer_map_version = offer->map.map_version;
  report.bytes_received = wire_bytes(*offer);
  std::optional<PeerOffer> theirs;
  FlockMapOwner::Snapshot own;
  flock::Alignment alignment;
  if (!offer->note.empty()) {
    report.reason = "peer '" + peer + "' sent no map: " + offer->note;
  } else if (!owner->snapshot(&own, peer)) {
    report.reason = "no map yet here: nothing merged";
  } else {
    try {
      theirs.emplace(decode_offer(*offer, peer_limits));
    } catch (const std::exception& error) {
      report.reason = std::string("bad data from '") + peer + "': " + error.what();
    }
  }
  if (theirs) {
    std::optional<flock::PeerRange> range;
    const double peer_scan_s = geometry::to_seconds(theirs->scan.stamp_ns);
    if (const RangeReading* reading = readings ? reading_for(*readings, peer_scan_s) : nullptr) {
      range = flock::range_reading(reading->distance_m, reading->stamp_s, peer_scan_s, own.scan_msg.header.stamp.toSec());
    }
    alignment = flock::align_peer(*own.map, own.pose, {peer, &theirs->map, &theirs->scan, theirs->pose, &theirs->recent},
                                 params.flock, memory, range ? &*range : nullptr);
    fill_report(alignment, &report);
  }
  reply.kind = flock_slam::FlockExchange::REPLY;
  reply.from_agent = me;
  reply.to_agent = peer;
  reply.session = offer->session;
  if (alignment.accepted) {
    out.tf = merge_accepted(peer, offer->map.header.frame_id, theirs->map, alignment.peer_map_in_this_map,
                            alignment.conflicts.cells(), own, owner, params, &report, &reply);
  }
  reply.report = report;
  report.bytes_sent = reply.report.bytes_sent = wire_bytes(reply);
  out.outcome = alignment.accepted                     ? flock::Outcome::kMerged
                : flock::retryable(alignment.verdict) ? flock::Outcome::kRetryable
                                                      : flock::Outcome::kRejected;
  return out;
}

std::optional<geometry_msgs::TransformStamped> refined_map_tf(const geometry_msgs::TransformStamped& published,
                                                              const std::string& map_frame,
                                                              const geometry::Pose2& peer_map_in_this_map,
                                                              const ros::Time& now) {
  const bool this_parent = published.header.frame_id == map_frame;
  if (!this_parent && published.child_frame_id != map_frame) {
    throw std::invalid_argument("refined_map_tf: the tf " + published.header.frame_id + " -> " +
                                published.child_frame_id + " does not hold this map's frame " + map_frame);
  }
  const geometry::Pose2 now_pose = this_parent ? peer_map_in_this_map : peer_map_in_this_map.inverse();
  // The relation's own change (the peer's map frame, as this map puts it
  // then and now), whichever of the two frames is the tf's parent.
  const geometry::Pose2 sent = to_pose2(published.transform);
  const geometry::Pose2 moved = (this_parent ? sent : sent.inverse()).between(peer_map_in_this_map);
  if (moved.translation_norm() <= 1e-3 && std::abs(moved.theta()) <= 1e-4) return std::nullopt;
  geometry_msgs::TransformStamped t = published;
  t.header.stamp = now;
  t.transform = to_transform(now_pose);
  return t;
}

Answer take_reply(const flock_slam::FlockExchange& reply_msg, FlockMapOwner* owner, const FlockNodeParams& params,
                  const MapMsgLimits& peer_limits) {
  const flock_slam::FlockExchange* reply = &reply_msg;
  const std::string peer = reply->from_agent;
  const flock_slam::MergeReport& theirs = reply->report;
  Answer out;
  flock_slam::MergeReport& report = out.report;
  report = theirs;
  report.header = blank_report(params, peer).header;
  report.agent_id = params.agent_id;
  report.peer_id = peer;
  report.peer_map_version = reply->map.map_version;
  report.relative_pose = to_pose2d(from_pose2d(theirs.relative_pose).inverse());
  report.bytes_received = wire_bytes(*reply);
  report.bytes_sent = theirs.bytes_received;
  report.merge_ms = 0.0;
  report.accepted = false;
  if (!theirs.accepted) {
    report.reason = "not merged by '" + peer + "': " + theirs.reason;
  } else {
    try {
      const PeerReply decoded = decode_reply(*reply, peer_limits);
      const flock::MergeStats stats =
          owner->merge_peer(peer, decoded.map, decoded.peer_in_this_map, {}, decoded.conflicts);
      report.excluded_fraction = excluded_fraction(stats);
      report.merge_ms = stats.cpu_ms;
      report.accepted = true;
      report.reason = "merged (relative pose by '" + peer + "')";
    } catch (const std::exception& error) {
      report.reason = std::string("bad data from '") + peer + "': " + error.what();
    }
  }
  out.outcome = report.accepted ? flock::Outcome::kMerged : flock::Outcome::kRejected;
  return out;
}

flock_slam::FlockExchange place_msg(const flock::PlaceDescriptor& place, const std::string& agent) {
  flock_slam::FlockExchange m;
  m.kind = flock_slam::FlockExchange::PLACE;
  m.from_agent = agent;
  m.place_id = place.id;
  m.place_pose = to_pose2d(place.pose);
  m.place_keypoints_cm = flock::keypoint_offsets_cm(place);
  m.place_descriptors.reserve(32 * place.descriptors.size());
  for (const auto& d : place.descriptors) m.place_descriptors.insert(m.place_descriptors.end(), d.begin(), d.end());
  return m;
}

flock::PlaceDescriptor decode_place(const flock_slam::FlockExchange& m, std::size_t max_keypoints) {
  if (!within_reach(m.place_pose)) {
    throw std::runtime_error("its place pose is not finite or beyond " +
                             std::to_string(static_cast<int>(kMaxCoordinate_m)) + " m");
  }
  const std::size_t n = m.place_descriptors.size() / 32;
  if (m.place_descriptors.size() % 32 != 0 || m.place_keypoints_cm.size() != 2 * n || n > max_keypoints) {
    throw std::runtime_error(std::to_string(m.place_keypoints_cm.size()) + " keypoint offsets and " +
                             std::to_string(m.place_descriptors.size()) +
                             " descriptor bytes (2 offsets and 32 bytes a keypoint, at most " +
                             std::to_string(max_keypoints) + " keypoints)");
  }
  if (m.place_id < 0) throw std::runtime_error("a negative place id");
  flock::PlaceDescriptor d;
  d.agent = m.from_agent;
  d.id = m.place_id;
  d.pose = from_pose2d(m.place_pose);
  d.keypoints = flock::keypoints_from_offsets(d.pose, m.place_keypoints_cm);
  d.descriptors.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    std::copy_n(m.place_descriptors.begin() + static_cast<long>(32 * i), 32, d.descriptors[i].begin());
  }
  return d;
}

flock_slam::FlockExchange verified_msg(const flock::VerifiedPlace& v, const std::string& from, const std::string& to) {
  flock_slam::FlockExchange m;
  m.kind = flock_slam::FlockExchange::PLACE_VERIFIED;
  m.from_agent = from;
  m.to_agent = to;
  m.place_id = v.peer_place;
  m.place_pose = to_pose2d(v.peer_place_pose);
  m.other_place = v.own_place;
  m.other_pose = to_pose2d(v.own_place_pose);
  m.relation = to_pose2d(v.relation);
  return m;
}

flock::VerifiedPlace decode_verified(const flock_slam::FlockExchange& m) {
  if (!within_reach(m.place_pose) || !within_reach(m.other_pose) || !within_reach(m.relation)) {
    throw std::runtime_error("a pose of its verification is not finite or beyond " +
                             std::to_string(static_cast<int>(kMaxCoordinate_m)) + " m");
  }
  return {m.other_place, m.place_id, from_pose2d(m.place_pose), from_pose2d(m.relation), from_pose2d(m.other_pose)};
}

void log_report(const flock_slam::MergeReport& report) {
  if (report.accepted) {
    ROS_INFO("flock: %s <- %s: %s (score %.3f, ambiguity %.3f, match %.0f ms, merge %.0f ms, exchange %.0f ms, %.0f%% "
             "excluded, %.2f MB in, %.2f MB out)",
             report.agent_id.c_str(), report.peer_id.c_str(), report.reason.c_str(), report.score, report.ambiguity,
             report.match_ms, report.merge_ms, report.exchange_ms, 100.0 * report.excluded_fraction,
             report.bytes_received / 1e6, report.bytes_sent / 1e6);
  } else {
    ROS_WARN("flock: %s <- %s: not merged: %s", report.agent_id.c_str(), report.peer_id.c_str(), report.reason.c_str());
  }
}

}  // namespace flock_slam::ros_bridge
