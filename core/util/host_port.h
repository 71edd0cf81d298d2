#pragma once

// Network addresses written "host:port": a name or IPv4 address, or an IPv6 address in brackets
// ("[::1]:50051").

#include <algorithm>
#include <string>

namespace scape {

// Splits "host:port" or "[v6]:port" into host (brackets removed) and port (decimal digits); false
// when `address` is neither (no port, a bare IPv6 address, a port with other characters).
inline bool SplitHostPort(const std::string& address, std::string* host, std::string* port) {
  const size_t colon = address.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 == address.size()) return false;
  *host = address.substr(0, colon);
  *port = address.substr(colon + 1);
  if (!std::all_of(port->begin(), port->end(), [](char c) { return c >= '0' && c <= '9'; }))
    return false;
  if (host->front() == '[') {
    if (host->size() < 3 || host->back() != ']') return false;
    *host = host->substr(1, host->size() - 2);
  } else if (host->find(':') != std::string::npos) {
    return false;  // a bare IPv6 address needs brackets
  }
  return true;
}

}  // namespace scape
