// scrubplan/robot/endpoint.hpp — a TCP endpoint "HOST:PORT" (IPv4 address or host name).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

namespace scrubplan::robot {

struct Endpoint {
  std::string host = "127.0.0.1";
  std::uint16_t port = 8080;
  std::string str() const { return host + ":" + std::to_string(port); }
};

/// "HOST:PORT" → Endpoint (port 0..65535, host non-empty); nullopt when malformed.
inline std::optional<Endpoint> parse_endpoint(std::string_view host_port) {
  const auto colon = host_port.rfind(':');
  if (colon == std::string_view::npos || colon == 0 || colon + 1 >= host_port.size()) {
    return std::nullopt;
  }
  unsigned long port = 0;
  for (const char c : host_port.substr(colon + 1)) {
    if (c < '0' || c > '9') return std::nullopt;
    port = port * 10 + static_cast<unsigned long>(c - '0');
    if (port > 65535) return std::nullopt;
  }
  return Endpoint{std::string(host_port.substr(0, colon)), static_cast<std::uint16_t>(port)};
}

}  // namespace scrubplan::robot
