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
  if (msg->to_agent != params_.agent_id || msg->from_agent == params_.agent_id) return;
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
  exchange_pub_.publish(answer.reply);
  finish(offer->from_agent, answer.outcome, &answer.report);
  publish_report(answer.report);
}

void MultiAgentHandler::merge_reply(const flock_slam::FlockExchange::ConstPtr& reply) {
  Answer answer = take_reply(*reply, owner_, params_, peer_limits_);
  finish(reply->from_agent, answer.outcome, &answer.report);
  publish_report(answer.report);
}

void MultiAgentHandler::publish_report(flock_slam::MergeReport report) {
  log_report(report);
  report_pub_.publish(report);
}

}  // namespace flock_slam::ros_bridge
