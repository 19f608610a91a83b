// Sensor source strings as robot_node's flags take them.
#include <gtest/gtest.h>

#include <string>

#include "sensors/sensor_uri.hpp"

namespace colrio::robot::sensors {
namespace {

const std::vector<std::string> kSerialKeys = {"baud"};

std::string error_of(const std::string& text, const std::vector<std::string>& keys = kSerialKeys) {
  try {
    parse_sensor_uri(text, keys);
  } catch (const SensorUriError& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(SensorUri, SerialSourceWithAbsolutePath) {
  const SensorUri uri = parse_sensor_uri("linktrack:///dev/ttyUSB0?baud=921600", kSerialKeys);
  EXPECT_EQ(uri.scheme, "linktrack");
  EXPECT_EQ(uri.address, "/dev/ttyUSB0");
  ASSERT_EQ(uri.params.size(), 1u);
  EXPECT_EQ(uri.params.at("baud"), "921600");
  EXPECT_EQ(serial_device_path(uri), "/dev/ttyUSB0");
  EXPECT_EQ(integer_param(uri, "baud", 115200, 1, 4000000), 921600);
}

TEST(SensorUri, ShortFormNamesADeviceUnderDev) {
  const SensorUri uri = parse_sensor_uri("xsens://ttyUSB1?baud=115200", kSerialKeys);
  EXPECT_EQ(uri.scheme, "xsens");
  EXPECT_EQ(uri.address, "ttyUSB1");
  EXPECT_EQ(serial_device_path(uri), "/dev/ttyUSB1");
  EXPECT_EQ(integer_param(uri, "baud", 0, 1, 4000000), 115200);
}

TEST(SensorUri, ParamsAreOptionalAndFallBack) {
  const SensorUri uri =
      parse_sensor_uri("xsens:///dev/serial/by-id/usb-Xsens_MTi-if00", kSerialKeys);
  EXPECT_TRUE(uri.params.empty());
  EXPECT_EQ(serial_device_path(uri), "/dev/serial/by-id/usb-Xsens_MTi-if00");
  EXPECT_EQ(integer_param(uri, "baud", 115200, 1, 4000000), 115200);
}

TEST(SensorUri, XsensSourceWithItsConfigureKey) {
  const SensorUri uri = parse_sensor_uri("xsens:///dev/ttyUSB0?baud=921600&configure=400", {"baud", "configure"});
  EXPECT_EQ(serial_device_path(uri), "/dev/ttyUSB0");
  EXPECT_EQ(integer_param(uri, "baud", 115200, 9600, 4000000), 921600);
  EXPECT_EQ(integer_param(uri, "configure", 0, 1, 2000), 400);
  // Without the key the driver uses the MTi as it is set.
  EXPECT_EQ(integer_param(parse_sensor_uri("xsens:///dev/ttyUSB0", {"baud", "configure"}), "configure", 0, 1, 2000), 0);
}

TEST(SensorUri, NetworkAddressWithSeveralKeys) {
  const SensorUri uri = parse_sensor_uri("vlp16-udp://192.168.1.201:2368?rpm=600&return=strongest",
                                         {"rpm", "return"});
  EXPECT_EQ(uri.scheme, "vlp16-udp");
  EXPECT_EQ(uri.address, "192.168.1.201:2368");
  EXPECT_EQ(uri.params.at("rpm"), "600");
  EXPECT_EQ(uri.params.at("return"), "strongest");
}

TEST(SensorUri, MalformedStringsAreErrorsQuotingThem) {
  struct Case {
    std::string text, says;
  };
  const std::vector<Case> cases = {
      {"/dev/ttyUSB0", "SCHEME://ADDRESS"},
      {"linktrack:/dev/ttyUSB0", "SCHEME://ADDRESS"},
      {"://dev", "malformed scheme ''"},
      {"Link_Track:///dev/ttyUSB0", "malformed scheme 'Link_Track'"},
      {"linktrack://", "no device or address"},
      {"linktrack://?baud=921600", "no device or address"},
      {"linktrack:///dev/ttyUSB0?", "query item '' is not KEY=VALUE"},
      {"linktrack:///dev/ttyUSB0?baud", "query item 'baud' is not KEY=VALUE"},
      {"linktrack:///dev/ttyUSB0?baud=", "query item 'baud=' is not KEY=VALUE"},
      {"linktrack:///dev/ttyUSB0?=5", "query item '=5' is not KEY=VALUE"},
      {"linktrack:///dev/ttyUSB0?baud=9600&", "query item '' is not KEY=VALUE"},
      {"linktrack:///dev/ttyUSB0?bauds=9600", "unknown parameter 'bauds' (known: baud)"},
      {"linktrack:///dev/ttyUSB0?baud=9600&baud=115200", "parameter 'baud' given twice"},
  };
  for (const Case& c : cases) {
    const std::string message = error_of(c.text);
    EXPECT_NE(message.find("'" + c.text + "'"), std::string::npos) << message;
    EXPECT_NE(message.find(c.says), std::string::npos) << c.text << " -> " << message;
  }
  EXPECT_NE(error_of("xsens:///dev/ttyUSB1?baud=1", {}).find("(known: none)"), std::string::npos);
}

TEST(SensorUri, BadIntegerValuesAreErrorsNamingTheKey) {
  for (const std::string value : {"fast", "-9600", "+9600", "9600.0", "0x2580", " 9600", "0",
                                  "4000001", "99999999999999999999999"}) {
    const SensorUri uri = parse_sensor_uri("xsens:///dev/ttyUSB1?baud=" + value, kSerialKeys);
    try {
      integer_param(uri, "baud", 115200, 1, 4000000);
      ADD_FAILURE() << "accepted baud=" << value;
    } catch (const SensorUriError& e) {
      const std::string message = e.what();
      EXPECT_NE(message.find("baud=" + value), std::string::npos) << message;
      EXPECT_NE(message.find("xsens:///dev/ttyUSB1"), std::string::npos) << message;
    }
  }
}

TEST(SensorUri, RelativeDevicePathIsAnError) {
  const SensorUri uri = parse_sensor_uri("linktrack://dev/ttyUSB0", kSerialKeys);
  EXPECT_THROW(serial_device_path(uri), SensorUriError);
  try {
    serial_device_path(uri);
  } catch (const SensorUriError& e) {
    EXPECT_NE(std::string(e.what()).find("linktrack:///dev/..."), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace colrio::robot::sensors
