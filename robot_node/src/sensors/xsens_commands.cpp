#include "sensors/xsens_commands.hpp"

#include <array>
#include <cstdio>
#include <map>

#include "sensors/sensor_uri.hpp"

namespace colrio::robot::sensors {
namespace {

constexpr std::uint16_t kPacketCounter = 0x1020, kSampleTimeFine = 0x1060;
constexpr std::uint16_t kAcceleration = 0x4020, kRateOfTurn = 0x8020;  // float32, ENU
constexpr std::uint16_t kEveryMessage = 0xFFFF;  // a frequency the device may report for time/status data
constexpr std::array<std::uint16_t, 4> kOutputs = {kPacketCounter, kSampleTimeFine, kAcceleration, kRateOfTurn};

constexpr std::uint8_t kDataOverflow = 0x29, kBufferOverflow = 0x2A;

std::string hex(unsigned value) {
  char text[8];
  std::snprintf(text, sizeof text, "0x%02X", value);
  return text;
}

void put_be16(std::vector<std::uint8_t>& out, std::uint16_t value) {
  out.push_back(static_cast<std::uint8_t>(value >> 8));
  out.push_back(static_cast<std::uint8_t>(value));
}

const char* output_name(std::uint16_t xdi) {
  switch (xdi) {
    case kPacketCounter: return "PacketCounter";
    case kSampleTimeFine: return "SampleTimeFine";
    case kAcceleration: return "Acceleration";
    default: return "RateOfTurn";
  }
}

// The acknowledgement of SetOutputConfiguration lists what the device applied: every output asked
// for, the inertial ones at the rate asked (a device that cannot rounds it to one it can).
std::string name_of(const XsensSource& source) { return "xsens://" + source.device; }

void check_applied(const XsensSource& source, const std::vector<std::uint8_t>& ack) {
  if (ack.empty()) return;  // an acknowledgement without the list: nothing to check
  if (ack.size() % 4 != 0) {
    throw XsensConfigError(name_of(source) + ": SetOutputConfiguration acknowledged with " + std::to_string(ack.size()) +
                           " bytes, not a list of 4-byte entries");
  }
  std::map<std::uint16_t, unsigned> applied;
  for (std::size_t i = 0; i < ack.size(); i += 4) {
    applied[static_cast<std::uint16_t>(ack[i] << 8 | ack[i + 1])] = static_cast<unsigned>(ack[i + 2] << 8 | ack[i + 3]);
  }
  for (const std::uint16_t xdi : kOutputs) {
    const auto found = applied.find(xdi);
    const bool time = xdi == kPacketCounter || xdi == kSampleTimeFine;
    const auto rate = static_cast<unsigned>(source.configure_hz);
    if (found != applied.end() && (found->second == rate || (time && found->second == kEveryMessage))) continue;
    throw XsensConfigError(name_of(source) + ": the MTi did not apply " + output_name(xdi) + " at " + std::to_string(rate) +
                           " Hz (" + (found == applied.end() ? std::string("left out") : std::to_string(found->second) + " Hz") +
                           "): choose a rate it supports");
  }
}

// One command's exchange over the port and parser the driver goes on with.
class Exchange {
 public:
  Exchange(SerialPort& port, XsensParser& parser, const XsensSource& source, const XsensCommandOptions& options)
      : port_(port), parser_(parser), name_(name_of(source)), options_(options) {}

  // Sends the command until it is acknowledged (the acknowledgement's payload is returned) or
  // refused, `tries` times at most.
  std::vector<std::uint8_t> run(std::uint8_t mid, const std::vector<std::uint8_t>& payload, const std::string& name,
                                std::vector<XsensImuSample>& after_ack) {
    const std::vector<std::uint8_t> command = xbus_message(mid, payload);
    for (int attempt = 0; attempt < options_.tries; ++attempt) {
      port_.write_all(command.data(), command.size(), options_.timeout);
      std::vector<std::uint8_t> ack;
      if (await(static_cast<std::uint8_t>(mid + 1), name, ack, after_ack)) return ack;
    }
    throw XsensConfigError(name_ + ": no ack to " + name + " after " + std::to_string(options_.tries) +
                           (options_.tries == 1 ? " try" : " tries"));
  }

 private:
  // Reads until the acknowledgement `ack_mid` comes (true), an Error answers (throws), or the
  // timeout passes (false).
  bool await(std::uint8_t ack_mid, const std::string& name, std::vector<std::uint8_t>& ack,
             std::vector<XsensImuSample>& after_ack) {
    const auto deadline = std::chrono::steady_clock::now() + options_.timeout;
    for (;;) {
      const auto left = std::chrono::ceil<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
      if (left.count() <= 0) return false;
      const ReadResult r = port_.read_some(buffer_.data(), buffer_.size(), left);
      if (r.status == ReadStatus::DeviceGone) throw XsensConfigError(name_ + ": " + name + ": " + r.error);
      if (r.status != ReadStatus::Data) continue;
      samples_.clear();
      messages_.clear();
      parser_.feed(buffer_.data(), r.bytes, samples_, messages_);
      for (const XbusMessage& m : messages_) {
        if (m.mid == ack_mid) {
          ack = m.payload;
          after_ack.assign(samples_.begin() + static_cast<std::ptrdiff_t>(m.samples_before), samples_.end());
          return true;
        }
        if (m.mid != kXbusError) continue;  // e.g. a late second acknowledgement of an earlier command
        if (m.payload.empty()) throw XsensConfigError(name_ + ": " + name + " refused (an Error without a code)");
        if (m.payload[0] == kDataOverflow || m.payload[0] == kBufferOverflow) continue;  // reports, not answers
        throw XsensConfigError(name_ + ": " + name + " refused: " + xsens_error_text(m.payload[0]));
      }
    }
  }

  SerialPort& port_;
  XsensParser& parser_;
  const std::string name_;  // the device, for messages
  const XsensCommandOptions& options_;
  std::array<std::uint8_t, 4096> buffer_{};
  std::vector<XsensImuSample> samples_;
  std::vector<XbusMessage> messages_;
};

}  // namespace

XsensSource parse_xsens_uri(const std::string& text) {
  const SensorUri uri = parse_sensor_uri(text, {"baud", "configure"});
  if (uri.scheme != "xsens") throw SensorUriError("'" + text + "': expected xsens://DEVICE?baud=N");
  XsensSource source;
  source.text = text;
  source.device = serial_device_path(uri);
  source.baud = static_cast<int>(integer_param(uri, "baud", source.baud, 9600, 4000000));
  source.configure_hz = static_cast<int>(integer_param(uri, "configure", 0, 1, kXsensMaxRateHz));
  const long needed = 10L * kXsensConfiguredMessageBytes * source.configure_hz;  // 8N1: 10 bits a byte
  if (needed > source.baud) {
    throw SensorUriError("sensor source '" + text + "': configure=" + std::to_string(source.configure_hz) + " needs " +
                         std::to_string(needed) + " baud for its " + std::to_string(kXsensConfiguredMessageBytes) +
                         "-byte messages, more than baud=" + std::to_string(source.baud));
  }
  return source;
}

std::vector<std::uint8_t> xbus_message(std::uint8_t mid, const std::vector<std::uint8_t>& payload) {
  std::vector<std::uint8_t> out = {0xFA, 0xFF, mid};
  if (payload.size() < 0xFF) {
    out.push_back(static_cast<std::uint8_t>(payload.size()));
  } else {
    out.push_back(0xFF);
    put_be16(out, static_cast<std::uint16_t>(payload.size()));
  }
  out.insert(out.end(), payload.begin(), payload.end());
  std::uint8_t sum = 0;
  for (std::size_t i = 1; i < out.size(); ++i) sum = static_cast<std::uint8_t>(sum + out[i]);
  out.push_back(static_cast<std::uint8_t>(0x100 - sum));
  return out;
}

std::vector<std::uint8_t> xsens_output_configuration(int rate_hz) {
  std::vector<std::uint8_t> payload;
  for (const std::uint16_t xdi : kOutputs) {
    put_be16(payload, xdi);
    put_be16(payload, static_cast<std::uint16_t>(rate_hz));
  }
  return payload;
}

std::string xsens_error_text(std::uint8_t code) {
  const char* meaning = "unknown error code";
  switch (code) {
    case 0x03: meaning = "period not within the valid range"; break;
    case 0x04: meaning = "invalid message"; break;
    case 0x1E: meaning = "timer overflow (output rate too high, or too much data sent to the device)"; break;
    case 0x20: meaning = "baud rate not within the valid range"; break;
    case 0x21: meaning = "parameter invalid or not within range"; break;
    case 0x28: meaning = "device error (try updating the firmware)"; break;
    case kDataOverflow: meaning = "data overflow: more data than the line carries (baud rate too low?)"; break;
    case kBufferOverflow: meaning = "buffer overflow: the sample buffer filled while the line was out"; break;
    default: break;
  }
  return std::string(meaning) + " (error " + hex(code) + ")";
}

void configure_xsens(SerialPort& port, XsensParser& parser, const XsensSource& source,
                     std::vector<XsensImuSample>& after_ack, const XsensCommandOptions& options) {
  if (options.tries < 1 || options.timeout.count() <= 0) {
    throw std::invalid_argument("XsensCommandOptions: need tries >= 1 and a positive timeout");
  }
  if (source.configure_hz < 1 || source.configure_hz > kXsensMaxRateHz) {
    throw std::invalid_argument(name_of(source) + ": no output rate to configure");
  }
  Exchange exchange(port, parser, source, options);
  exchange.run(kXbusGoToConfig, {}, "GoToConfig", after_ack);
  const std::string set = "SetOutputConfiguration at " + std::to_string(source.configure_hz) + " Hz";
  check_applied(source, exchange.run(kXbusSetOutputConfiguration, xsens_output_configuration(source.configure_hz), set,
                                     after_ack));
  exchange.run(kXbusGoToMeasurement, {}, "GoToMeasurement", after_ack);
}

}  // namespace colrio::robot::sensors
