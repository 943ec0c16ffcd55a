// Private POSIX socket helpers shared by the client and the simulator server. Not installed.
#pragma once

#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <ctime>
#include <optional>
#include <string>

namespace scrubplan::robot::sock {

inline bool set_nonblocking(int fd) {
  const int flags = ::fcntl(fd, F_GETFL, 0);
  return flags >= 0 && ::fcntl(fd, F_SETFL, flags | O_NONBLOCK) == 0;
}

inline void set_nodelay(int fd) {
  int one = 1;
  ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
}

/// Kernel receive timestamps (SCM_TIMESTAMPNS, CLOCK_REALTIME) on every recvmsg of `fd`.
inline bool enable_rx_timestamps(int fd) {
  int one = 1;
  return ::setsockopt(fd, SOL_SOCKET, SO_TIMESTAMPNS, &one, sizeof one) == 0;
}

/// The age (s) of the SCM_TIMESTAMPNS stamp a recvmsg() into `msg` got (the kernel's receive
/// time, CLOCK_REALTIME, against now), or nullopt without a stamp or one outside [0, max_age]
/// (a clock step): callers map it onto their steady clock as read time − age.
inline std::optional<double> rx_stamp_age(msghdr& msg, double max_age) {
  for (cmsghdr* c = CMSG_FIRSTHDR(&msg); c != nullptr; c = CMSG_NXTHDR(&msg, c)) {
    if (c->cmsg_level != SOL_SOCKET || c->cmsg_type != SCM_TIMESTAMPNS) continue;
    timespec stamp{}, real{};
    std::memcpy(&stamp, CMSG_DATA(c), sizeof stamp);
    if (stamp.tv_sec == 0 || ::clock_gettime(CLOCK_REALTIME, &real) != 0) continue;
    const double age =
        double(real.tv_sec - stamp.tv_sec) + 1e-9 * double(real.tv_nsec - stamp.tv_nsec);
    if (age >= 0 && age <= max_age) return age;
  }
  return std::nullopt;
}

inline void close_fd(int& fd) {
  if (fd >= 0) ::close(fd);
  fd = -1;
}

inline std::string errno_text(int err) {
  return std::strerror(err);
}

/// IPv4 address of `host` (dotted quad or a name), or an error text.
inline std::optional<sockaddr_in> resolve(const std::string& host, std::uint16_t port,
                                          std::string& error) {
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(port);
  if (::inet_pton(AF_INET, host.c_str(), &addr.sin_addr) == 1) return addr;
  addrinfo hints{};
  hints.ai_family = AF_INET;
  hints.ai_socktype = SOCK_STREAM;
  addrinfo* res = nullptr;
  const int rc = ::getaddrinfo(host.c_str(), nullptr, &hints, &res);
  if (rc != 0 || res == nullptr) {
    error = "cannot resolve '" + host + "': " + ::gai_strerror(rc);
    return std::nullopt;
  }
  addr.sin_addr = reinterpret_cast<sockaddr_in*>(res->ai_addr)->sin_addr;
  ::freeaddrinfo(res);
  return addr;
}

}  // namespace scrubplan::robot::sock
