#include "flock_slam/ros/multi_agent_handler.h"

#include <ros/serialization.h>
#include <yaml-cpp/yaml.h>

#include <cmath>
#include <limits>
#include <stdexcept>

#include "flock_slam/common/cpu_time.h"
#include "flock_slam/ros/conversions.h"
#include "flock_slam/ros/map_msg.h"
#include "flock_slam/ros/param_reader.h"

namespace flock_slam::ros_bridge {
namespace {

using geometry::Pose2;

Pose2 from_pose2d(const geometry_msgs::Pose2D& p) { return Pose2(p.x, p.y, p.theta); }
geometry_msgs::Pose2D to_pose2d(const Pose2& p) {
  geometry_msgs::Pose2D out;
  out.x = p.x();
  out.y = p.y();
  out.theta = p.theta();
  return out;
}

template <typename M>
std::uint64_t wire_bytes(const M& msg) {
  return ros::serialization::serializationLength(msg);
}

bool starts_with(const std::string& s, const std::string& prefix) { return s.rfind(prefix, 0) == 0; }

constexpr double kMaxCoordinate_m = 1e5;     // a pose from a peer beyond this is nonsense
constexpr std::size_t kMaxConflictBoxes = 1000;

}  // namespace

FlockNodeParams read_flock_params(const ros::NodeHandle& pnh, const std::string& map_frame) {
  FlockNodeParams p;
  p.map_frame = map_frame;
  ParamReader r(pnh);
  r.param("agent_id", &p.agent_id);
  r.param("flock_config", &p.flock_config);
  r.param("flock/exchange_topic", &p.exchange_topic);
  r.param("flock/rendezvous_topic", &p.rendezvous_topic);
  r.param("flock/reports_topic", &p.reports_topic);
  r.param("flock/exchange_timeout_s", &p.exchange_timeout_s);
  r.param("flock/proximity_max_distance_m", &p.proximity_max_distance_m);
  r.param("flock/proximity_min_signal_dbm", &p.proximity_min_signal_dbm);
  r.param("flock/proximity_fresh_s", &p.proximity_fresh_s);
  r.param("flock/cooldown_s", &p.cooldown_s);
  r.param("flock/retry_period_s", &p.retry_period_s);
  r.param("flock/retry_window_s", &p.retry_window_s);
  r.param("flock/rendezvous_file", &p.rendezvous_file);
  r.param("flock/max_peer_map_mb", &p.max_peer_map_mb);
  r.param("flock/presence_topic", &p.presence_topic);
  r.param("flock/presence_period_s", &p.presence_period_s);
  if (p.agent_id.find_first_of(" /\t\n") != std::string::npos) {
    throw std::runtime_error("~agent_id '" + p.agent_id + "' must be one name (no '/' or spaces)");
  }
  if (!(p.exchange_timeout_s > 0.0)) throw std::runtime_error("~flock/exchange_timeout_s must be positive");
  if (!(p.proximity_max_distance_m >= 0.0)) throw std::runtime_error("~flock/proximity_max_distance_m must be >= 0");
  if (!(p.proximity_fresh_s > 0.0)) throw std::runtime_error("~flock/proximity_fresh_s must be positive");
  if (!(p.cooldown_s >= 0.0)) throw std::runtime_error("~flock/cooldown_s must be >= 0");
  if (!(p.retry_period_s > 0.0)) throw std::runtime_error("~flock/retry_period_s must be positive");
  if (!(p.retry_window_s >= 0.0)) throw std::runtime_error("~flock/retry_window_s must be >= 0");
  if (!(p.max_peer_map_mb > 0.0)) throw std::runtime_error("~flock/max_peer_map_mb must be positive");
  if (!(p.presence_period_s > 0.0)) throw std::runtime_error("~flock/presence_period_s must be positive");
  if (p.exchange_topic.empty() || p.rendezvous_topic.empty() || p.reports_topic.empty() || p.presence_topic.empty()) {
    throw std::runtime_error("~flock/*_topic must not be empty");
  }
  return p;
}

MultiAgentHandler::MultiAgentHandler(ros::NodeHandle nh, ros::NodeHandle private_nh, FlockNodeParams params,
                                     FlockMapOwner* owner, double cell_size_m)
    : nh_(nh), private_nh_(private_nh), params_(std::move(params)), owner_(owner) {
  peer_limits_.resolution_m = cell_size_m;
  peer_limits_.max_bytes = static_cast<std::size_t>(params_.max_peer_map_mb * (1u << 20));
  if (params_.agent_id.empty()) throw std::runtime_error("the flock handler needs ~agent_id");
  config_ = params_.flock_config.empty() ? flock::FlockConfig() : flock::load_flock_config(params_.flock_config);
  if (!params_.rendezvous_file.empty()) load_schedule(params_.rendezvous_file);
  exchange_pub_ = nh_.advertise<flock_slam::FlockExchange>(params_.exchange_topic, 20);
  rendezvous_pub_ = nh_.advertise<flock_slam::Rendezvous>(params_.rendezvous_topic, 20);
  report_pub_ = nh_.advertise<flock_slam::MergeReport>(params_.reports_topic, 50);
  exchange_sub_ = nh_.subscribe(params_.exchange_topic, 20, &MultiAgentHandler::on_exchange, this);
  rendezvous_sub_ = nh_.subscribe(params_.rendezvous_topic, 20, &MultiAgentHandler::on_rendezvous, this);
  proximity_sub_ = nh_.subscribe("proximity", 20, &MultiAgentHandler::on_proximity, this);
  meet_srv_ = private_nh_.advertiseService("meet", &MultiAgentHandler::meet, this);
  presence_pub_ = nh_.advertise<flock_slam::Presence>(params_.presence_topic, 10);
  timer_ = nh_.createWallTimer(ros::WallDuration(0.1), &MultiAgentHandler::tick, this);
  presence_timer_ = nh_.createWallTimer(ros::WallDuration(params_.presence_period_s),
                                        [this](const ros::WallTimerEvent&) { publish_presence(); });
  worker_ = std::thread(&MultiAgentHandler::work, this);  // last: nothing after it may throw
  ROS_INFO("flock: agent '%s' (map frame %s) on %s, %s; proximity on %s (<= %.1f m or >= %.0f dBm)%s",
           params_.agent_id.c_str(), params_.map_frame.c_str(), params_.rendezvous_topic.c_str(),
           params_.exchange_topic.c_str(), proximity_sub_.getTopic().c_str(), params_.proximity_max_distance_m,
           params_.proximity_min_signal_dbm,
           schedule_.empty() ? "" : (", " + std::to_string(schedule_.size()) + " scheduled meetings").c_str());
}

void MultiAgentHandler::publish_presence() {
  flock_slam::Presence presence;
  geometry::Pose2 pose;
  presence.has_map = owner_->state(&pose, &presence.map_version);
  presence.header.stamp = ros::Time::now();
  presence.header.frame_id = params_.map_frame;
  presence.agent_id = params_.agent_id;
  presence.pose.x = pose.x();
  presence.pose.y = pose.y();
  presence.pose.theta = pose.theta();
  presence_pub_.publish(presence);
}

MultiAgentHandler::~MultiAgentHandler() {
  timer_.stop();
  presence_timer_.stop();
  {
    std::lock_guard<std::mutex> lock(jobs_mutex_);
    stopping_ = true;
  }
  jobs_cv_.notify_all();
  if (worker_.joinable()) worker_.join();
}

void MultiAgentHandler::load_schedule(const std::string& path) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const std::exception& error) {
    throw std::runtime_error("~flock/rendezvous_file '" + path + "': " + error.what());
  }
  const YAML::Node events = root["events"];
  if (!events || !events.IsSequence()) throw std::runtime_error("~flock/rendezvous_file '" + path + "': no 'events' list");
  for (std::size_t i = 0; i < events.size(); ++i) {
    const YAML::Node n = events[i];
    const std::string where = "~flock/rendezvous_file '" + path + "': events[" + std::to_string(i) + "]";
    try {
      const auto robots = n["robots"].as<std::vector<std::string>>();
      const double closest = n["closest"].as<double>();
      const double end = n["end"] ? n["end"].as<double>() : closest;
      if (robots.size() != 2 || robots[0] == robots[1] || !(closest > 0.0)) throw std::runtime_error("");
      if (robots[1] != params_.agent_id && robots[0] != params_.agent_id) continue;
      schedule_.push_back({ros::Time(closest), ros::Time(std::max(end, closest)), robots[0], robots[1]});
    } catch (const std::exception&) {
      throw std::runtime_error(where + " needs 'robots' (two different names) and 'closest' (bag time, s)");
    }
  }
}

void MultiAgentHandler::post(std::function<void()> job) {
  {
    std::lock_guard<std::mutex> lock(jobs_mutex_);
    jobs_.push_back(std::move(job));
  }
  jobs_cv_.notify_one();
}

void MultiAgentHandler::work() {
  while (true) {
    std::function<void()> job;
    {
      std::unique_lock<std::mutex> lock(jobs_mutex_);
      jobs_cv_.wait(lock, [this] { return stopping_ || !jobs_.empty(); });
      if (stopping_) return;
      job = std::move(jobs_.front());
      jobs_.pop_front();
    }
    try {
      job();
    } catch (const std::exception& error) {
      ROS_ERROR("flock: %s: exchange step failed: %s", params_.agent_id.c_str(), error.what());
    }
  }
}

void MultiAgentHandler::announce(const std::string& agent_a, const std::string& agent_b, const std::string& source,
                                 double distance_m) {
  flock_slam::Rendezvous msg;
  msg.stamp = ros::Time::now();
  msg.agent_a = agent_a;
  msg.agent_b = agent_b;
  msg.source = source;
  msg.distance_m = distance_m;
  rendezvous_pub_.publish(msg);
}

bool MultiAgentHandler::meet(flock_slam::Meet::Request& request, flock_slam::Meet::Response& response) {
  if (request.peer_id.empty() || request.peer_id == params_.agent_id) {
    response.success = false;
    response.message = "peer_id must name another agent (this one is '" + params_.agent_id + "')";
    return true;
  }
  announce(request.peer_id, params_.agent_id, "command", std::numeric_limits<double>::quiet_NaN());
  response.success = true;
  response.message = "rendezvous with '" + request.peer_id + "' announced; the outcome comes on " +
                     params_.reports_topic;
  return true;
}

void MultiAgentHandler::on_proximity(const flock_slam::Proximity::ConstPtr& msg) {
  if (msg->peer_id.empty() || msg->peer_id == params_.agent_id) {
    ROS_WARN_THROTTLE(5.0, "flock: %s: proximity reading without a peer (or naming this agent): ignored",
                      params_.agent_id.c_str());
    return;
  }
  const bool near_by_distance = std::isfinite(msg->distance_m) && msg->distance_m <= params_.proximity_max_distance_m;
  const bool near_by_signal = std::isfinite(msg->signal_dbm) && msg->signal_dbm >= params_.proximity_min_signal_dbm;
  const bool near = near_by_distance || near_by_signal;
  bool start = false;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    proximity_[msg->peer_id] = {ros::WallTime::now(), near};
    const auto cool = cooldown_until_.find(msg->peer_id);
    start = near && !sessions_.count(msg->peer_id) &&
            (cool == cooldown_until_.end() || ros::WallTime::now() >= cool->second);
  }
  if (!start) return;
  // Both robots may measure each other: the second announcement finds the
  // session open and is a duplicate (roles come from the names, not the order).
  announce(params_.agent_id, msg->peer_id, "proximity", near_by_distance ? msg->distance_m : msg->signal_dbm);
}

void MultiAgentHandler::on_rendezvous(const flock_slam::Rendezvous::ConstPtr& msg) {
  const std::string& me = params_.agent_id;
  if (msg->agent_a != me && msg->agent_b != me) return;
  if (msg->agent_a == msg->agent_b) {
    ROS_WARN("flock: %s: a rendezvous of an agent with itself: ignored", me.c_str());
    return;
  }
  // Whoever announced it and in whichever order, the greater name computes:
  // both agents agree on their roles without a word (and the tf between
  // their map frames always has the computing agent's frame as its child).
  const std::string peer = msg->agent_a == me ? msg->agent_b : msg->agent_a;
  const bool computing = me > peer;
  const ros::WallTime now = ros::WallTime::now();
  std::uint32_t id = 0;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto taken = offer_taken_.find(peer);
    if (computing && taken != offer_taken_.end() &&
        now - taken->second < ros::WallDuration(params_.exchange_timeout_s)) {
      offer_taken_.erase(taken);
      return;  // its offer came first and was answered
    }
    if (sessions_.count(peer)) {
      ROS_DEBUG("flock: %s: already exchanging with '%s': %s rendezvous ignored", me.c_str(), peer.c_str(),
                msg->source.c_str());
      return;
    }
    // A peer in sight stays in sight: proximity starts nothing while the
    // last exchange with it is recent (commands, schedules and retries do).
    const auto cool = cooldown_until_.find(peer);
    if (msg->source == "proximity" && cool != cooldown_until_.end() && now < cool->second) {
      ROS_DEBUG("flock: %s: exchanged with '%s' recently: proximity rendezvous ignored", me.c_str(), peer.c_str());
      return;
    }
    Session s;
    s.started = now;
    s.computing = computing;
    s.source = msg->source;
    s.deadline = now + ros::WallDuration(params_.exchange_timeout_s);
    if (msg->source != "retry" || !series_.count(peer)) series_[peer] = {now, msg->source};
    s.first_attempt = series_[peer].first;
    s.origin = series_[peer].origin;
    if (!computing) s.id = id = next_session_++;
    sessions_[peer] = s;
  }
  ROS_INFO("flock: %s: rendezvous with '%s' (%s)%s", me.c_str(), peer.c_str(), msg->source.c_str(),
           computing ? ": waiting for its offer" : ": sending the offer");
  if (!computing) post([this, peer, id] { send_offer(peer, id); });
}

void MultiAgentHandler::send_offer(const std::string& peer, std::uint32_t session) {
  flock_slam::FlockExchange offer;
  offer.kind = flock_slam::FlockExchange::OFFER;
  offer.from_agent = params_.agent_id;
  offer.to_agent = peer;
  offer.session = session;
  FlockMapOwner::Snapshot own;
  if (!owner_->snapshot(&own)) {
    offer.note = "no map yet";
  } else {
    const ros::Time stamp = own.scan_msg.header.stamp;
    offer.map = to_map_msg(*own.map, params_.agent_id, own.map_version, params_.map_frame, stamp);
    offer.scan.agent_id = params_.agent_id;
    offer.scan.seq = own.map_version;
    offer.scan.scan = own.scan_msg;
    offer.scan.pose = to_pose2d(own.pose);
    offer.scan.mount = to_pose2d(own.mount);
  }
  {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto it = sessions_.find(peer);
    if (it == sessions_.end() || it->second.id != session) return;  // abandoned meanwhile
    it->second.deadline = ros::WallTime::now() + ros::WallDuration(params_.exchange_timeout_s);
  }
  exchange_pub_.publish(offer);
}

void MultiAgentHandler::on_exchange(const flock_slam::FlockExchange::ConstPtr& msg) {
  const std::string& me = params_.agent_id;
  if (msg->to_agent != me || msg->from_agent == me) return;
  const std::string& peer = msg->from_agent;
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = sessions_.find(peer);
  if (msg->kind == flock_slam::FlockExchange::OFFER) {
    if (it != sessions_.end() && !it->second.computing) {
      // Both offered (two announcements crossed): the greater name computes.
      if (me < peer) return;
      it->second.computing = true;
    }
    if (it == sessions_.end()) {
      // An offer without a rendezvous seen here: the peer asks; take it
      // (and ignore the rendezvous if it comes after all).
      offer_taken_[peer] = ros::WallTime::now();
      Session s;
      s.started = ros::WallTime::now();
      s.computing = true;
      s.source = s.origin = "offer";
      s.first_attempt = ros::WallTime::now();
      series_[peer] = {s.first_attempt, s.origin};
      it = sessions_.emplace(peer, s).first;
    }
    if (it->second.busy) return;  // a duplicate
    it->second.busy = true;
    it->second.id = msg->session;
    post([this, msg] { guarded(msg->from_agent, [&] { compute(msg); }); });
  } else if (msg->kind == flock_slam::FlockExchange::REPLY) {
    const auto late = given_up_.find(peer);
    if (it == sessions_.end() && late != given_up_.end() && late->second == msg->session) {
      // Given up on, but the peer merged: merge too, so that both maps agree.
      Session s;
      s.id = msg->session;
      s.source = s.origin = "late reply";
      it = sessions_.emplace(peer, s).first;
      given_up_.erase(late);
    }
    if (it == sessions_.end() || it->second.computing || it->second.id != msg->session || it->second.busy) {
      ROS_DEBUG("flock: %s: a stale reply from '%s' ignored", me.c_str(), peer.c_str());
      return;
    }
    it->second.busy = true;
    post([this, msg] { guarded(msg->from_agent, [&] { merge_reply(msg); }); });
  } else {
    ROS_WARN_THROTTLE(5.0, "flock: %s: an exchange message of unknown kind %u from '%s' ignored", me.c_str(), msg->kind,
                      peer.c_str());
  }
}

void MultiAgentHandler::guarded(const std::string& peer, const std::function<void()>& step) {
  try {
    step();
  } catch (const std::exception& error) {
    // The session must end, or the peer would be shut out for good.
    const double exchange_ms = end_session(peer, false);
    flock_slam::MergeReport report;
    report.exchange_ms = exchange_ms;
    report.header.stamp = ros::Time::now();
    report.header.frame_id = params_.map_frame;
    report.agent_id = params_.agent_id;
    report.peer_id = peer;
    report.reason = std::string("exchange failed here: ") + error.what();
    publish_report(report);
  }
}

void MultiAgentHandler::compute(const flock_slam::FlockExchange::ConstPtr& offer) {
  const std::string& me = params_.agent_id;
  const std::string peer = offer->from_agent;
  flock_slam::MergeReport report;
  report.header.stamp = ros::Time::now();
  report.header.frame_id = params_.map_frame;
  report.agent_id = me;
  report.peer_id = peer;
  report.peer_map_version = offer->map.map_version;
  report.bytes_received = wire_bytes(*offer);

  std::optional<flock::TbmGrid> peer_map;
  geometry::LaserScan peer_scan;
  FlockMapOwner::Snapshot own;
  flock::Alignment alignment;
  if (!offer->note.empty()) {
    report.reason = "peer '" + peer + "' sent no map: " + offer->note;
  } else if (!owner_->snapshot(&own)) {
    report.reason = "no map yet here: nothing merged";
  } else {
    try {
      for (const geometry_msgs::Pose2D* p : {&offer->scan.pose, &offer->scan.mount}) {
        if (!(std::abs(p->x) < kMaxCoordinate_m && std::abs(p->y) < kMaxCoordinate_m && std::isfinite(p->theta))) {
          throw std::runtime_error("its pose or laser mount is not finite or beyond " +
                                   std::to_string(static_cast<int>(kMaxCoordinate_m)) + " m");
        }
      }
      peer_map.emplace(from_map_msg(offer->map, peer_limits_));
      peer_scan = from_msg(offer->scan.scan, from_pose2d(offer->scan.mount));
    } catch (const std::exception& error) {
      report.reason = std::string("bad data from '") + peer + "': " + error.what();
      peer_map.reset();
    }
  }
  if (peer_map) {
    const flock::PeerView view{peer, &*peer_map, &peer_scan, from_pose2d(offer->scan.pose)};
    alignment = flock::align_peer(*own.map, own.pose, view, config_);
    report.reason = alignment.reason;
    report.relative_pose = to_pose2d(alignment.peer_map_in_this_map);
    report.score = alignment.match.score;
    report.runner_up_score = alignment.match.runner_up_score;
    report.ambiguity = alignment.match.ambiguity;
    report.match_ms = alignment.grid_ms + alignment.match.cpu_ms + alignment.conflict_ms;
    report.conflict_regions = static_cast<std::uint32_t>(alignment.conflicts.regions.size());
  }
  flock_slam::FlockExchange reply;
  reply.kind = flock_slam::FlockExchange::REPLY;
  reply.from_agent = me;
  reply.to_agent = peer;
  reply.session = offer->session;
  if (alignment.accepted) {
    const flock::CellRegions conflicts = alignment.conflicts.cells();
    flock::MergeStats stats;
    owner_->change_map([&](flock::TbmGrid* map) {
      stats = flock::merge_maps(map, *peer_map, alignment.peer_map_in_this_map, config_.merge, conflicts);
    });
    const std::size_t offered = stats.cells_combined + stats.cells_added + stats.cells_excluded;
    report.excluded_fraction = offered ? static_cast<double>(stats.cells_excluded) / offered : 0.0;
    report.merge_ms = stats.cpu_ms;
    report.accepted = true;
    // tf between the two map frames, always from the smaller name's to the
    // greater's, so that the flock's frames form a tree whoever computes.
    const std::string peer_frame = offer->map.header.frame_id.empty() ? peer + "/map" : offer->map.header.frame_id;
    geometry_msgs::TransformStamped t;
    t.header.stamp = ros::Time::now();
    const bool me_parent = me < peer;
    t.header.frame_id = me_parent ? params_.map_frame : peer_frame;
    t.child_frame_id = me_parent ? peer_frame : params_.map_frame;
    t.transform = to_transform(me_parent ? alignment.peer_map_in_this_map : alignment.peer_map_in_this_map.inverse());
    static_tf_.sendTransform(t);
    // The peer merges this map as it was before: the same evidence both ways.
    reply.map = to_map_msg(*own.map, me, own.map_version, params_.map_frame, report.header.stamp);
    for (const map::CellBounds& box : conflicts.boxes) {
      reply.conflict_boxes.insert(reply.conflict_boxes.end(), {box.min_x, box.min_y, box.max_x, box.max_y});
    }
  }
  reply.report = report;
  report.bytes_sent = wire_bytes(reply);
  reply.report.bytes_sent = report.bytes_sent;
  exchange_pub_.publish(reply);

  // Weak or ambiguous: try again soon, while the two are still together.
  bool retry = false;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto it = sessions_.find(peer);
    if (it != sessions_.end() && !report.accepted &&
        (starts_with(report.reason, "weak") || starts_with(report.reason, "ambiguous"))) {
      const ros::WallTime next = ros::WallTime::now() + ros::WallDuration(params_.retry_period_s);
      retry = next <= it->second.first_attempt + ros::WallDuration(params_.retry_window_s) &&
              still_together(peer, it->second);
      if (retry) retries_.push_back({next, peer, me, "retry"});
    }
  }
  if (retry) report.reason += " (tried again in " + std::to_string(params_.retry_period_s).substr(0, 4) + " s)";
  report.exchange_ms = end_session(peer, report.accepted);
  publish_report(report);
}

void MultiAgentHandler::merge_reply(const flock_slam::FlockExchange::ConstPtr& reply) {
  const std::string& me = params_.agent_id;
  const std::string peer = reply->from_agent;
  const flock_slam::MergeReport& theirs = reply->report;
  flock_slam::MergeReport report = theirs;
  report.header.stamp = ros::Time::now();
  report.header.frame_id = params_.map_frame;
  report.agent_id = me;
  report.peer_id = peer;
  report.peer_map_version = reply->map.map_version;
  report.relative_pose = to_pose2d(from_pose2d(theirs.relative_pose).inverse());
  report.bytes_received = wire_bytes(*reply);
  report.bytes_sent = theirs.bytes_received;
  report.merge_ms = 0.0;
  report.accepted = false;
  if (!theirs.accepted) {
    report.reason = "not merged by '" + peer + "': " + theirs.reason;
  } else if (reply->conflict_boxes.size() % 4 != 0 || reply->conflict_boxes.size() > 4 * kMaxConflictBoxes) {
    report.reason = "bad data from '" + peer + "': " + std::to_string(reply->conflict_boxes.size()) +
                    " conflict box numbers (4 a box, at most " + std::to_string(kMaxConflictBoxes) + " boxes)";
  } else if (!(std::abs(theirs.relative_pose.x) < kMaxCoordinate_m && std::abs(theirs.relative_pose.y) < kMaxCoordinate_m &&
               std::isfinite(theirs.relative_pose.theta))) {
    report.reason = "bad data from '" + peer + "': its relative pose is not finite or beyond " +
                    std::to_string(static_cast<int>(kMaxCoordinate_m)) + " m";
  } else {
    try {
      const flock::TbmGrid peer_map = from_map_msg(reply->map, peer_limits_);
      flock::CellRegions conflicts;
      for (std::size_t i = 0; i < reply->conflict_boxes.size(); i += 4) {
        const auto& c = reply->conflict_boxes;
        if (c[i] > c[i + 2] || c[i + 1] > c[i + 3]) throw std::runtime_error("a conflict box with min > max");
        conflicts.boxes.push_back({c[i], c[i + 1], c[i + 2], c[i + 3]});
      }
      flock::MergeStats stats;
      const Pose2 peer_in_me = from_pose2d(report.relative_pose);
      owner_->change_map([&](flock::TbmGrid* map) {
        stats = flock::merge_maps(map, peer_map, peer_in_me, config_.merge, {}, conflicts);
      });
      const std::size_t offered = stats.cells_combined + stats.cells_added + stats.cells_excluded;
      report.excluded_fraction = offered ? static_cast<double>(stats.cells_excluded) / offered : 0.0;
      report.merge_ms = stats.cpu_ms;
      report.accepted = true;
      report.reason = "merged (relative pose by '" + peer + "')";
    } catch (const std::exception& error) {
      report.reason = std::string("bad data from '") + peer + "': " + error.what();
    }
  }
  report.exchange_ms = end_session(peer, report.accepted);
  publish_report(report);
}

double MultiAgentHandler::end_session(const std::string& peer, bool merged) {
  std::lock_guard<std::mutex> lock(mutex_);
  const ros::WallTime now = ros::WallTime::now();
  const auto session = sessions_.find(peer);
  const double exchange_ms = session == sessions_.end() ? 0.0 : (now - session->second.started).toSec() * 1e3;
  if (session != sessions_.end()) sessions_.erase(session);
  // Proximity waits: after a merge, or a series of attempts that has run
  // out of its window, cooldown_s; after a failed attempt, a retry period.
  const auto series = series_.find(peer);
  const bool spent = series == series_.end() || now - series->second.first >= ros::WallDuration(params_.retry_window_s);
  cooldown_until_[peer] = now + ros::WallDuration(merged || spent ? params_.cooldown_s : params_.retry_period_s);
  if (merged) series_.erase(peer);
  return exchange_ms;
}

bool MultiAgentHandler::still_together(const std::string& peer, const Session& session) const {
  if (session.origin == "proximity") {
    const auto it = proximity_.find(peer);
    return it != proximity_.end() && it->second.second &&
           ros::WallTime::now() - it->second.first <= ros::WallDuration(params_.proximity_fresh_s);
  }
  if (session.origin == "schedule") {
    for (const ScheduledMeeting& m : schedule_) {
      if ((m.agent_a == peer || m.agent_b == peer) && m.done && ros::Time::now() <= m.end) return true;
    }
    return false;
  }
  return true;  // told to meet: the window alone limits the retries
}

void MultiAgentHandler::publish_report(flock_slam::MergeReport report) {
  if (report.accepted) {
    ROS_INFO("flock: %s <- %s: %s (score %.3f, ambiguity %.3f, match %.0f ms, merge %.0f ms, exchange %.0f ms, %.0f%% "
             "excluded, %.2f MB in, %.2f MB out)",
             report.agent_id.c_str(), report.peer_id.c_str(), report.reason.c_str(), report.score, report.ambiguity,
             report.match_ms, report.merge_ms, report.exchange_ms, 100.0 * report.excluded_fraction, report.bytes_received / 1e6,
             report.bytes_sent / 1e6);
  } else {
    ROS_WARN("flock: %s <- %s: not merged: %s", report.agent_id.c_str(), report.peer_id.c_str(),
             report.reason.c_str());
  }
  report_pub_.publish(report);
}

void MultiAgentHandler::tick(const ros::WallTimerEvent&) {
  const ros::WallTime now = ros::WallTime::now();
  const ros::Time ros_now = ros::Time::now();
  std::vector<flock_slam::MergeReport> abandoned;
  std::vector<PendingRetry> due;
  std::vector<ScheduledMeeting> meetings;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (auto it = sessions_.begin(); it != sessions_.end();) {
      if (it->second.busy || now < it->second.deadline) {
        ++it;
        continue;
      }
      flock_slam::MergeReport r;
      r.header.stamp = ros_now;
      r.header.frame_id = params_.map_frame;
      r.agent_id = params_.agent_id;
      r.peer_id = it->first;
      r.reason = "no " + std::string(it->second.computing ? "offer" : "reply") + " from '" + it->first + "' within " +
                 std::to_string(params_.exchange_timeout_s).substr(0, 4) + " s (" + it->second.source +
                 " rendezvous): exchange abandoned";
      r.exchange_ms = (now - it->second.started).toSec() * 1e3;
      abandoned.push_back(r);
      cooldown_until_[it->first] = now + ros::WallDuration(params_.cooldown_s);  // a silent peer: not at once again
      if (!it->second.computing) given_up_[it->first] = it->second.id;
      it = sessions_.erase(it);
    }
    for (auto it = retries_.begin(); it != retries_.end();) {
      if (now >= it->at) {
        due.push_back(*it);
        it = retries_.erase(it);
      } else {
        ++it;
      }
    }
    // The schedule's meetings, at the bag time of the closest approach; the
    // agent that computes announces them.
    if (!ros_now.isZero()) {
      for (ScheduledMeeting& m : schedule_) {
        if (m.done || ros_now < m.at) continue;
        m.done = true;
        // The computing agent announces; a meeting already over (a node
        // started late, a bag played from further on) is skipped.
        if (params_.agent_id == std::max(m.agent_a, m.agent_b) && ros_now <= m.end + ros::Duration(1.0)) {
          meetings.push_back(m);
        }
      }
    }
  }
  for (const flock_slam::MergeReport& r : abandoned) publish_report(r);
  for (const PendingRetry& r : due) announce(r.agent_a, r.agent_b, r.source, std::numeric_limits<double>::quiet_NaN());
  for (const ScheduledMeeting& m : meetings) {
    announce(m.agent_a, m.agent_b, "schedule", std::numeric_limits<double>::quiet_NaN());
  }
}

}  // namespace flock_slam::ros_bridge
