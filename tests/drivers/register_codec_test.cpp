// The register codec against exact bit patterns: word orders, signed types, scale, text, bits,
// the protocol's block limits and CRC-32.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "hullform/drivers/register_map.hpp"

namespace hullform::drivers {
namespace {

using Words = std::vector<std::uint16_t>;

Register entry(ValueType type, int count = 1, double scale = 1.0, std::uint16_t address = 0) {
  Register reg;
  reg.name = "v";
  reg.table = type == ValueType::boolean ? Table::coil : Table::holding;
  reg.address = address;
  reg.type = type;
  reg.count = count;
  reg.scale = scale;
  reg.access = Access::read_write;
  return reg;
}

RegisterMap map_of(WordOrder order) {
  RegisterMap map;
  map.device = "test";
  map.word_order = order;
  map.source = "test.yaml";
  return map;
}

Words encode(WordOrder order, const Register& reg, std::vector<double> values) {
  auto words = encode_numbers(map_of(order), reg, values);
  EXPECT_TRUE(words) << words.error().message;
  return words ? *words : Words{};
}

std::vector<double> decode(WordOrder order, const Register& reg, const Words& words) {
  auto values = decode_numbers(map_of(order), reg, words, reg.address);
  EXPECT_TRUE(values) << values.error().message;
  return values ? *values : std::vector<double>{};
}

TEST(RegisterCodec, F32InBothWordOrders) {
  const Register f = entry(ValueType::f32, 2);
  // 1.5 = 0x3FC00000, -2.25 = 0xC0100000
  EXPECT_EQ(encode(WordOrder::big, f, {1.5, -2.25}), (Words{0x3FC0, 0x0000, 0xC010, 0x0000}));
  EXPECT_EQ(encode(WordOrder::little, f, {1.5, -2.25}), (Words{0x0000, 0x3FC0, 0x0000, 0xC010}));
  EXPECT_EQ(decode(WordOrder::big, f, {0x3FC0, 0x0000, 0xC010, 0x0000}),
            (std::vector<double>{1.5, -2.25}));
  EXPECT_EQ(decode(WordOrder::little, f, {0x0000, 0x3FC0, 0x0000, 0xC010}),
            (std::vector<double>{1.5, -2.25}));
  // 0.1 rounds to the nearest float, 0x3DCCCCCD.
  EXPECT_EQ(encode(WordOrder::big, entry(ValueType::f32), {0.1}), (Words{0x3DCC, 0xCCCD}));
}

TEST(RegisterCodec, ThirtyTwoBitIntegersInBothWordOrders) {
  EXPECT_EQ(encode(WordOrder::big, entry(ValueType::u32), {305419896}), (Words{0x1234, 0x5678}));
  EXPECT_EQ(encode(WordOrder::little, entry(ValueType::u32), {305419896}), (Words{0x5678, 0x1234}));
  EXPECT_EQ(encode(WordOrder::big, entry(ValueType::i32), {-2}), (Words{0xFFFF, 0xFFFE}));
  EXPECT_EQ(encode(WordOrder::little, entry(ValueType::i32), {-2}), (Words{0xFFFE, 0xFFFF}));
  EXPECT_EQ(decode(WordOrder::big, entry(ValueType::i32), {0x8000, 0x0000}),
            (std::vector<double>{-2147483648.0}));
  EXPECT_EQ(decode(WordOrder::little, entry(ValueType::u32), {0xFFFF, 0xFFFF}),
            (std::vector<double>{4294967295.0}));
}

TEST(RegisterCodec, SixteenBitIntegersAndTheirRanges) {
  EXPECT_EQ(encode(WordOrder::big, entry(ValueType::u16), {65535}), (Words{0xFFFF}));
  EXPECT_EQ(encode(WordOrder::big, entry(ValueType::i16, 2), {-1, -32768}),
            (Words{0xFFFF, 0x8000}));
  EXPECT_EQ(decode(WordOrder::big, entry(ValueType::i16), {0x8000}), (std::vector<double>{-32768}));
  EXPECT_EQ(decode(WordOrder::big, entry(ValueType::u16), {0x8000}), (std::vector<double>{32768}));
  const RegisterMap map = map_of(WordOrder::big);
  const std::vector<double> too_big = {65536};
  auto refused = encode_numbers(map, entry(ValueType::u16), too_big);
  ASSERT_FALSE(refused);
  EXPECT_EQ(refused.error().code, ErrorCode::InvalidInput);
  EXPECT_NE(refused.error().message.find("outside the u16 range"), std::string::npos)
      << refused.error().message;
  const std::vector<double> negative = {-1};
  EXPECT_FALSE(encode_numbers(map, entry(ValueType::u32), negative));
  const std::vector<double> low = {-32769};
  EXPECT_FALSE(encode_numbers(map, entry(ValueType::i16), low));
  const std::vector<double> nan = {NAN};
  EXPECT_FALSE(encode_numbers(map, entry(ValueType::f32), nan));
  const std::vector<double> huge = {1e39};
  EXPECT_FALSE(encode_numbers(map, entry(ValueType::f32), huge));
  const std::vector<double> two = {1, 2};
  EXPECT_FALSE(encode_numbers(map, entry(ValueType::u16), two)) << "count is 1";
}

TEST(RegisterCodec, ScaleGivesEngineeringUnits) {
  const Register tenths = entry(ValueType::i16, 2, 0.1);
  EXPECT_EQ(encode(WordOrder::big, tenths, {23.4, -12.5}), (Words{0x00EA, 0xFF83}));
  const auto back = decode(WordOrder::big, tenths, {0x00EA, 0xFF83});
  ASSERT_EQ(back.size(), 2u);
  EXPECT_DOUBLE_EQ(back[0], 23.4);
  EXPECT_DOUBLE_EQ(back[1], -12.5);
  // 3276.8 in tenths is 32768: one past i16.
  const std::vector<double> over = {3276.8, 0};
  EXPECT_FALSE(encode_numbers(map_of(WordOrder::big), tenths, over));
}

TEST(RegisterCodec, DecodesAnEntryOutOfALargerBlock) {
  const Register u = entry(ValueType::u32, 1, 1.0, 12);
  const Words block = {0, 0, 0xAAAA, 0x0001, 0x0002, 0};  // block from address 10
  auto values = decode_numbers(map_of(WordOrder::big), u, block, 10);
  ASSERT_TRUE(values) << values.error().message;
  EXPECT_EQ(*values, (std::vector<double>{0xAAAA0001u}));
  auto short_block = decode_numbers(map_of(WordOrder::big), u, block, 9);
  ASSERT_TRUE(short_block);
  EXPECT_EQ(*short_block, (std::vector<double>{65538})) << "0x00010002, from index 3";
  auto outside = decode_numbers(map_of(WordOrder::big), u, block, 13);
  ASSERT_FALSE(outside);
  EXPECT_NE(outside.error().message.find("does not cover addresses 12..13"), std::string::npos)
      << outside.error().message;
}

TEST(RegisterCodec, AsciiIsTwoCharactersARegisterHighByteFirst) {
  const Register text = entry(ValueType::ascii, 3);
  auto words = encode_text(text, "AB C");
  ASSERT_TRUE(words);
  EXPECT_EQ(*words, (Words{0x4142, 0x2043, 0x0000}));
  EXPECT_EQ(*decode_text(text, *words, 0), "AB C");
  EXPECT_EQ(*decode_text(text, Words{0x5031, 0x0000, 0x4142}, 0), "P1") << "ends at the first NUL";
  EXPECT_EQ(*decode_text(text, Words{0x4142, 0x4344, 0x4546}, 0), "ABCDEF");
  EXPECT_FALSE(encode_text(text, "ABCDEFG")) << "seven characters in three registers";
  EXPECT_FALSE(encode_text(text, "A\nB"));
  EXPECT_FALSE(encode_text(entry(ValueType::u16), "A"));
}

TEST(RegisterCodec, BitsAreOneByteEach) {
  const Register bits = entry(ValueType::boolean, 3, 1.0, 5);
  bool raw[3] = {true, false, true};
  auto encoded = encode_bits(bits, raw);
  ASSERT_TRUE(encoded);
  EXPECT_EQ(*encoded, (std::vector<std::uint8_t>{1, 0, 1}));
  const std::vector<std::uint8_t> block = {0, 0, 1, 0, 0, 7, 0, 1};  // from address 3
  auto decoded = decode_bits(bits, block, 3);
  ASSERT_TRUE(decoded) << decoded.error().message;
  EXPECT_EQ(*decoded, (std::vector<bool>{true, false, false})) << "bits 5, 6, 7 are block[2..4]";
  EXPECT_FALSE(decode_bits(bits, block, 6));
  const std::vector<double> numbers = {1};
  EXPECT_FALSE(encode_numbers(map_of(WordOrder::big), bits, numbers));
}

TEST(RegisterCodec, SplitsTransfersAtTheProtocolLimits) {
  using B = std::vector<Block>;
  EXPECT_EQ(*split_transfer(Table::holding, Transfer::read, 0, 300),
            (B{{0, 125}, {125, 125}, {250, 50}}));
  EXPECT_EQ(*split_transfer(Table::input, Transfer::read, 1000, 125), (B{{1000, 125}}));
  EXPECT_EQ(*split_transfer(Table::holding, Transfer::write, 110, 300),
            (B{{110, 123}, {233, 123}, {356, 54}}));
  EXPECT_EQ(*split_transfer(Table::coil, Transfer::read, 0, 4001),
            (B{{0, 2000}, {2000, 2000}, {4000, 1}}));
  EXPECT_EQ(*split_transfer(Table::coil, Transfer::write, 10, 2000), (B{{10, 1968}, {1978, 32}}));
  EXPECT_EQ(*split_transfer(Table::discrete, Transfer::read, 0, 2000), (B{{0, 2000}}));
  EXPECT_EQ(*split_transfer(Table::holding, Transfer::read, 65410, 126),
            (B{{65410, 125}, {65535, 1}}));
  EXPECT_FALSE(split_transfer(Table::holding, Transfer::read, 65411, 126));
  EXPECT_FALSE(split_transfer(Table::holding, Transfer::read, 0, 0));
  EXPECT_FALSE(split_transfer(Table::input, Transfer::write, 0, 1));
  EXPECT_FALSE(split_transfer(Table::discrete, Transfer::write, 0, 1));
}

TEST(RegisterCodec, Crc32IsZlibs) {
  const std::string check = "123456789";
  const std::vector<std::uint8_t> bytes(check.begin(), check.end());
  EXPECT_EQ(crc32(bytes), 0xCBF43926u);
  EXPECT_EQ(crc32(std::span(bytes).subspan(8), crc32(std::span(bytes).first(8))), 0xCBF43926u);
  EXPECT_EQ(crc32(std::span<const std::uint8_t>()), 0u);
  // "12345678" as four registers, high byte first.
  EXPECT_EQ(crc32_registers(Words{0x3132, 0x3334, 0x3536, 0x3738}), 0x9AE0DAAFu);
}

}  // namespace
}  // namespace hullform::drivers
