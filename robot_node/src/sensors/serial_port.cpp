#include "sensors/serial_port.hpp"

#include <array>
#include <cerrno>
#include <cstring>
#include <utility>

#include <fcntl.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <unistd.h>

namespace colrio::robot::sensors {
namespace {

struct BaudRate {
  int baud;
  speed_t constant;
};

// The rates termios can set without termios2/BOTHER; 3686400 (an Xsens option) is not among them.
constexpr std::array<BaudRate, 18> kBaudRates{{
    {9600, B9600},       {19200, B19200},     {38400, B38400},     {57600, B57600},
    {115200, B115200},   {230400, B230400},   {460800, B460800},   {500000, B500000},
    {576000, B576000},   {921600, B921600},   {1000000, B1000000}, {1152000, B1152000},
    {1500000, B1500000}, {2000000, B2000000}, {2500000, B2500000}, {3000000, B3000000},
    {3500000, B3500000}, {4000000, B4000000},
}};

std::string supported_rates() {
  std::string list;
  for (const BaudRate& rate : kBaudRates) {
    list += (list.empty() ? "" : ", ") + std::to_string(rate.baud);
  }
  return list;
}

}  // namespace

speed_t baud_constant(int baud) {
  for (const BaudRate& rate : kBaudRates) {
    if (rate.baud == baud) return rate.constant;
  }
  throw SerialError("unsupported baud rate " + std::to_string(baud) +
                    " (supported: " + supported_rates() + ")");
}

SerialPort::SerialPort(const std::string& device, int baud) : device_(device), baud_(baud) {
  baud_constant(baud);  // checked before open(): a bad rate never touches the device
  // O_NONBLOCK: open() must not wait for carrier detect on a modem-control line.
  fd_ = ::open(device.c_str(), O_RDWR | O_NOCTTY | O_CLOEXEC | O_NONBLOCK);
  if (fd_ < 0) fail("open", errno);
  try {
    configure();
  } catch (...) {
    ::close(fd_);
    fd_ = -1;
    throw;
  }
}

void SerialPort::configure() {
  termios tty{};
  if (::tcgetattr(fd_, &tty) != 0) fail("not a serial device (tcgetattr)", errno);
  if (::ioctl(fd_, TIOCEXCL) != 0) fail("cannot claim exclusively (TIOCEXCL)", errno);
  ::cfmakeraw(&tty);
  tty.c_cflag &= ~static_cast<tcflag_t>(CSIZE | PARENB | CSTOPB | CRTSCTS);
  tty.c_cflag |= CS8 | CLOCAL | CREAD;  // CLOCAL: ignore modem lines; CREAD: enable the receiver
  tty.c_iflag &= ~static_cast<tcflag_t>(IXON | IXOFF | IXANY);
  // VMIN = VTIME = 0: read() returns what is queued at once; poll() does the waiting.
  tty.c_cc[VMIN] = 0;
  tty.c_cc[VTIME] = 0;
  const speed_t speed = baud_constant(baud_);
  if (::cfsetispeed(&tty, speed) != 0 || ::cfsetospeed(&tty, speed) != 0) {
    fail("cannot set baud rate " + std::to_string(baud_), errno);
  }
  if (::tcsetattr(fd_, TCSANOW, &tty) != 0) fail("tcsetattr", errno);
  // Bytes queued before we configured the port were read at another speed or mode.
  if (::tcflush(fd_, TCIFLUSH) != 0) fail("tcflush", errno);
}

void SerialPort::fail(const std::string& what, int error_number) {
  throw SerialError("serial device " + device_ + ": " + what + ": " + std::strerror(error_number));
}

SerialPort::~SerialPort() {
  if (fd_ >= 0) ::close(fd_);
}

SerialPort::SerialPort(SerialPort&& other) noexcept
    : device_(std::move(other.device_)), baud_(other.baud_), fd_(std::exchange(other.fd_, -1)) {}

SerialPort& SerialPort::operator=(SerialPort&& other) noexcept {
  if (this != &other) {
    if (fd_ >= 0) ::close(fd_);
    device_ = std::move(other.device_);
    baud_ = other.baud_;
    fd_ = std::exchange(other.fd_, -1);
  }
  return *this;
}

ReadResult SerialPort::gone(const std::string& why) const {
  return {0, ReadStatus::DeviceGone, "serial device " + device_ + ": " + why};
}

void SerialPort::write_all(const std::uint8_t* data, std::size_t size, std::chrono::milliseconds timeout) {
  if (fd_ < 0) throw SerialError("serial device " + device_ + ": write: not open");
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  for (std::size_t done = 0; done < size;) {
    const ssize_t n = ::write(fd_, data + done, size - done);
    if (n > 0) {
      done += static_cast<std::size_t>(n);
      continue;
    }
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK) fail("write", errno);
    const auto left = std::chrono::ceil<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    pollfd waiting{fd_, POLLOUT, 0};
    const int ready = left.count() > 0 ? ::poll(&waiting, 1, static_cast<int>(left.count())) : 0;
    if (ready < 0 && errno == EINTR) continue;
    if (ready < 0) fail("poll for writing", errno);
    if (ready == 0) {
      throw SerialError("serial device " + device_ + ": write: " + std::to_string(size - done) + " of " +
                        std::to_string(size) + " bytes not taken within " + std::to_string(timeout.count()) + " ms");
    }
    if (waiting.revents & (POLLHUP | POLLERR)) throw SerialError("serial device " + device_ + ": write: hang-up");
  }
}

ReadResult SerialPort::read_some(std::uint8_t* buffer, std::size_t capacity,
                                 std::chrono::milliseconds timeout) {
  if (fd_ < 0) return gone("not open");
  if (capacity == 0) return {};
  pollfd waiting{fd_, POLLIN, 0};
  int ready = 0;
  do {  // a signal interrupting poll() restarts the wait; good enough for a bounded timeout
    ready = ::poll(&waiting, 1, static_cast<int>(timeout.count()));
  } while (ready < 0 && errno == EINTR);
  if (ready < 0) return gone(std::string("poll: ") + std::strerror(errno));
  if (ready == 0) return {};
  // Read before acting on POLLHUP: bytes that arrived before the hang-up are still good data.
  if ((waiting.revents & POLLIN) == 0) {
    if (waiting.revents & POLLHUP) return gone("hang-up");
    return gone("poll error (revents " + std::to_string(waiting.revents) + ")");
  }
  ssize_t got = 0;
  do {
    got = ::read(fd_, buffer, capacity);
  } while (got < 0 && errno == EINTR);
  if (got > 0) return {static_cast<std::size_t>(got), ReadStatus::Data, {}};
  if (got == 0) return gone("end of file (closed)");
  if (errno == EAGAIN || errno == EWOULDBLOCK) return {};  // woken, then the bytes were taken
  return gone(std::string("read: ") + std::strerror(errno));
}

}  // namespace colrio::robot::sensors
