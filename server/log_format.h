#pragma once

// The daemon's log lines as JSON objects (`--log-format json`). Log messages are written as
// logfmt-like `key=value` pairs ("rpc=StreamFit session=s-… frame=3 status=OK seconds=0.412"), so
// every such pair also becomes a field of its own: log shippers then index the request's method,
// session, frame, status and timings without parsing the message.

#include <string>
#include <string_view>

namespace scape::server {

// `"message":"<message>"` followed by `,"key":value` for each whitespace-separated `key=value`
// token of the message (key: a lower-case letter or '_' then letters, digits or '_'). A value in
// double quotes runs to the closing quote before the next token (or the end); numbers become JSON
// numbers, true/false booleans, anything else a string. Keys named time, level, logger or message
// are left to the message. Everything is escaped for JSON.
std::string JsonLogFields(std::string_view message);

// `s` escaped for the inside of a JSON string (quotes, backslashes and control characters).
std::string JsonEscape(std::string_view s);

}  // namespace scape::server
