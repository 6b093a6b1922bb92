// flock_dds_link: one robot's bridge between its own ROS master and the
// flock's DDS domain (Fast DDS). It carries /flock/rendezvous,
// /flock/exchange (scans and TBM maps), /flock/merge_reports and the
// /flock/presence heartbeats both ways, as flock_dds::Envelope samples
// (dds/wire.h): reliable, keep-all for the first three on the DDS topic
// "flock/data" (maps are fragmented by DDS), best effort for heartbeats on
// "flock/presence". Discovery is unicast only: the participant listens on
// ~address (the only interface it uses) and announces itself to ~peers; no
// multicast, no shared memory, and no link has a special role. What comes
// in is checked before it is published (wrong version, truncated,
// oversized, corrupted: counted on ~stats, one log line each); a link drops
// its own envelopes and those addressed to another agent; the messages it
// publishes on its master are not sent back out.
//
// Security (docs/flock_dds.md, "A flock no stranger can join"): with
// ~security on (the default) the participant uses DDS Security's builtin
// plugins with the robot's flock folder ~security_dir (./flock keys add):
// PKI-DH authentication, Access-Permissions, AES-GCM-GMAC. Every robot
// publishes in the DDS partition named after itself, which its signed
// permissions allow and no other robot's do, and reads all partitions: an
// envelope whose sender is not the partition of the DDS writer it came from
// is dropped and counted (rejected_sender), from an enrolled robot too, as
// is one whose message speaks for another robot (speaks_for_itself).
// ~security off (tests on loopback) is logged as a warning.
#pragma once

#include <fastdds/dds/domain/DomainParticipantListener.hpp>
#include <fastdds/dds/domain/qos/DomainParticipantQos.hpp>
#include <fastdds/dds/publisher/qos/DataWriterQos.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/qos/DataReaderQos.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>
#include <ros/ros.h>

#include <atomic>
#include <condition_variable>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "flock_slam/FlockExchange.h"
#include "flock_slam/LinkStats.h"
#include "flock_slam/MergeReport.h"
#include "flock_slam/Presence.h"
#include "flock_slam/Rendezvous.h"
#include "flock_slam/ros/dds/wire.h"

namespace flock_slam::ros_bridge {

struct DdsLinkParams {
  std::string agent_id;            // this robot's (required)
  int domain_id = 0;
  std::string address = "127.0.0.1";  // the interface DDS may use, and listens on
  int participant_index = 0;       // well-known ports: 7400 + 250 d + 10 + 2 i (discovery), + 1 (data)
  std::vector<std::string> peers = {"127.0.0.1"};  // "ip" (participant indices 0 .. peer_indices-1) or "ip:port"
  int peer_indices = 8;
  int max_message_bytes = 65500;   // UDP datagram; ~1400 keeps every datagram in one packet on lossy links
  double max_payload_mb = 64.0;    // a bigger envelope is rejected unread
  double presence_timeout_s = 5.0;  // wall time without a heartbeat before a peer counts as lost
  std::string rendezvous_topic = "/flock/rendezvous";
  std::string exchange_topic = "/flock/exchange";
  std::string reports_topic = "/flock/merge_reports";
  std::string presence_topic = "/flock/presence";
  bool security = true;            // ~security: "on" (default) or "off" (no authentication, no encryption)
  std::string security_dir;        // the robot's flock folder: identity_ca.pem, permissions_ca.pem,
                                   // governance.p7s, cert.pem, key.pem, permissions.p7s
};

// With security, a datagram must hold a whole DDS Security handshake
// message (Fast DDS 2.9 does not fragment them; ~5.2 kB measured).
constexpr int kSecureMinMessageBytes = 8192;

// The six files of a robot's flock folder, and the robot name its
// certificate is for (the subject's CN). Throws std::runtime_error when a
// file is missing or unreadable, the key is readable by others, or the
// certificate does not parse, or the folder is not an absolute path.
extern const char* const kSecurityFiles[6];
std::string certificate_robot(const std::string& security_dir);

// Whether the robot names inside a decoded message are the sender's: a
// heartbeat, an exchange message or a merge report of its own, a meeting it
// is one of the two of. The link refuses the others (rejected_sender).
bool speaks_for_itself(const dds::Decoded& decoded, const std::string& sender);

// Reads ~parameters; throws std::runtime_error on a bad value.
DdsLinkParams read_dds_link_params(const ros::NodeHandle& private_nh);

// The well-known discovery port of participant `index` in `domain` (RTPS).
int discovery_port(int domain, int index);

// The participant every link uses: UDP on params.address only, unicast
// discovery on its well-known port, announcing itself to params.peers.
eprosima::fastdds::dds::DomainParticipantQos participant_qos(const DdsLinkParams& params);
// Reliable keep-all (the flock's data) or best-effort keep-last (heartbeats).
eprosima::fastdds::dds::DataWriterQos data_writer_qos(bool reliable);
eprosima::fastdds::dds::DataReaderQos data_reader_qos(bool reliable);

// One DDS participant of the flock (participant_qos) with a reliable
// writer and reader on "flock/data", and with `on_presence`, a best-effort
// pair on "flock/presence": the link's, a test injector's, a bench's.
// It writes in the partition params.agent_id and reads every partition.
// The handlers run on Fast DDS's listener thread, with the partition of the
// DDS writer the sample came from (with security: the robot the permissions
// CA allowed to write there; "" if unknown).
class FlockParticipant : public eprosima::fastdds::dds::DataReaderListener {
 public:
  using Handler = std::function<void(const flock_dds::Envelope&, const std::string& writer_robot)>;
  FlockParticipant(const DdsLinkParams& params, Handler on_data, Handler on_presence = nullptr);
  ~FlockParticipant() override;
  FlockParticipant(const FlockParticipant&) = delete;
  FlockParticipant& operator=(const FlockParticipant&) = delete;

  bool write(const flock_dds::Envelope& envelope, bool presence = false);  // false: DDS refused it
  bool peer_matched() const;  // another participant's reader and writer on "flock/data" match ours
  // Remote participants whose authentication failed (no certificate, another CA, no permissions).
  std::uint64_t unauthenticated() const { return discovery_.unauthenticated.load(); }

  void on_data_available(eprosima::fastdds::dds::DataReader* reader) override;

 private:
  void create_entities(const DdsLinkParams& params);
  // Remote writers' partitions as discovery reports them, and failed authentications.
  struct Discovery : eprosima::fastdds::dds::DomainParticipantListener {
    void on_publisher_discovery(eprosima::fastdds::dds::DomainParticipant*,
                                eprosima::fastrtps::rtps::WriterDiscoveryInfo&& info) override;
    void onParticipantAuthentication(eprosima::fastdds::dds::DomainParticipant*,
                                     eprosima::fastrtps::rtps::ParticipantAuthenticationInfo&& info) override;
    std::string writer_partition(const eprosima::fastrtps::rtps::GUID_t& writer);  // waits up to 1 s
    std::mutex mutex;
    std::condition_variable changed;
    std::map<eprosima::fastrtps::rtps::GUID_t, std::string> partitions;
    std::atomic<std::uint64_t> unauthenticated{0};
  };
  Discovery discovery_;
  std::string own_partition_;
  eprosima::fastrtps::rtps::GuidPrefix_t own_prefix_;
  Handler on_data_, on_presence_;
  eprosima::fastdds::dds::TypeSupport type_;
  eprosima::fastdds::dds::DomainParticipant* participant_ = nullptr;
  eprosima::fastdds::dds::DataWriter* data_writer_ = nullptr;
  eprosima::fastdds::dds::DataWriter* presence_writer_ = nullptr;
  eprosima::fastdds::dds::DataReader* data_reader_ = nullptr;
  eprosima::fastdds::dds::DataReader* presence_reader_ = nullptr;
  std::mutex write_mutex_;
};

class DdsLink {
 public:
  DdsLink(ros::NodeHandle nh, ros::NodeHandle private_nh, DdsLinkParams params);
  ~DdsLink();
  DdsLink(const DdsLink&) = delete;
  DdsLink& operator=(const DdsLink&) = delete;

  // From the DDS listener: an envelope as it arrived.
  void on_envelope(const flock_dds::Envelope& envelope, const std::string& writer_robot);

 private:
  void on_rendezvous(const ros::MessageEvent<flock_slam::Rendezvous const>& event);
  void on_exchange(const ros::MessageEvent<flock_slam::FlockExchange const>& event);
  void on_report(const ros::MessageEvent<flock_slam::MergeReport const>& event);
  void on_presence(const ros::MessageEvent<flock_slam::Presence const>& event);
  template <typename M>
  void forward(const ros::MessageEvent<M const>& event, dds::Kind kind, const std::string& target);
  void refuse_sender(const std::string& what);  // rejected_sender, one log line every 2 s
  // One more of a ~stats counter (none: just stamped), under the lock: the snapshot to publish.
  flock_slam::LinkStats count_one(std::uint64_t flock_slam::LinkStats::*counter);
  void count_rejection(dds::Verdict verdict, const flock_dds::Envelope& envelope, const std::string& why);
  void publish_stats(const ros::WallTimerEvent&);

  ros::NodeHandle nh_, private_nh_;
  DdsLinkParams params_;
  dds::WireLimits limits_;
  std::uint64_t nonce_ = 0;
  std::atomic<std::uint64_t> seq_{0};
  std::unique_ptr<FlockParticipant> dds_;

  ros::Publisher rendezvous_pub_, exchange_pub_, reports_pub_, presence_pub_, stats_pub_;
  ros::Subscriber rendezvous_sub_, exchange_sub_, reports_sub_, presence_sub_;
  ros::WallTimer stats_timer_;

  std::mutex mutex_;  // what follows
  flock_slam::LinkStats stats_;
  std::map<std::string, ros::WallTime> last_heard_;  // by peer agent
  std::map<std::string, bool> lost_;
  std::map<std::string, std::uint64_t> accepted_from_;  // by sender
};

}  // namespace flock_slam::ros_bridge
