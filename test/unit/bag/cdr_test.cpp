// The CDR and ROS 1 wire readers: encapsulations, alignment from the end of the header, both
// endiannesses, and every length checked against what is left.
#include <cstdint>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "colrio/bag/bag_error.hpp"
#include "colrio/bag/cdr.hpp"
#include "colrio/bag/ros1_wire.hpp"

namespace colrio::bag {
namespace {

using Bytes = std::vector<std::uint8_t>;

TEST(CdrReader, RefusesEncapsulationsOtherThanPlainCdrByName) {
  const std::pair<Bytes, std::string> cases[] = {
      {{0x00, 0x02, 0, 0}, "PL_CDR"}, {{0x00, 0x03, 0, 0}, "PL_CDR"}, {{0x00, 0x07, 0, 0}, "XCDR2"},
      {{0x12, 0x34, 0, 0}, "0x1234"}, {{0x00}, "no 4-byte encapsulation header"}};
  for (const auto& [bytes, expected] : cases) {
    try {
      CdrReader reader(bytes.data(), bytes.size());
      ADD_FAILURE() << "accepted " << expected;
    } catch (const MessageError& e) {
      EXPECT_NE(std::string(e.what()).find(expected), std::string::npos) << e.what();
    }
  }
}

TEST(CdrReader, AlignsFromTheEndOfTheHeaderInEitherByteOrder) {
  // Body: uint8 7 at 0, padding, uint32 at 4, float64 1.5 at 8, string "ab" (length 3 at 16).
  const Bytes le = {0x00, 0x01, 0x00, 0x00, 7, 0, 0, 0, 0x04, 0x03, 0x02, 0x01,
                    0, 0, 0, 0, 0, 0, 0xF8, 0x3F, 3, 0, 0, 0, 'a', 'b', 0};
  const Bytes be = {0x00, 0x00, 0x00, 0x00, 7, 0, 0, 0, 0x01, 0x02, 0x03, 0x04,
                    0x3F, 0xF8, 0, 0, 0, 0, 0, 0, 0, 0, 0, 3, 'a', 'b', 0};
  for (const Bytes* bytes : {&le, &be}) {
    CdrReader r(bytes->data(), bytes->size());
    EXPECT_EQ(r.little_endian(), bytes == &le);
    EXPECT_EQ(r.read<std::uint8_t>(), 7);
    EXPECT_EQ(r.read<std::uint32_t>(), 0x01020304u);
    EXPECT_EQ(r.read<double>(), 1.5);
    EXPECT_EQ(r.read_string(), "ab");
    EXPECT_EQ(r.remaining(), 0u);
  }
}

TEST(CdrReader, EveryLengthIsCheckedAgainstWhatIsLeft) {
  const Bytes no_nul = {0x00, 0x01, 0, 0, 3, 0, 0, 0, 'a', 'b', 'c'};
  CdrReader a(no_nul.data(), no_nul.size());
  EXPECT_THROW(a.read_string(), MessageError);
  const Bytes long_string = {0x00, 0x01, 0, 0, 0xFF, 0xFF, 0xFF, 0x7F, 'a', 0};
  CdrReader b(long_string.data(), long_string.size());
  EXPECT_THROW(b.read_string(), MessageError);
  const Bytes huge_sequence = {0x00, 0x01, 0, 0, 0xFF, 0xFF, 0xFF, 0xFF, 1, 2, 3, 4};
  CdrReader c(huge_sequence.data(), huge_sequence.size());
  EXPECT_THROW(c.read_length(4), MessageError);
  const Bytes short_value = {0x00, 0x01, 0, 0, 1, 2};
  CdrReader d(short_value.data(), short_value.size());
  EXPECT_THROW(d.read<std::uint32_t>(), MessageError);
}

TEST(Ros1Reader, PackedLittleEndianWithCountedStrings) {
  const Bytes bytes = {7, 0x04, 0x03, 0x02, 0x01, 2, 0, 0, 0, 'a', 'b', 0xFF, 0xFF, 0xFF, 0xFF};
  Ros1Reader r(bytes.data(), bytes.size());
  EXPECT_EQ(r.read<std::uint8_t>(), 7);
  EXPECT_EQ(r.read<std::uint32_t>(), 0x01020304u);  // no padding before it
  EXPECT_EQ(r.read_string(), "ab");                 // no NUL
  EXPECT_THROW(r.read_length(1), MessageError);     // 2^32 - 1 elements in 0 bytes
}

}  // namespace
}  // namespace colrio::bag
