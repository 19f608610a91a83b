#pragma once
// A serial device (USB-UART, RS-232 tty) read as raw bytes: no line discipline, no echo, no flow
// control, 8N1, and reads bounded by a timeout so a silent or unplugged sensor never hangs the
// caller. The sensor parsers (linktrack_frame.hpp, xsens_mtdata2.hpp) turn the bytes into frames.
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>

#include <termios.h>

namespace colrio::robot::sensors {

/// Opening or configuring a port failed; the message names the device and the errno text.
class SerialError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The termios speed constant for `baud` (9600 .. 4000000, the rates Linux defines as Bxxx).
/// Throws SerialError naming the rate and listing the supported ones otherwise.
speed_t baud_constant(int baud);

enum class ReadStatus {
  Data,        ///< bytes > 0 were read
  Timeout,     ///< nothing arrived within the timeout (bytes == 0)
  DeviceGone,  ///< hang-up or read error: unplugged, closed, or broken; reopen or give up
};

struct ReadResult {
  std::size_t bytes = 0;
  ReadStatus status = ReadStatus::Timeout;
  std::string error;  ///< for DeviceGone: why, naming the device
};

class SerialPort {
 public:
  /// Opens `device` (O_RDWR | O_NOCTTY | O_CLOEXEC, non-blocking), claims it exclusively
  /// (TIOCEXCL: a second reader would silently steal bytes) and sets raw 8N1 at `baud` with no
  /// flow control; input already queued is discarded. Throws SerialError naming the device.
  SerialPort(const std::string& device, int baud);
  ~SerialPort();
  SerialPort(SerialPort&& other) noexcept;
  SerialPort& operator=(SerialPort&& other) noexcept;
  SerialPort(const SerialPort&) = delete;
  SerialPort& operator=(const SerialPort&) = delete;

  /// Waits up to `timeout` for input, then reads what has arrived (at most `capacity` bytes).
  /// Never blocks longer than the timeout; a hang-up (POLLHUP, read() == 0 or EIO) or any other
  /// error is DeviceGone, not an exception, so a driver loop can report "device gone" and stop.
  ReadResult read_some(std::uint8_t* buffer, std::size_t capacity,
                       std::chrono::milliseconds timeout);

  /// Writes all `size` bytes (a command to the device), waiting up to `timeout` in all for the
  /// output queue to take them. Throws SerialError naming the device if it cannot: a hang-up, an
  /// error, or output that stays blocked (flow control, a stuck adapter).
  void write_all(const std::uint8_t* data, std::size_t size, std::chrono::milliseconds timeout);

  const std::string& device() const { return device_; }
  int baud() const { return baud_; }
  bool is_open() const { return fd_ >= 0; }

 private:
  void configure();
  [[noreturn]] void fail(const std::string& what, int error_number);
  ReadResult gone(const std::string& why) const;

  std::string device_;
  int baud_ = 0;
  int fd_ = -1;
};

}  // namespace colrio::robot::sensors
