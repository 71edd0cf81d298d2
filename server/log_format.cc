#include "server/log_format.h"

#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>

namespace scape::server {
namespace {

bool IsKey(std::string_view k) {
  if (k.empty() || !(std::islower(static_cast<unsigned char>(k[0])) || k[0] == '_')) return false;
  for (char c : k)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_')) return false;
  return k != "time" && k != "level" && k != "logger" && k != "message";
}

// A JSON number when the whole of `v` is one (finite), else empty.
bool IsNumber(std::string_view v) {
  if (v.empty()) return false;
  // JSON has no leading '+', no leading zeros before digits, no "inf"/"nan", no trailing '.'.
  size_t i = v[0] == '-' ? 1 : 0;
  if (i >= v.size() || !std::isdigit(static_cast<unsigned char>(v[i]))) return false;
  if (v[i] == '0' && i + 1 < v.size() && std::isdigit(static_cast<unsigned char>(v[i + 1])))
    return false;
  // A '.' must be followed by a digit ("1." and "1.e5" are not JSON).
  for (size_t j = i; j < v.size(); ++j)
    if (v[j] == '.' && (j + 1 >= v.size() || !std::isdigit(static_cast<unsigned char>(v[j + 1]))))
      return false;
  double d = 0;
  const auto [end, ec] = std::from_chars(v.data(), v.data() + v.size(), d);
  return ec == std::errc() && end == v.data() + v.size() && std::isfinite(d);
}

// Whether `s` is well-formed UTF-8.
bool IsUtf8(std::string_view s) {
  for (size_t i = 0; i < s.size();) {
    const unsigned char c = static_cast<unsigned char>(s[i]);
    const size_t n = c < 0x80           ? 1
                     : (c >> 5) == 0x6  ? 2
                     : (c >> 4) == 0xe  ? 3
                     : (c >> 3) == 0x1e ? 4
                                        : 0;
    if (n == 0 || i + n > s.size()) return false;
    for (size_t j = 1; j < n; ++j)
      if ((static_cast<unsigned char>(s[i + j]) >> 6) != 0x2) return false;
    i += n;
  }
  return true;
}

}  // namespace

std::string JsonEscape(std::string_view s) {
  std::string out;
  out.reserve(s.size());
  // Text that is not UTF-8 (a path's bytes, an OS message) keeps its bytes as \u00XX escapes, so
  // that the line stays valid JSON.
  const bool utf8 = IsUtf8(s);
  for (char c : s) {
    if (!utf8 && static_cast<unsigned char>(c) >= 0x80) {
      char buf[8];
      std::snprintf(buf, sizeof(buf), "\\u%04x", static_cast<unsigned char>(c));
      out += buf;
      continue;
    }
    switch (c) {
      case '"':
        out += "\\\"";
        break;
      case '\\':
        out += "\\\\";
        break;
      case '\n':
        out += "\\n";
        break;
      case '\r':
        out += "\\r";
        break;
      case '\t':
        out += "\\t";
        break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          char buf[8];
          std::snprintf(buf, sizeof(buf), "\\u%04x", c);
          out += buf;
        } else {
          out.push_back(c);
        }
    }
  }
  return out;
}

std::string JsonLogFields(std::string_view message) {
  std::string out = "\"message\":\"" + JsonEscape(message) + "\"";
  size_t i = 0;
  const size_t n = message.size();
  while (i < n) {
    while (i < n && message[i] == ' ') ++i;
    const size_t start = i;
    while (i < n && message[i] != ' ' && message[i] != '=') ++i;
    if (i >= n || message[i] != '=') {
      while (i < n && message[i] != ' ') ++i;  // a word, not a pair
      continue;
    }
    const std::string_view key = message.substr(start, i - start);
    ++i;  // '='
    std::string_view value;
    bool quoted = false;
    if (i < n && message[i] == '"') {
      // To the closing quote that ends the message or comes before " key=".
      size_t close = std::string_view::npos;
      for (size_t j = i + 1; j < n; ++j) {
        if (message[j] != '"') continue;
        if (j + 1 == n) {
          close = j;
          break;
        }
        if (message[j + 1] != ' ') continue;
        size_t k = j + 2;
        while (k < n && message[k] != ' ' && message[k] != '=') ++k;
        if (k < n && message[k] == '=' && IsKey(message.substr(j + 2, k - j - 2))) {
          close = j;
          break;
        }
      }
      if (close == std::string_view::npos) close = n;  // unterminated: the rest
      value = message.substr(i + 1, close - i - 1);
      quoted = true;
      i = close < n ? close + 1 : n;
    } else {
      const size_t v0 = i;
      while (i < n && message[i] != ' ') ++i;
      value = message.substr(v0, i - v0);
    }
    if (!IsKey(key)) continue;
    out += ",\"" + std::string(key) + "\":";
    if (!quoted && IsNumber(value))
      out += value;
    else if (!quoted && (value == "true" || value == "false"))
      out += value;
    else
      out += "\"" + JsonEscape(value) + "\"";
  }
  return out;
}

}  // namespace scape::server
