#pragma once
// Where a sensor's bytes come from, as one command-line string: SCHEME://ADDRESS?KEY=VALUE&...
//   linktrack:///dev/ttyUSB0?baud=921600   xsens:///dev/ttyUSB1?baud=115200
//   linktrack://ttyUSB0?baud=921600 (short form: a bare name is a device under /dev)
//   xsens:///dev/ttyUSB1?baud=921600&configure=400 (set the MTi's output first: xsens_commands.hpp)
//   vlp16-udp://192.168.1.201:2368
// The parser knows no scheme: the caller dispatches on `scheme` and says which keys it accepts.
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

namespace colrio::robot::sensors {

/// A malformed source string; the message quotes it and says what is wrong.
class SensorUriError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

struct SensorUri {
  std::string text;     ///< as given, for error messages
  std::string scheme;   ///< lower-case letters, digits, '+', '-', '.'; starts with a letter
  std::string address;  ///< everything between "://" and '?', never empty
  std::map<std::string, std::string> params;  ///< each key once, values never empty
};

/// Splits `text`. Throws SensorUriError for a missing or malformed scheme, an empty address, a
/// query item without '=' or with an empty key or value, a repeated key, or a key not in
/// `known_keys` (the message lists them). No percent-decoding: device paths and host:port
/// addresses do not need it.
SensorUri parse_sensor_uri(const std::string& text, const std::vector<std::string>& known_keys);

/// The whole-number value of `key`, or `fallback` when absent. Throws SensorUriError naming the
/// key and the source for a value that is not a decimal whole number in [min, max].
long integer_param(const SensorUri& uri, const std::string& key, long fallback, long min,
                   long max);

/// A serial source's device path: an absolute address as is, a bare name ("ttyUSB0") under /dev.
/// Throws SensorUriError for a relative path with '/' (e.g. "dev/ttyUSB0": a slash was lost).
std::string serial_device_path(const SensorUri& uri);

}  // namespace colrio::robot::sensors
