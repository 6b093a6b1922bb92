#include "flock_slam/ros/dds_link.h"

#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/publisher/qos/DataWriterQos.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/subscriber/qos/DataReaderQos.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>
#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>
#include <fastrtps/utils/IPLocator.h>
#include <openssl/pem.h>
#include <openssl/x509.h>
#include <sys/stat.h>

#include <chrono>
#include <cstdio>
#include <memory>
#include <random>
#include <stdexcept>

#include "FlockWirePubSubTypes.h"
#include "flock_slam/ros/param_reader.h"

namespace flock_slam::ros_bridge {

namespace fdds = eprosima::fastdds::dds;
using eprosima::fastrtps::rtps::IPLocator;
using eprosima::fastrtps::rtps::Locator_t;

int discovery_port(int domain, int index) { return 7400 + 250 * domain + 10 + 2 * index; }

DdsLinkParams read_dds_link_params(const ros::NodeHandle& pnh) {
  DdsLinkParams p;
  ParamReader r(pnh);
  r.param("agent_id", &p.agent_id);
  r.param("domain_id", &p.domain_id);
  r.param("address", &p.address);
  r.param("participant_index", &p.participant_index);
  r.param("peers", &p.peers);
  r.param("peer_indices", &p.peer_indices);
  r.param("max_message_bytes", &p.max_message_bytes);
  r.param("max_payload_mb", &p.max_payload_mb);
  r.param("presence_timeout_s", &p.presence_timeout_s);
  r.param("rendezvous_topic", &p.rendezvous_topic);
  r.param("exchange_topic", &p.exchange_topic);
  r.param("reports_topic", &p.reports_topic);
  r.param("presence_topic", &p.presence_topic);
  std::string security = p.security ? "on" : "off";
  r.param("security", &security);
  r.param("security_dir", &p.security_dir);
  r.refuse_unknown();
  if (security != "on" && security != "off") throw std::runtime_error("~security must be \"on\" or \"off\", not '" + security + "'");
  p.security = security == "on";
  if (p.security && p.security_dir.empty()) {
    throw std::runtime_error("~security_dir is required: the robot's flock folder (./flock keys add DIR " + p.agent_id +
                             " writes DIR/robots/" + p.agent_id + "); security: off runs unauthenticated and unencrypted");
  }
  if (p.agent_id.empty()) throw std::runtime_error("~agent_id is required (this robot's name in the flock)");
  if (p.domain_id < 0 || p.domain_id > 232) throw std::runtime_error("~domain_id must be in 0 .. 232");
  if (p.participant_index < 0 || p.participant_index > 119) throw std::runtime_error("~participant_index must be in 0 .. 119");
  if (p.peer_indices < 1 || p.peer_indices > 120) throw std::runtime_error("~peer_indices must be in 1 .. 120");
  if (p.max_message_bytes < 576 || p.max_message_bytes > 65500) throw std::runtime_error("~max_message_bytes must be in 576 .. 65500");
  if (!(p.max_payload_mb > 0.0) || p.max_payload_mb > 4000.0) throw std::runtime_error("~max_payload_mb must be in (0, 4000]");
  if (!(p.presence_timeout_s > 0.0)) throw std::runtime_error("~presence_timeout_s must be positive");
  Locator_t probe;
  if (!IPLocator::setIPv4(probe, p.address)) throw std::runtime_error("~address '" + p.address + "' is not an IPv4 address");
  if (p.peers.empty()) throw std::runtime_error("~peers must list at least one address (discovery is unicast only)");
  if (p.security) {
    const std::string robot = certificate_robot(p.security_dir);
    if (robot != p.agent_id) {
      throw std::runtime_error("~security_dir " + p.security_dir + " holds the certificate of '" + robot + "', not of '" +
                               p.agent_id + "': the flock would refuse everything this robot sends");
    }
  }
  return p;
}

const char* const kSecurityFiles[6] = {"identity_ca.pem", "permissions_ca.pem", "governance.p7s",
                                       "cert.pem",        "key.pem",            "permissions.p7s"};

std::string certificate_robot(const std::string& dir) {
  // Fast DDS reads the files by URI (file://...), relative to whatever directory the node runs in.
  if (dir.empty() || dir[0] != '/') throw std::runtime_error("~security_dir must be an absolute path, not '" + dir + "'");
  for (const char* name : kSecurityFiles) {
    const std::string path = dir + "/" + name;
    struct stat st {};
    if (::stat(path.c_str(), &st) != 0 || !S_ISREG(st.st_mode)) {
      throw std::runtime_error("~security_dir: " + path + " is missing (a robot's folder from ./flock keys add has six files)");
    }
    if (std::string(name) == "key.pem" && (st.st_mode & 077) != 0) {
      throw std::runtime_error("~security_dir: " + path + " is readable by others (chmod 600 it)");
    }
  }
  const std::string cert_path = dir + "/cert.pem";
  std::unique_ptr<FILE, int (*)(FILE*)> file(std::fopen(cert_path.c_str(), "r"), &std::fclose);
  if (!file) throw std::runtime_error("~security_dir: cannot read " + cert_path);
  std::unique_ptr<X509, void (*)(X509*)> cert(PEM_read_X509(file.get(), nullptr, nullptr, nullptr), &X509_free);
  if (!cert) throw std::runtime_error("~security_dir: " + cert_path + " is not a PEM certificate");
  char cn[256] = {0};
  if (X509_NAME_get_text_by_NID(X509_get_subject_name(cert.get()), NID_commonName, cn, sizeof(cn)) <= 0) {
    throw std::runtime_error("~security_dir: " + cert_path + " has no CN in its subject");
  }
  return cn;
}

namespace {

std::vector<Locator_t> peer_locators(const DdsLinkParams& p) {
  std::vector<Locator_t> out;
  for (const std::string& peer : p.peers) {
    const std::string::size_type colon = peer.find(':');
    const std::string host = peer.substr(0, colon);
    Locator_t locator;
    if (!IPLocator::setIPv4(locator, host)) throw std::runtime_error("~peers: '" + peer + "' is not ip or ip:port");
    if (colon != std::string::npos) {
      int port = 0;
      try {
        port = std::stoi(peer.substr(colon + 1));
      } catch (const std::exception&) {
        port = 0;
      }
      if (port <= 0 || port > 65535) throw std::runtime_error("~peers: bad port in '" + peer + "'");
      locator.port = static_cast<std::uint32_t>(port);
      out.push_back(locator);
    } else {
      for (int i = 0; i < p.peer_indices; ++i) {
        locator.port = static_cast<std::uint32_t>(discovery_port(p.domain_id, i));
        out.push_back(locator);
      }
    }
  }
  return out;
}

}  // namespace

fdds::DomainParticipantQos participant_qos(const DdsLinkParams& params) {
  if (params.security && params.max_message_bytes < kSecureMinMessageBytes) {
    // Fast DDS sends each handshake message in one datagram, unfragmented.
    throw std::runtime_error("with security on, ~max_message_bytes must be at least " +
                             std::to_string(kSecureMinMessageBytes) + " (not " +
                             std::to_string(params.max_message_bytes) +
                             "): DDS Security's handshake (certificate, permissions, DH key, signature: ~5.2 kB) "
                             "travels in one datagram");
  }
  fdds::DomainParticipantQos pqos;
  pqos.name("flock_slam/" + params.agent_id);
  // Only UDP on ~address: no shared memory, no other interface, no multicast.
  pqos.transport().use_builtin_transports = false;
  auto udp = std::make_shared<eprosima::fastdds::rtps::UDPv4TransportDescriptor>();
  udp->interfaceWhiteList.push_back(params.address);
  udp->maxMessageSize = static_cast<std::uint32_t>(params.max_message_bytes);
  udp->sendBufferSize = udp->receiveBufferSize = 4u << 20;
  pqos.transport().user_transports.push_back(udp);
  Locator_t meta;
  IPLocator::setIPv4(meta, params.address);
  meta.port = static_cast<std::uint32_t>(discovery_port(params.domain_id, params.participant_index));
  // A unicast discovery locator of our own: Fast DDS then opens no multicast one.
  pqos.wire_protocol().builtin.metatrafficUnicastLocatorList.push_back(meta);
  Locator_t data = meta;
  data.port = meta.port + 1;
  pqos.wire_protocol().default_unicast_locator_list.push_back(data);
  for (const Locator_t& peer : peer_locators(params)) pqos.wire_protocol().builtin.initialPeersList.push_back(peer);
  pqos.wire_protocol().participant_id = params.participant_index;
  // A robot that vanishes is dropped by its peers within the lease.
  pqos.wire_protocol().builtin.discovery_config.leaseDuration = eprosima::fastrtps::Duration_t(10, 0);
  pqos.wire_protocol().builtin.discovery_config.leaseDuration_announcementperiod = eprosima::fastrtps::Duration_t(1, 0);
  if (params.security) {
    // DDS Security's builtin plugins with the robot's flock folder (./flock keys add).
    const std::string file = "file://" + params.security_dir + "/";
    auto& props = pqos.properties().properties();
    props.emplace_back("dds.sec.auth.plugin", "builtin.PKI-DH");
    props.emplace_back("dds.sec.auth.builtin.PKI-DH.identity_ca", file + "identity_ca.pem");
    props.emplace_back("dds.sec.auth.builtin.PKI-DH.identity_certificate", file + "cert.pem");
    props.emplace_back("dds.sec.auth.builtin.PKI-DH.private_key", file + "key.pem");
    props.emplace_back("dds.sec.access.plugin", "builtin.Access-Permissions");
    props.emplace_back("dds.sec.access.builtin.Access-Permissions.permissions_ca", file + "permissions_ca.pem");
    props.emplace_back("dds.sec.access.builtin.Access-Permissions.governance", file + "governance.p7s");
    props.emplace_back("dds.sec.access.builtin.Access-Permissions.permissions", file + "permissions.p7s");
    props.emplace_back("dds.sec.crypto.plugin", "builtin.AES-GCM-GMAC");
    props.emplace_back("dds.sec.crypto.keysize", "128");  // AES-128-GCM: a third cheaper than 256 where AES is software (a Pi 3)
  }
  return pqos;
}

// Reliable, keep-all (the flock's data: maps fragmented by DDS, resent until
// acknowledged), or best effort, keep-last (heartbeats).
fdds::DataWriterQos data_writer_qos(bool reliable) {
  fdds::DataWriterQos q = fdds::DATAWRITER_QOS_DEFAULT;
  q.endpoint().history_memory_policy = eprosima::fastrtps::rtps::PREALLOCATED_WITH_REALLOC_MEMORY_MODE;
  if (!reliable) {
    q.reliability().kind = fdds::BEST_EFFORT_RELIABILITY_QOS;
    q.history().kind = fdds::KEEP_LAST_HISTORY_QOS;
    q.history().depth = 1;
    return q;
  }
  q.reliability().kind = fdds::RELIABLE_RELIABILITY_QOS;
  q.reliability().max_blocking_time = eprosima::fastrtps::Duration_t(2, 0);
  q.history().kind = fdds::KEEP_ALL_HISTORY_QOS;
  q.resource_limits().max_samples = 64;
  q.resource_limits().allocated_samples = 4;
  q.publish_mode().kind = fdds::ASYNCHRONOUS_PUBLISH_MODE;  // a map's fragments go out off the ROS thread
  q.reliable_writer_qos().times.heartbeatPeriod = eprosima::fastrtps::Duration_t(0, 50000000);
  return q;
}

fdds::DataReaderQos data_reader_qos(bool reliable) {
  fdds::DataReaderQos q = fdds::DATAREADER_QOS_DEFAULT;
  q.endpoint().history_memory_policy = eprosima::fastrtps::rtps::PREALLOCATED_WITH_REALLOC_MEMORY_MODE;
  if (!reliable) {
    q.reliability().kind = fdds::BEST_EFFORT_RELIABILITY_QOS;
    q.history().kind = fdds::KEEP_LAST_HISTORY_QOS;
    q.history().depth = 8;
    return q;
  }
  q.reliability().kind = fdds::RELIABLE_RELIABILITY_QOS;
  q.history().kind = fdds::KEEP_ALL_HISTORY_QOS;
  q.resource_limits().max_samples = 64;
  q.resource_limits().allocated_samples = 4;
  return q;
}

void FlockParticipant::Discovery::on_publisher_discovery(fdds::DomainParticipant*,
                                                         eprosima::fastrtps::rtps::WriterDiscoveryInfo&& info) {
  using eprosima::fastrtps::rtps::WriterDiscoveryInfo;
  std::lock_guard<std::mutex> lock(mutex);
  // A removed writer keeps its entry: a sample of it still in flight is labelled, not held up a second.
  if (info.status == WriterDiscoveryInfo::REMOVED_WRITER) return;
  // A flock writer has one partition, its robot's name (a wildcard or several: no robot's).
  const auto names = info.info.m_qos.m_partition.getNames();
  std::string name = names.size() == 1 ? names.front() : std::string();
  if (name.find_first_of("*?[]") != std::string::npos) name.clear();
  partitions[info.info.guid()] = name;
  changed.notify_all();
}

void FlockParticipant::Discovery::onParticipantAuthentication(
    fdds::DomainParticipant*, eprosima::fastrtps::rtps::ParticipantAuthenticationInfo&& info) {
  if (info.status == eprosima::fastrtps::rtps::ParticipantAuthenticationInfo::UNAUTHORIZED_PARTICIPANT) {
    ++unauthenticated;
  }
}

std::string FlockParticipant::Discovery::writer_partition(const eprosima::fastrtps::rtps::GUID_t& writer) {
  std::unique_lock<std::mutex> lock(mutex);
  // Discovery reports a writer on another thread; in the rare case a sample overtakes the report, wait for it.
  changed.wait_for(lock, std::chrono::seconds(1), [&] { return partitions.count(writer) > 0; });
  const auto it = partitions.find(writer);
  return it == partitions.end() ? std::string() : it->second;
}

FlockParticipant::FlockParticipant(const DdsLinkParams& params, Handler on_data, Handler on_presence)
    : own_partition_(params.agent_id),
      on_data_(std::move(on_data)),
      on_presence_(std::move(on_presence)),
      type_(new flock_dds::EnvelopePubSubType()) {
  const int port = discovery_port(params.domain_id, params.participant_index);
  fdds::StatusMask discovery_only = fdds::StatusMask::none();
  participant_ = fdds::DomainParticipantFactory::get_instance()->create_participant(
      static_cast<fdds::DomainId_t>(params.domain_id), participant_qos(params), &discovery_, discovery_only);
  if (!participant_) {
    throw std::runtime_error("cannot create the DDS participant on " + params.address + ":" + std::to_string(port) +
                             (params.security ? " (port taken, or the flock folder " + params.security_dir +
                                                    " refused by DDS Security: see its log)"
                                              : " (port taken by another robot? give each a ~participant_index)"));
  }
  own_prefix_ = participant_->guid().guidPrefix;
  try {
    create_entities(params);
  } catch (...) {
    // The destructor does not run for a constructor that throws.
    participant_->delete_contained_entities();
    fdds::DomainParticipantFactory::get_instance()->delete_participant(participant_);
    throw;
  }
}

void FlockParticipant::create_entities(const DdsLinkParams& params) {
  type_.register_type(participant_);
  // Each robot writes in its own partition (with security, the only one its permissions allow) and reads all.
  fdds::PublisherQos pub_qos = fdds::PUBLISHER_QOS_DEFAULT;
  pub_qos.partition().push_back(params.agent_id.c_str());
  fdds::SubscriberQos sub_qos = fdds::SUBSCRIBER_QOS_DEFAULT;
  sub_qos.partition().push_back("*");
  fdds::Publisher* publisher = participant_->create_publisher(pub_qos);
  fdds::Subscriber* subscriber = participant_->create_subscriber(sub_qos);
  fdds::Topic* data = participant_->create_topic("flock/data", type_.get_type_name(), fdds::TOPIC_QOS_DEFAULT);
  if (!publisher || !subscriber || !data) throw std::runtime_error("cannot create the DDS topics");
  data_writer_ = publisher->create_datawriter(data, data_writer_qos(true));
  data_reader_ = subscriber->create_datareader(data, data_reader_qos(true), this);
  if (!data_writer_ || !data_reader_) {
    throw std::runtime_error("cannot create the DDS readers and writers" +
                             std::string(params.security ? " (do the permissions allow partition '" + params.agent_id + "'?)" : ""));
  }
  if (on_presence_) {
    fdds::Topic* presence = participant_->create_topic("flock/presence", type_.get_type_name(), fdds::TOPIC_QOS_DEFAULT);
    if (!presence) throw std::runtime_error("cannot create the DDS topics");
    presence_writer_ = publisher->create_datawriter(presence, data_writer_qos(false));
    presence_reader_ = subscriber->create_datareader(presence, data_reader_qos(false), this);
    if (!presence_writer_ || !presence_reader_) throw std::runtime_error("cannot create the DDS readers and writers");
  }
}

FlockParticipant::~FlockParticipant() {
  participant_->delete_contained_entities();  // the listener is called no more after this
  fdds::DomainParticipantFactory::get_instance()->delete_participant(participant_);
}

bool FlockParticipant::write(const flock_dds::Envelope& envelope, bool presence) {
  fdds::DataWriter* writer = presence ? presence_writer_ : data_writer_;
  if (!writer) return false;
  std::lock_guard<std::mutex> lock(write_mutex_);
  return writer->write(const_cast<flock_dds::Envelope*>(&envelope));
}

bool FlockParticipant::peer_matched() const {
  fdds::PublicationMatchedStatus pub;
  fdds::SubscriptionMatchedStatus sub;
  data_writer_->get_publication_matched_status(pub);
  data_reader_->get_subscription_matched_status(sub);
  // Our own reader and writer match each other: a peer makes it two.
  return pub.current_count >= 2 && sub.current_count >= 2;
}

void FlockParticipant::on_data_available(fdds::DataReader* reader) {
  const Handler& handle = reader == presence_reader_ ? on_presence_ : on_data_;
  flock_dds::Envelope envelope;
  fdds::SampleInfo info;
  while (reader->take_next_sample(&envelope, &info) == ReturnCode_t::RETCODE_OK) {
    if (!info.valid_data) continue;
    const auto& writer = info.sample_identity.writer_guid();
    try {
      handle(envelope, writer.guidPrefix == own_prefix_ ? own_partition_ : discovery_.writer_partition(writer));
    } catch (const std::exception& error) {
      // Fast DDS's thread must not see it: that sample is lost, the link goes on.
      std::fprintf(stderr, "flock_dds_link: an incoming envelope from '%s' failed: %s\n", envelope.sender().c_str(),
                   error.what());
    }
  }
}

DdsLink::DdsLink(ros::NodeHandle nh, ros::NodeHandle private_nh, DdsLinkParams params)
    : nh_(nh), private_nh_(private_nh), params_(std::move(params)) {
  limits_.max_payload_bytes = static_cast<std::size_t>(params_.max_payload_mb * (1u << 20));
  nonce_ = (static_cast<std::uint64_t>(std::random_device{}()) << 32) ^ std::random_device{}() ^
           static_cast<std::uint64_t>(ros::WallTime::now().toNSec());
  stats_.agent_id = params_.agent_id;

  const int port = discovery_port(params_.domain_id, params_.participant_index);
  rendezvous_pub_ = nh_.advertise<flock_slam::Rendezvous>(params_.rendezvous_topic, 50);
  exchange_pub_ = nh_.advertise<flock_slam::FlockExchange>(params_.exchange_topic, 20);
  reports_pub_ = nh_.advertise<flock_slam::MergeReport>(params_.reports_topic, 50);
  presence_pub_ = nh_.advertise<flock_slam::Presence>(params_.presence_topic, 20);
  stats_pub_ = private_nh_.advertise<flock_slam::LinkStats>("stats", 1, true);
  // After the publishers (what arrives is published at once), before the
  // subscribers (what they get is written to it).
  if (!params_.security) {
    ROS_WARN("flock_dds_link: security is off: no authentication, no access control, no encryption; anyone on %s's "
             "network who speaks the flock's IDL can read and inject maps (loopback tests only)", params_.address.c_str());
  }
  stats_.secure = params_.security;
  const auto in = [this](const flock_dds::Envelope& e, const std::string& writer_robot) { on_envelope(e, writer_robot); };
  dds_ = std::make_unique<FlockParticipant>(params_, in, in);
  rendezvous_sub_ = nh_.subscribe(params_.rendezvous_topic, 50, &DdsLink::on_rendezvous, this);
  exchange_sub_ = nh_.subscribe(params_.exchange_topic, 20, &DdsLink::on_exchange, this);
  reports_sub_ = nh_.subscribe(params_.reports_topic, 50, &DdsLink::on_report, this);
  presence_sub_ = nh_.subscribe(params_.presence_topic, 20, &DdsLink::on_presence, this);
  stats_timer_ = nh_.createWallTimer(ros::WallDuration(1.0), &DdsLink::publish_stats, this);
  std::string peers;
  for (const std::string& peer : params_.peers) peers += (peers.empty() ? "" : ", ") + peer;
  ROS_INFO("flock_dds_link: agent '%s' on DDS domain %d at %s:%d (unicast only), peers %s, security %s",
           params_.agent_id.c_str(), params_.domain_id, params_.address.c_str(), port, peers.c_str(),
           params_.security ? ("on (" + params_.security_dir + ")").c_str() : "OFF");
}

DdsLink::~DdsLink() {
  stats_timer_.stop();
  dds_.reset();  // the listener thread stops before the publishers go
}

void DdsLink::on_rendezvous(const ros::MessageEvent<flock_slam::Rendezvous const>& event) {
  forward(event, dds::Kind::kRendezvous, "");
}
void DdsLink::on_exchange(const ros::MessageEvent<flock_slam::FlockExchange const>& event) {
  forward(event, dds::Kind::kExchange, event.getConstMessage()->to_agent);
}
void DdsLink::on_report(const ros::MessageEvent<flock_slam::MergeReport const>& event) {
  forward(event, dds::Kind::kMergeReport, "");
}
void DdsLink::on_presence(const ros::MessageEvent<flock_slam::Presence const>& event) {
  forward(event, dds::Kind::kPresence, "");
}

template <typename M>
void DdsLink::forward(const ros::MessageEvent<M const>& event, dds::Kind kind, const std::string& target) {
  if (event.getPublisherName() == ros::this_node::getName()) return;  // what this link brought in
  const flock_dds::Envelope envelope =
      dds::wrap(kind, *event.getConstMessage(), params_.agent_id, target, nonce_, ++seq_);
  const bool written = dds_->write(envelope, kind == dds::Kind::kPresence);
  std::lock_guard<std::mutex> lock(mutex_);
  if (!written) {
    ++stats_.send_failures;
    ROS_WARN_THROTTLE(2.0, "flock_dds_link: DDS refused a %s of %zu bytes (%lu refused so far)", dds::to_string(kind),
                      envelope.payload().size(), static_cast<unsigned long>(stats_.send_failures));
    return;
  }
  ++stats_.sent;
  stats_.bytes_sent += envelope.payload().size();
}

void DdsLink::on_envelope(const flock_dds::Envelope& envelope, const std::string& writer_robot) {
  if (envelope.link_nonce() == nonce_) return;  // our own, matched by our own reader
  if (!envelope.target().empty() && envelope.target() != params_.agent_id) return;  // another robot's
  if (writer_robot.empty() || envelope.sender() != writer_robot) {
    // With security the writer's partition is the robot its permissions name: nobody sends as another robot (and
    // a writer in no robot's partition -- none, several, a wildcard -- is nobody's).
    refuse_sender("an envelope claiming sender '" + envelope.sender() + "' from the DDS writer of '" +
                  (writer_robot.empty() ? std::string("(nobody)") : writer_robot) + "'");
    return;
  }
  dds::Decoded decoded;
  std::string why;
  const dds::Verdict verdict = dds::accept(envelope, limits_, &decoded, &why);
  if (verdict != dds::Verdict::kAccepted) {
    count_rejection(verdict, envelope, why);
    return;
  }
  if (!speaks_for_itself(decoded, envelope.sender())) {
    // The names inside must be the sender's too: an OFFER "from robot1", a heartbeat or a merge report of robot1,
    // a meeting robot1 is not in, sent by another robot, are the same forgery one level down.
    refuse_sender(std::string("a ") + dds::to_string(decoded.kind) + " from '" + envelope.sender() +
                  "' that speaks for another robot");
    return;
  }
  {
    std::lock_guard<std::mutex> lock(mutex_);
    ++stats_.received;
    ++accepted_from_[envelope.sender()];
    stats_.bytes_received += envelope.payload().size();
    if (decoded.kind == dds::Kind::kPresence) {
      const std::string& peer = decoded.presence.agent_id;
      if (lost_[peer]) ROS_INFO("flock_dds_link: peer '%s' is back", peer.c_str());
      else if (!last_heard_.count(peer)) ROS_INFO("flock_dds_link: peer '%s' found", peer.c_str());
      lost_[peer] = false;
      last_heard_[peer] = ros::WallTime::now();
    }
  }
  switch (decoded.kind) {
    case dds::Kind::kRendezvous: rendezvous_pub_.publish(decoded.rendezvous); break;
    case dds::Kind::kExchange: exchange_pub_.publish(decoded.exchange); break;
    case dds::Kind::kMergeReport: reports_pub_.publish(decoded.report); break;
    case dds::Kind::kPresence: presence_pub_.publish(decoded.presence); break;
  }
}

bool speaks_for_itself(const dds::Decoded& decoded, const std::string& sender) {
  switch (decoded.kind) {
    case dds::Kind::kRendezvous: return decoded.rendezvous.agent_a == sender || decoded.rendezvous.agent_b == sender;
    case dds::Kind::kExchange: return decoded.exchange.from_agent == sender;
    case dds::Kind::kMergeReport: return decoded.report.agent_id == sender;
    case dds::Kind::kPresence: return decoded.presence.agent_id == sender;
  }
  return false;
}

flock_slam::LinkStats DdsLink::count_one(std::uint64_t flock_slam::LinkStats::*counter) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (counter) ++(stats_.*counter);
  stats_.header.stamp = ros::Time::now();
  return stats_;
}

void DdsLink::refuse_sender(const std::string& what) {
  const flock_slam::LinkStats snapshot = count_one(&flock_slam::LinkStats::rejected_sender);
  ROS_WARN_THROTTLE(2.0, "flock_dds_link: rejected %s (%lu refused so far)", what.c_str(),
                    static_cast<unsigned long>(snapshot.rejected_sender));
  stats_pub_.publish(snapshot);
}

void DdsLink::count_rejection(dds::Verdict verdict, const flock_dds::Envelope& envelope, const std::string& why) {
  using S = flock_slam::LinkStats;
  std::uint64_t S::*counter = nullptr;
  switch (verdict) {
    case dds::Verdict::kTruncated: counter = &S::rejected_truncated; break;
    case dds::Verdict::kOversized: counter = &S::rejected_oversized; break;
    case dds::Verdict::kWrongVersion: counter = &S::rejected_version; break;
    case dds::Verdict::kCorrupted: counter = &S::rejected_corrupted; break;
    case dds::Verdict::kUnknownKind: counter = &S::rejected_unknown_kind; break;
    case dds::Verdict::kAccepted: break;
  }
  const S snapshot = count_one(counter);
  ROS_WARN("flock_dds_link: rejected a message from '%s' (seq %lu): %s: %s", envelope.sender().c_str(),
           static_cast<unsigned long>(envelope.seq()), dds::to_string(verdict), why.c_str());
  stats_pub_.publish(snapshot);
}

void DdsLink::publish_stats(const ros::WallTimerEvent&) {
  flock_slam::LinkStats snapshot;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    const ros::WallTime now = ros::WallTime::now();
    stats_.peers.clear();
    stats_.lost_peers.clear();
    stats_.accepted_from.clear();
    stats_.accepted_counts.clear();
    for (const auto& [sender, count] : accepted_from_) {
      stats_.accepted_from.push_back(sender);
      stats_.accepted_counts.push_back(count);
    }
    stats_.unauthenticated_participants = dds_->unauthenticated();
    for (const auto& [peer, heard] : last_heard_) {
      const bool lost = (now - heard).toSec() > params_.presence_timeout_s;
      if (lost && !lost_[peer]) ROS_WARN("flock_dds_link: peer '%s' lost (no heartbeat for %.1f s)", peer.c_str(), (now - heard).toSec());
      lost_[peer] = lost;
      (lost ? stats_.lost_peers : stats_.peers).push_back(peer);
    }
    stats_.header.stamp = ros::Time::now();
    snapshot = stats_;
  }
  stats_pub_.publish(snapshot);
}

}  // namespace flock_slam::ros_bridge
