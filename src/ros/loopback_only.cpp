// Linked into the ROS node executables (flock_slam_node, flock_dds_link,
// scan_filter_node): when the node's ROS_HOSTNAME or ROS_IP is a loopback
// address (robot.launch's default), every TCP socket it listens on is bound
// to 127.0.0.1 instead of every interface. roscpp already does so for
// TCPROS, but its XML-RPC server (publisherUpdate, requestTopic, shutdown:
// enough to make a subscriber connect to a stranger's publisher) binds to
// 0.0.0.0 whatever the environment says. UDP (DDS, the only thing that
// crosses hosts) is left as it is. An executable's own symbol comes first in
// the dynamic linker's lookup, so this bind() is the one xmlrpcpp calls;
// docs/flock_dds.md says how to check it (ss -ltnp).
#include <arpa/inet.h>
#include <dlfcn.h>
#include <netinet/in.h>
#include <sys/socket.h>

#include <cstdlib>
#include <cstring>
#include <string>

namespace {

bool loopback_only() {
  static const bool only = [] {
    const char* host = std::getenv("ROS_HOSTNAME");
    if (!host || !*host) host = std::getenv("ROS_IP");
    if (!host) return false;
    const std::string h(host);
    return h == "localhost" || h.rfind("127.", 0) == 0;
  }();
  return only;
}

}  // namespace

extern "C" int bind(int fd, const struct sockaddr* addr, socklen_t len) {
  using Bind = int (*)(int, const struct sockaddr*, socklen_t);
  static const Bind real = reinterpret_cast<Bind>(dlsym(RTLD_NEXT, "bind"));
  if (addr && addr->sa_family == AF_INET && len >= sizeof(sockaddr_in) && loopback_only()) {
    sockaddr_in in{};
    std::memcpy(&in, addr, sizeof(in));
    int type = 0;
    socklen_t type_len = sizeof(type);
    if (in.sin_addr.s_addr == htonl(INADDR_ANY) && getsockopt(fd, SOL_SOCKET, SO_TYPE, &type, &type_len) == 0 &&
        type == SOCK_STREAM) {
      in.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
      return real(fd, reinterpret_cast<const sockaddr*>(&in), sizeof(in));
    }
  }
  return real(fd, addr, len);
}
