#pragma once
// Setting an Xsens MTi's output over its serial port (Xbus, MT Low Level Communication Protocol,
// MT0101P), for xsens://DEVICE?configure=RATE. Three commands, in order:
//   GoToConfig (MID 0x30)               leave measurement: the device stops streaming
//   SetOutputConfiguration (MID 0xC0)   N x {XDI (uint16 BE), output frequency in Hz (uint16 BE)}
//   GoToMeasurement (MID 0x10)          stream MTData2 (0x36) as configured
// The outputs asked for are those the driver reads and the device clock it stamps them by:
// PacketCounter (0x1020), SampleTimeFine (0x1060), Acceleration (0x4020) and RateOfTurn (0x8020),
// float32 in ENU (format and coordinate bits 0), all at RATE.
//
// The device answers a command with MID + 1 (its acknowledgement; SetOutputConfiguration's carries
// the configuration the device actually applied, which is checked) or with an Error (MID 0x42)
// whose first payload byte is a code. Answers come through the same XsensParser as the data, so
// MTData2 still streaming while GoToConfig is on its way is read past. A command without an answer
// within the timeout is sent again (the line may have lost it, or the device was busy sending), up
// to `tries` times in all. Errors 0x29 and 0x2A (data or buffer overflow) are the device's own
// reports while measuring, not answers: they are read past too.
#include <chrono>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "sensors/serial_port.hpp"
#include "sensors/xsens_mtdata2.hpp"

namespace colrio::robot::sensors {

inline constexpr std::uint8_t kXbusGoToConfig = 0x30;
inline constexpr std::uint8_t kXbusGoToMeasurement = 0x10;
inline constexpr std::uint8_t kXbusSetOutputConfiguration = 0xC0;
inline constexpr std::uint8_t kXbusError = 0x42;

/// The highest output rate asked for: the MTi 100 and 600 series' inertial data rate.
inline constexpr int kXsensMaxRateHz = 2000;
/// Bytes of one MTData2 message with the four configured outputs: header 4, packets
/// (3 + 2) + (3 + 4) + (3 + 12) + (3 + 12), checksum 1.
inline constexpr int kXsensConfiguredMessageBytes = 4 + 5 + 7 + 15 + 15 + 1;

/// xsens://DEVICE?baud=N&configure=RATE, parsed.
struct XsensSource {
  std::string text;       ///< as given, for messages
  std::string device;     ///< the serial device's path
  int baud = 115200;
  int configure_hz = 0;   ///< 0 (the default): use the device as it is set
};

/// "xsens://DEVICE[?baud=N][&configure=RATE]" (sensor_uri.hpp) -> the source. RATE lies in
/// [1, kXsensMaxRateHz] and must fit the line: RATE messages of kXsensConfiguredMessageBytes at
/// 10 bits a byte within `baud`. Throws SensorUriError quoting the text.
XsensSource parse_xsens_uri(const std::string& text);

/// An Xbus message to the device: 0xFA, bus 0xFF, MID, LEN (0xFF + uint16 BE beyond 254 bytes),
/// payload, checksum (the bytes after the preamble sum to 0 mod 256).
std::vector<std::uint8_t> xbus_message(std::uint8_t mid, const std::vector<std::uint8_t>& payload);

/// SetOutputConfiguration's payload for the four outputs above at `rate_hz`.
std::vector<std::uint8_t> xsens_output_configuration(int rate_hz);

/// What an Error message's code means (MT0101P), with the code: "... (error 0x21)".
std::string xsens_error_text(std::uint8_t code);

/// The device did not answer, refused a command, or applied another configuration; the message
/// names the source and the command.
class XsensConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct XsensCommandOptions {
  std::chrono::milliseconds timeout{1000};  ///< for an answer to one sending of a command
  int tries = 3;                            ///< sendings of a command before giving up
};

/// Puts the MTi on `port` into the configuration above at source.configure_hz and back into
/// measurement. Reads through `parser`, the one the driver goes on with: samples that came after
/// the last acknowledgement in its read are appended to `after_ack` (the new configuration's
/// first); those before it were the old configuration's and are dropped. Throws
/// XsensConfigError ("xsens:///dev/ttyUSB0: no ack to GoToConfig after 3 tries", a refusal with
/// its error code, a rate the device did not apply) or SerialError.
void configure_xsens(SerialPort& port, XsensParser& parser, const XsensSource& source,
                     std::vector<XsensImuSample>& after_ack, const XsensCommandOptions& options = {});

}  // namespace colrio::robot::sensors
