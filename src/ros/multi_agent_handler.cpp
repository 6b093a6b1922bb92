#include "flock_slam/ros/multi_agent_handler.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "flock_slam/ros/conversions.h"

namespace flock_slam::ros_bridge {

MultiAgentHandler::MultiAgentHandler(ros::NodeHandle nh, ros::NodeHandle private_nh, FlockNodeParams params,
                                     FlockMapOwner* owner, double cell_size_m)
    : nh_(nh), private_nh_(private_nh), params_(std::move(params)), owner_(owner),
      exchange_(params_.agent_id, params_.flock.protocol, params_.schedule) {
  peer_limits_.resolution_m = cell_size_m;
  peer_limits_.max_bytes = static_cast<std::size_t>(params_.max_peer_map_mb * (1u << 20));
  exchange_pub_ = nh_.advertise<flock_slam::FlockExchange>(params_.exchange_topic, 20);
  rendezvous_pub_ = nh_.advertise<flock_slam::Rendezvous>(params_.rendezvous_topic, 20);
  report_pub_ = nh_.advertise<flock_slam::MergeReport>(params_.reports_topic, 50);
  presence_pub_ = nh_.advertise<flock_slam::Presence>(params_.presence_topic, 10);
  exchange_sub_ = nh_.subscribe(params_.exchange_topic, 20, &MultiAgentHandler::on_exchange, this);
  rendezvous_sub_ = nh_.subscribe(params_.rendezvous_topic, 20, &MultiAgentHandler::on_rendezvous, this);
  proximity_sub_ = nh_.subscribe("proximity", 20, &MultiAgentHandler::on_proximity, this);
  meet_srv_ = private_nh_.advertiseService("meet", &MultiAgentHandler::meet, this);
  timer_ = nh_.createWallTimer(ros::WallDuration(params_.flock.protocol.tick_period_s),
                               [this](const ros::WallTimerEvent&) { tick(); });
  presence_timer_ = nh_.createWallTimer(ros::WallDuration(params_.presence_period_s),
                                        [this](const ros::WallTimerEvent&) { publish_presence(); });
  if (params_.flock.place_recognition) {
    places_.emplace(params_.agent_id, params_.flock.places);
    ROS_INFO("flock: %s: place recognition on: a place every %.1f m driven, at most %.0f comparisons and %.1f "
             "verifications a minute", params_.agent_id.c_str(), params_.flock.places.spacing_m,
             params_.flock.places.max_comparisons_per_min, params_.flock.places.max_verifications_per_min);
  }
  worker_ = std::thread(&MultiAgentHandler::work, this);  // last: nothing after it may throw
  ROS_INFO("flock: agent '%s' (map frame %s) on %s, %s; proximity on %s (<= %.1f m or >= %.0f dBm)%s",
           params_.agent_id.c_str(), params_.map_frame.c_str(), params_.rendezvous_topic.c_str(),
           params_.exchange_topic.c_str(), proximity_sub_.getTopic().c_str(),
           params_.flock.protocol.proximity_max_distance_m, params_.flock.protocol.proximity_min_signal_dbm,
           params_.rendezvous_file.empty() ? "" : ", with the schedule of ~flock/rendezvous_file");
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

flock::Instant MultiAgentHandler::now() const { return {ros::WallTime::now().toSec(), scan_stamp_s_.load()}; }

void MultiAgentHandler::scan_processed(double stamp_s) {
  scan_stamp_s_.store(stamp_s);
  tick();
  // The comparisons and verifications after every scan, as flock offline
  // (on the worker: one step queued at a time).
  if (places_ && !place_step_pending_.exchange(true)) post([this] { place_step(); });
}

void MultiAgentHandler::publish_presence() {
  presence_pub_.publish(presence_msg(owner_, params_));
  // As often, the tfs between map frames follow the layers' refined
  // relations: on the worker, which sends every static tf (one refresh
  // queued at a time: a worker busy with a meeting does not pile them up).
  if (!refresh_pending_.exchange(true)) post([this] { refresh_map_tfs(); });
}

void MultiAgentHandler::refresh_map_tfs() {
  refresh_pending_.store(false);
  for (auto& [peer, published] : map_tfs_) {
    geometry::Pose2 relation;
    if (!owner_->layer_relation(peer, &relation)) continue;
    std::optional<geometry_msgs::TransformStamped> t;
    try {
      t = refined_map_tf(published, params_.map_frame, relation, ros::Time::now());
    } catch (const std::exception& error) {  // a tf of other frames: left as it was sent
      ROS_ERROR("flock: %s", error.what());
      continue;
    }
    if (!t) continue;
    const geometry::Pose2 moved = to_pose2(published.transform).between(to_pose2(t->transform));
    ROS_DEBUG("flock: tf %s -> %s follows the refined relation with '%s' (moved %.3f m, %.4f rad)",
              t->header.frame_id.c_str(), t->child_frame_id.c_str(), peer.c_str(), moved.translation_norm(),
              moved.theta());
    published = *t;
    static_tf_.sendTransform(published);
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
    job();  // guarded: a step that throws reports and ends its session
  }
}

void MultiAgentHandler::perform(const std::vector<flock::Action>& actions, const flock_slam::FlockExchange::ConstPtr& msg,
                                double meeting_stamp_s) {
  for (const flock::Action& a : actions) {
    switch (a.kind) {
      case flock::Action::Kind::kAnnounce:
        rendezvous_pub_.publish(rendezvous_msg(a, scan_stamp_s_.load()));
        break;
      case flock::Action::Kind::kSendOffer:
        ROS_INFO("flock: %s: rendezvous with '%s' (%s): sending the offer", params_.agent_id.c_str(), a.peer.c_str(),
                 flock::to_string(a.source));
        post([this, a, meeting_stamp_s] {
          guarded(a.peer, [&] {
            // The map offered has reached the meeting (flock offline: one clock, every map has).
            const ros::WallTime give_up = ros::WallTime::now() + ros::WallDuration(exchange_.config().offer_wait_s);
            while (scan_stamp_s_.load() < meeting_stamp_s - flock::kStampTolerance_s && ros::WallTime::now() < give_up) {
              ros::WallDuration(0.002).sleep();
            }
            send_offer(a.peer, a.session);
          });
        });
        break;
      case flock::Action::Kind::kCompute: {
        std::lock_guard<std::mutex> lock(mutex_);
        hold(a.peer, scan_stamp_s_.load());  // the map matched is the map merged into
        post([this, a, msg] { guarded(a.peer, [&] { compute(msg); }); });
      }
        break;
      case flock::Action::Kind::kMergeReply:
        post([this, a, msg] { guarded(a.peer, [&] { merge_reply(msg); }); });
        break;
      case flock::Action::Kind::kAbandoned:
        publish_report(abandoned_report(params_, a));
        break;
    }
  }
}

bool MultiAgentHandler::meet(flock_slam::Meet::Request& request, flock_slam::Meet::Response& response) {
  response.success = !request.peer_id.empty() && request.peer_id != params_.agent_id;
  if (!response.success) {
    response.message = "peer_id must name another agent (this one is '" + params_.agent_id + "')";
    return true;
  }
  perform(exchange_.command(request.peer_id));
  response.message = "rendezvous with '" + request.peer_id + "' announced; the outcome comes on " + params_.reports_topic;
  return true;
}

void MultiAgentHandler::on_proximity(const flock_slam::Proximity::ConstPtr& msg) {
  if (msg->peer_id.empty() || msg->peer_id == params_.agent_id) {
    ROS_WARN_THROTTLE(5.0, "flock: %s: proximity reading without a peer (or naming this agent): ignored",
                      params_.agent_id.c_str());
    return;
  }
  std::unique_lock<std::mutex> lock(mutex_);
  if (std::isfinite(msg->distance_m) && msg->distance_m >= 0.0) {
    // Kept for a few seconds: an attempt takes the one of its peer's scan
    // (answer_offer), which the offer brings a moment later.
    const double stamp = msg->header.stamp.isZero() ? ros::Time::now().toSec() : msg->header.stamp.toSec();
    std::vector<RangeReading>& kept = ranges_[msg->peer_id];
    if (!kept.empty() && stamp < kept.back().stamp_s) kept.clear();  // time went back (a replay restarted)
    kept.push_back({msg->distance_m, stamp});
    const double keep_s = std::max(3.0, 2.0 * params_.flock.relative_pose.range_max_age_s);
    const auto old = std::find_if(kept.begin(), kept.end(), [&](const RangeReading& r) { return r.stamp_s >= stamp - keep_s; });
    kept.erase(kept.begin(), old);
  }
  const auto actions = exchange_.on_proximity(msg->peer_id, msg->distance_m, msg->signal_dbm, now());
  lock.unlock();
  perform(actions);
}

void MultiAgentHandler::on_rendezvous(const flock_slam::Rendezvous::ConstPtr& msg) {
  if (msg->agent_a != params_.agent_id && msg->agent_b != params_.agent_id) return;
  const std::optional<flock::Source> source = flock::parse_source(msg->source);
  if (msg->agent_a == msg->agent_b || !source) {
    ROS_WARN("flock: %s: a rendezvous of '%s' and '%s' (source '%s') ignored: %s", params_.agent_id.c_str(),
             msg->agent_a.c_str(), msg->agent_b.c_str(), msg->source.c_str(),
             source ? "an agent with itself" : "unknown source");
    return;
  }
  std::unique_lock<std::mutex> lock(mutex_);
  const auto actions = exchange_.on_rendezvous(msg->agent_a, msg->agent_b, *source, now());
  lock.unlock();
  perform(actions, nullptr, msg->stamp.toSec());
}

void MultiAgentHandler::on_exchange(const flock_slam::FlockExchange::ConstPtr& msg) {
  if (msg->from_agent == params_.agent_id) return;
  if (msg->kind >= flock_slam::FlockExchange::PLACE && msg->kind <= flock_slam::FlockExchange::PLACE_REPLY) {
    if (msg->kind == flock_slam::FlockExchange::PLACE || msg->to_agent == params_.agent_id) on_place_message(msg);
    return;
  }
  if (msg->to_agent != params_.agent_id) return;
  const bool offer = msg->kind == flock_slam::FlockExchange::OFFER;
  if (!offer && msg->kind != flock_slam::FlockExchange::REPLY) {
    ROS_WARN_THROTTLE(5.0, "flock: %s: an exchange message of unknown kind %u from '%s' ignored",
                      params_.agent_id.c_str(), msg->kind, msg->from_agent.c_str());
    return;
  }
  std::unique_lock<std::mutex> lock(mutex_);
  const auto actions = offer ? exchange_.on_offer(msg->from_agent, msg->session, now())
                             : exchange_.on_reply(msg->from_agent, msg->session, now());
  lock.unlock();
  perform(actions, msg);
}

void MultiAgentHandler::hold(const std::string& peer, double stamp_s) {
  const double wall = ros::WallTime::now().toSec();
  if (std::isfinite(stamp_s)) {
    holds_[peer] = {stamp_s, wall + exchange_.config().hold_max_s};  // each exchange holds at most hold_max_s
  } else {
    holds_.erase(peer);
  }
  double stamp = std::numeric_limits<double>::infinity(), until = stamp;
  for (const auto& [who, h] : holds_) {
    if (h.second > wall) stamp = std::min(stamp, h.first), until = std::min(until, h.second);
  }
  owner_->hold_scans_after(std::isfinite(stamp) ? stamp : std::numeric_limits<double>::quiet_NaN(), until - wall);
}

void MultiAgentHandler::tick() {
  std::unique_lock<std::mutex> lock(mutex_);
  const auto actions = exchange_.tick(now());
  for (const flock::Action& a : actions) {
    if (a.kind == flock::Action::Kind::kAbandoned) hold(a.peer, std::numeric_limits<double>::quiet_NaN());
  }
  lock.unlock();
  perform(actions);
}

void MultiAgentHandler::send_offer(const std::string& peer, std::uint32_t session) {
  const flock_slam::FlockExchange offer = make_offer(owner_, params_, peer, session);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    exchange_.offer_sent(peer, session, now());
    hold(peer, scan_stamp_s_.load());  // the reply merges into the map offered
  }
  exchange_pub_.publish(offer);
}

void MultiAgentHandler::guarded(const std::string& peer, const std::function<void()>& step) {
  try {
    step();
  } catch (const std::exception& error) {
    // The session must end, or the peer would be shut out for good.
    flock_slam::MergeReport report = blank_report(peer);
    report.reason = std::string("exchange failed here: ") + error.what();
    finish(peer, flock::Outcome::kFailed, &report);
    publish_report(report);
  }
}

flock_slam::MergeReport MultiAgentHandler::blank_report(const std::string& peer) const {
  return ros_bridge::blank_report(params_, peer);
}

void MultiAgentHandler::finish(const std::string& peer, flock::Outcome outcome, flock_slam::MergeReport* report) {
  std::lock_guard<std::mutex> lock(mutex_);
  const flock::Finished f = exchange_.finished(peer, outcome, now());
  hold(peer, std::numeric_limits<double>::quiet_NaN());
  report->exchange_ms = f.elapsed_s * 1e3;
  if (f.retry) report->reason += " (tried again in " + std::to_string(exchange_.config().retry_period_s).substr(0, 4) + " s)";
}

void MultiAgentHandler::compute(const flock_slam::FlockExchange::ConstPtr& offer) {
  // Its memory of the earlier attempts with this peer: copied out and back
  // under the lock; computes run one at a time on the worker thread, so no
  // update is lost between the two.
  flock::PeerHypotheses memory;
  std::vector<RangeReading> readings;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    memory = hypotheses_[offer->from_agent];
    const auto r = ranges_.find(offer->from_agent);
    if (r != ranges_.end()) readings = r->second;
  }
  Answer answer = answer_offer(*offer, owner_, params_, peer_limits_, &memory, &readings);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    hypotheses_[offer->from_agent] = std::move(memory);
  }
  if (answer.tf) {
    static_tf_.sendTransform(*answer.tf);
    map_tfs_[offer->from_agent] = *answer.tf;
  }
  if (answer.outcome == flock::Outcome::kMerged) {
    std::lock_guard<std::mutex> lock(places_mutex_);
    merged_peers_.insert(offer->from_agent);
  }
  exchange_pub_.publish(answer.reply);
  finish(offer->from_agent, answer.outcome, &answer.report);
  publish_report(answer.report);
}

void MultiAgentHandler::merge_reply(const flock_slam::FlockExchange::ConstPtr& reply) {
  Answer answer = take_reply(*reply, owner_, params_, peer_limits_);
  if (answer.outcome == flock::Outcome::kMerged) {
    std::lock_guard<std::mutex> lock(places_mutex_);
    merged_peers_.insert(reply->from_agent);
  }
  finish(reply->from_agent, answer.outcome, &answer.report);
  publish_report(answer.report);
}

void MultiAgentHandler::publish_report(flock_slam::MergeReport report) {
  if (places_) {
    std::lock_guard<std::mutex> lock(places_mutex_);
    const flock::PlaceRecognizer::Counts& c = places_->counts();
    report.places_described = static_cast<std::uint32_t>(c.described);
    report.place_bytes_sent = c.descriptor_bytes;
    report.places_heard = static_cast<std::uint32_t>(c.heard);
    report.place_comparisons = static_cast<std::uint64_t>(c.comparisons);
    report.place_candidates = static_cast<std::uint32_t>(c.candidates);
    report.place_verifications = static_cast<std::uint32_t>(c.verifications);
    report.place_request_bytes = c.request_bytes;
  }
  log_report(report);
  report_pub_.publish(report);
}

// ---- place recognition ------------------------------------------------------

void MultiAgentHandler::scan_observed(const flock::TbmGrid& map, const geometry::LaserScan& scan,
                                      const sensor_msgs::LaserScan::ConstPtr& msg, const geometry::Pose2& mount,
                                      const geometry::Pose2& pose) {
  if (!places_) return;
  flock_slam::FlockExchange out;
  {
    std::lock_guard<std::mutex> lock(places_mutex_);
    const flock::PlaceDescriptor* d = places_->observe(map, scan.stamp_ns, pose);
    if (!d) return;
    place_scans_.push_back({msg, mount});
    // Sent while some agent may still want it: none heard of yet, or one not
    // merged with (flock offline: to every agent not merged with).
    const bool wanted = place_peers_.empty() || std::any_of(place_peers_.begin(), place_peers_.end(),
                                                            [this](const std::string& p) { return !merged_with(p); });
    if (!wanted) return;
    out = place_msg(*d, params_.agent_id);
    places_->counts().descriptor_bytes += d->encoded_bytes();  // one broadcast, whoever hears it
  }
  exchange_pub_.publish(out);
}

void MultiAgentHandler::map_reset() {
  std::lock_guard<std::mutex> lock(places_mutex_);
  if (places_) places_.emplace(params_.agent_id, params_.flock.places);
  place_scans_.clear();
  place_requests_.clear();
  merged_peers_.clear();
}

bool MultiAgentHandler::merged_with(const std::string& peer) const { return merged_peers_.count(peer) > 0; }

void MultiAgentHandler::on_place_message(const flock_slam::FlockExchange::ConstPtr& msg) {
  if (!places_) {
    ROS_WARN_THROTTLE(10.0, "flock: %s: a place message from '%s' ignored: place recognition is off here "
                      "(flock.yaml places.enabled, ~flock/place_recognition)", params_.agent_id.c_str(),
                      msg->from_agent.c_str());
    return;
  }
  switch (msg->kind) {
    case flock_slam::FlockExchange::PLACE: {
      flock::PlaceDescriptor d;
      try {
        d = decode_place(*msg, 4 * static_cast<std::size_t>(params_.flock.places.orb_features));
      } catch (const std::exception& error) {
        ROS_WARN_THROTTLE(5.0, "flock: %s: a bad place from '%s' ignored: %s", params_.agent_id.c_str(),
                          msg->from_agent.c_str(), error.what());
        return;
      }
      std::lock_guard<std::mutex> lock(places_mutex_);
      place_peers_.insert(d.agent);
      if (merged_with(d.agent)) return;
      const double clock = scan_stamp_s_.load();
      places_->hear(std::move(d), std::isfinite(clock) ? clock : 0.0);
      return;
    }
    case flock_slam::FlockExchange::PLACE_VERIFIED:
      try {
        const flock::VerifiedPlace v = decode_verified(*msg);
        std::lock_guard<std::mutex> lock(places_mutex_);
        places_->told(msg->from_agent, v);
      } catch (const std::exception& error) {
        ROS_WARN("flock: %s: a bad verification from '%s' ignored: %s", params_.agent_id.c_str(),
                 msg->from_agent.c_str(), error.what());
      }
      return;
    case flock_slam::FlockExchange::PLACE_REQUEST:
      post([this, msg] { answer_place_request(msg); });
      return;
    case flock_slam::FlockExchange::PLACE_OFFER:
      post([this, msg] { verify_place(msg); });
      return;
    case flock_slam::FlockExchange::PLACE_REPLY:
      post([this, msg] { merge_place_reply(msg); });
      return;
  }
}

void MultiAgentHandler::place_step() {
  place_step_pending_.store(false);
  const double clock = scan_stamp_s_.load();
  if (!std::isfinite(clock)) return;
  flock_slam::FlockExchange request;
  const auto merged = [this](const std::string& peer) { return merged_with(peer); };
  // A few comparisons at a time (~0.5 ms each here): the SLAM thread, which
  // takes this lock to describe a place, never waits behind a minute's worth.
  constexpr long kComparisonsAtOnce = 16;
  for (bool more = true; more;) {
    std::lock_guard<std::mutex> lock(places_mutex_);
    more = places_->compare(clock, merged, kComparisonsAtOnce);
  }
  {
    std::lock_guard<std::mutex> lock(places_mutex_);
    // A peer that never answers a request holds nothing up: forgotten after exchange_timeout_s.
    const double wall = ros::WallTime::now().toSec();
    for (auto r = place_requests_.begin(); r != place_requests_.end();) {
      if (wall - r->second.sent_wall_s <= params_.flock.protocol.exchange_timeout_s) {
        ++r;
        continue;
      }
      ROS_WARN("flock: %s: no answer from '%s' to its place #%d's request within %.1f s: dropped",
               params_.agent_id.c_str(), r->second.candidate.peer.c_str(), r->second.candidate.peer_place,
               params_.flock.protocol.exchange_timeout_s);
      r = place_requests_.erase(r);
    }
    const std::optional<flock::PlaceRecognizer::Candidate> k = places_->next_verification(clock, merged);
    if (!k) return;
    request.kind = flock_slam::FlockExchange::PLACE_REQUEST;
    request.from_agent = params_.agent_id;
    request.to_agent = k->peer;
    request.session = ++place_session_;
    request.place_id = k->peer_place;
    request.other_place = k->own_place;
    place_requests_[request.session] = {*k, wall};
    ROS_INFO("flock: %s: place %s#%d -> %s#%d (%d of %d matches agree): asking for its map", params_.agent_id.c_str(),
             k->peer.c_str(), k->peer_place, params_.agent_id.c_str(), k->own_place, k->match.inliers, k->match.matches);
  }
  exchange_pub_.publish(request);
}

void MultiAgentHandler::answer_place_request(const flock_slam::FlockExchange::ConstPtr& msg) {
  flock_slam::FlockExchange offer;
  offer.kind = flock_slam::FlockExchange::PLACE_OFFER;
  offer.from_agent = params_.agent_id;
  offer.to_agent = msg->from_agent;
  offer.session = msg->session;
  offer.place_id = msg->place_id;
  OwnPlaceScan scan;
  geometry::StampNs stamp = 0;
  geometry::Pose2 at;
  {
    std::lock_guard<std::mutex> lock(places_mutex_);
    if (msg->place_id < 0 || static_cast<std::size_t>(msg->place_id) >= place_scans_.size()) {
      offer.note = "no place #" + std::to_string(msg->place_id) + " here";
    } else {
      scan = place_scans_[static_cast<std::size_t>(msg->place_id)];
      stamp = places_->own_stamp(msg->place_id);
      at = places_->own()[static_cast<std::size_t>(msg->place_id)].pose;
    }
  }
  FlockMapOwner::Snapshot own;
  if (offer.note.empty() && !owner_->snapshot(&own, msg->from_agent)) offer.note = "no map yet";
  if (offer.note.empty()) {
    // The place where it is now: after the last optimisation (as flock offline).
    owner_->optimised_pose(stamp, &at);
    offer.map = to_map_msg(own.to_send(), params_.agent_id, own.map_version, params_.map_frame, scan.msg->header.stamp);
    offer.scan.agent_id = params_.agent_id;
    offer.scan.seq = own.map_version;
    offer.scan.scan = *scan.msg;
    offer.scan.pose = to_pose2d(at);
    offer.scan.mount = to_pose2d(scan.mount);
  }
  exchange_pub_.publish(offer);
}

void MultiAgentHandler::verify_place(const flock_slam::FlockExchange::ConstPtr& offer) {
  const std::string peer = offer->from_agent;
  Request request;
  geometry::StampNs own_stamp = 0;
  geometry::Pose2 own_at;
  {
    std::lock_guard<std::mutex> lock(places_mutex_);
    const auto r = place_requests_.find(offer->session);
    if (r == place_requests_.end() || r->second.candidate.peer != peer ||
        r->second.candidate.peer_place != offer->place_id) {
      ROS_WARN("flock: %s: a place offer from '%s' that answers no request here (late, or not asked): ignored",
               params_.agent_id.c_str(), peer.c_str());
      return;
    }
    request = r->second;
    place_requests_.erase(r);
    const flock::PlaceRecognizer::Candidate& k = request.candidate;
    own_stamp = places_->own_stamp(k.own_place);
    own_at = places_->own()[static_cast<std::size_t>(k.own_place)].pose;
    places_->counts().request_bytes += message_bytes(*offer);
  }
  const flock::PlaceRecognizer::Candidate& k = request.candidate;
  flock_slam::MergeReport report = blank_report(peer);
  report.peer_map_version = offer->map.map_version;
  report.bytes_received = message_bytes(*offer);
  report.exchange_ms = (ros::WallTime::now().toSec() - request.sent_wall_s) * 1e3;  // the request's round trip
  char head[160];
  std::snprintf(head, sizeof(head), "place %s#%d -> %s#%d (%d of %d matches agree): ", peer.c_str(), k.peer_place,
                params_.agent_id.c_str(), k.own_place, k.match.inliers, k.match.matches);
  std::optional<PeerOffer> theirs;
  FlockMapOwner::Snapshot own;
  if (!offer->note.empty()) {
    report.reason = head + std::string("peer sent no map: ") + offer->note;
  } else if (!owner_->snapshot(&own, peer)) {
    report.reason = head + std::string("no map yet here");
  } else {
    try {
      theirs.emplace(decode_offer(*offer, peer_limits_));
    } catch (const std::exception& error) {
      report.reason = head + std::string("bad data from '") + peer + "': " + error.what();
    }
  }
  if (!theirs) {
    publish_report(report);
    return;
  }
  owner_->optimised_pose(own_stamp, &own_at);
  // The search on the worker, outside the lock; the judgement (and the
  // recognizer's state) under it.
  flock::Alignment found =
      flock::PlaceRecognizer::search(k, *own.map, theirs->map, theirs->scan, theirs->pose, params_.flock);
  flock::PlaceRecognizer::Verdict v;
  {
    std::lock_guard<std::mutex> lock(places_mutex_);
    v = places_->judge(k, std::move(found), theirs->pose, own_at);
  }
  if (v.verified) exchange_pub_.publish(verified_msg(*v.verified, params_.agent_id, peer));
  const flock::Alignment& alignment = v.alignment;
  fill_report(alignment, &report);
  report.reason = head + alignment.reason;
  if (alignment.accepted) {
    flock_slam::FlockExchange reply;
    reply.kind = flock_slam::FlockExchange::PLACE_REPLY;
    reply.from_agent = params_.agent_id;
    reply.to_agent = peer;
    reply.session = offer->session;
    // (The search always detects conflicts; a merge leaves them out only with conflicts.enabled, as offline.)
    const geometry_msgs::TransformStamped t = merge_accepted(
        peer, offer->map.header.frame_id, theirs->map, alignment.peer_map_in_this_map,
        params_.flock.detect_conflicts ? alignment.conflicts.cells() : flock::CellRegions(), own, owner_, params_,
        &report, &reply);
    static_tf_.sendTransform(t);
    map_tfs_[peer] = t;
    {
      std::lock_guard<std::mutex> lock(places_mutex_);
      merged_peers_.insert(peer);
    }
    reply.report = report;
    report.bytes_sent = reply.report.bytes_sent = message_bytes(reply);
    exchange_pub_.publish(reply);
  }
  publish_report(report);
}

void MultiAgentHandler::merge_place_reply(const flock_slam::FlockExchange::ConstPtr& reply) {
  Answer answer = take_reply(*reply, owner_, params_, peer_limits_);
  if (answer.outcome == flock::Outcome::kMerged) {
    std::lock_guard<std::mutex> lock(places_mutex_);
    merged_peers_.insert(reply->from_agent);
  }
  answer.report.reason = "place: " + answer.report.reason;
  publish_report(answer.report);
}

}  // namespace flock_slam::ros_bridge
