// Loading and validating register maps: every mistake names the file and line (and, for a
// conflict, both entries); the shipped maps load and carry what drivers and daemon rely on.

#include "hullform/drivers/register_map.hpp"

#include <gtest/gtest.h>

#include <string>

namespace hullform::drivers {
namespace {

const std::string kDir = HULLFORM_REGISTERS_DIR;

// A map with one u16 at holding 0 and `more` appended to its register list.
std::string map_with(const std::string& more) {
  return "device: test\nword_order: big\nregisters:\n"
         "  - {name: first, table: holding, address: 0, type: u16, access: rw}\n" +
         more;
}

TEST(RegisterMap, LoadsEveryField) {
  auto map = parse_register_map(
      map_with("  - name: temp\n    table: input\n    address: 10\n    type: i16\n"
               "    count: 4\n    scale: 0.1\n    unit: degC\n    access: r\n"
               "    description: \"coil temperatures\"\n"),
      "m.yaml");
  ASSERT_TRUE(map) << map.error().message;
  EXPECT_EQ(map->device, "test");
  EXPECT_EQ(map->word_order, WordOrder::big);
  ASSERT_EQ(map->registers.size(), 2u);
  const Register& t = map->registers[1];
  EXPECT_EQ(t.name, "temp");
  EXPECT_EQ(t.table, Table::input);
  EXPECT_EQ(t.address, 10);
  EXPECT_EQ(t.type, ValueType::i16);
  EXPECT_EQ(t.count, 4);
  EXPECT_EQ(t.scale, 0.1);
  EXPECT_EQ(t.unit, "degC");
  EXPECT_EQ(t.access, Access::read);
  EXPECT_EQ(t.description, "coil temperatures");
  EXPECT_EQ(t.line, 5);
  EXPECT_EQ(t.size(), 4);
  EXPECT_EQ(map->find("temp"), &t);
  EXPECT_EQ(map->get("none").error().code, ErrorCode::NotFound);
}

struct Mistake {
  const char* name;
  std::string text;
  const char* message;  // the start of the message
};

class RegisterMapMistake : public ::testing::TestWithParam<Mistake> {};

TEST_P(RegisterMapMistake, IsAnErrorNamingFileAndLine) {
  const Mistake& m = GetParam();
  auto map = parse_register_map(m.text, "m.yaml");
  ASSERT_FALSE(map);
  EXPECT_EQ(map.error().code, ErrorCode::InvalidConfig);
  EXPECT_EQ(map.error().message.rfind(m.message, 0), 0u) << map.error().message;
}

INSTANTIATE_TEST_SUITE_P(
    RegisterMap, RegisterMapMistake,
    ::testing::Values(
        Mistake{"Overlap",
                map_with("  - {name: wide, table: holding, address: 0, type: u32, access: rw}\n"),
                "m.yaml:5: register 'wide' (holding 0..1) overlaps 'first' (holding 0) at "
                "m.yaml:4"},
        Mistake{"OverlapInsideAnArray",
                map_with("  - {name: arr, table: holding, address: 10, type: f32, count: 3, "
                         "access: rw}\n  - {name: late, table: holding, address: 15, type: u16, "
                         "access: rw}\n"),
                "m.yaml:6: register 'late' (holding 15) overlaps 'arr' (holding 10..15) at "
                "m.yaml:5"},
        Mistake{"SameAddressOtherTableIsFine",  // not an error: checked below as valid
                map_with("  - {name: x, table: input, address: 0, type: u16, access: r}\n"
                         "  - {name: x, table: coil, address: 0, type: bool, access: rw}\n"),
                "m.yaml:6: duplicate register name 'x' (first at m.yaml:5)"},
        Mistake{"BeyondTheAddressSpace",
                map_with("  - {name: end, table: input, address: 65535, type: u32, access: r}\n"),
                "m.yaml:5: register 'end' (input 65535..65536) ends beyond address 65535"},
        Mistake{"AddressTooLarge",
                map_with("  - {name: far, table: input, address: 65536, type: u16, access: r}\n"),
                "m.yaml:5:40: address: 65536 is outside [0, 65535]"},
        Mistake{"UnknownTable",
                map_with("  - {name: t, table: holdings, address: 5, type: u16, access: r}\n"),
                "m.yaml:5:22: table: expected holding, input, coil or discrete, found "
                "'holdings' (did you mean 'holding'?)"},
        Mistake{"UnknownType",
                map_with("  - {name: t, table: input, address: 5, type: f64, access: r}\n"),
                "m.yaml:5:47: type: expected u16, i16, u32, i32, f32, bool or ascii, found 'f64'"},
        Mistake{"BoolInARegisterTable",
                map_with("  - {name: flag, table: holding, address: 5, type: bool, access: rw}\n"),
                "m.yaml:5: register 'flag' of type bool cannot live in the holding table"},
        Mistake{"NumberInACoil",
                map_with("  - {name: n, table: coil, address: 5, type: u16, access: rw}\n"),
                "m.yaml:5: register 'n' of type u16 cannot live in the coil table"},
        Mistake{"WritableInput",
                map_with("  - {name: w, table: input, address: 5, type: u16, access: rw}\n"),
                "m.yaml:5: register 'w' is rw, but the input table cannot be written"},
        Mistake{"BadName",
                map_with("  - {name: Bad-Name, table: input, address: 5, type: u16, access: r}\n"),
                "m.yaml:5:12: name: expected [a-z0-9_]+, found 'Bad-Name'"},
        Mistake{"NameNotAString",
                map_with("  - {name: [a], table: input, address: 5, type: u16, access: r}\n"),
                "m.yaml:5:12: name: expected a string, found a list"},
        Mistake{"MissingKey", map_with("  - {name: m, table: input, type: u16, access: r}\n"),
                "m.yaml:5:5: registers[1]: missing key 'address'"},
        Mistake{"UnknownKey",
                map_with("  - {name: m, table: input, adress: 1, type: u16, access: r}\n"),
                "m.yaml:5:29: unknown key 'adress' in registers[1] (known: name, table, address"},
        Mistake{
            "CountZero",
            map_with("  - {name: m, table: input, address: 1, type: u16, count: 0, access: r}\n"),
            "m.yaml:5:59: count: 0 is outside [1, 65536]"},
        Mistake{"ScaleOnText",
                map_with("  - {name: m, table: input, address: 1, type: ascii, count: 2, "
                         "scale: 2, access: r}\n"),
                "m.yaml:5:71: scale: type ascii has no scale"},
        Mistake{"BadAccess",
                map_with("  - {name: m, table: input, address: 1, type: u16, access: w}\n"),
                "m.yaml:5:60: access: expected r or rw, found 'w'"},
        Mistake{"BadWordOrder",
                "device: d\nword_order: middle\nregisters:\n  - {name: a, table: input, "
                "address: 0, type: u16, access: r}\n",
                "m.yaml:2:13: word_order: expected big or little, found 'middle'"},
        Mistake{"NoRegisters", "device: d\nword_order: big\nregisters: []\n",
                "m.yaml:3:12: registers: expected at least one register"},
        Mistake{"TwoDocuments", map_with("---\ndevice: other\n"),
                "m.yaml:5:1: expected one YAML document, found a second one"},
        Mistake{"NotAMapping", "- 1\n", "m.yaml:1:1: the register map: expected a mapping"}),
    [](const ::testing::TestParamInfo<Mistake>& param_info) {
      return std::string(param_info.param.name);
    });

TEST(RegisterMap, TheSameAddressInAnotherTableIsNoOverlap) {
  auto map = parse_register_map(
      map_with("  - {name: x, table: input, address: 0, type: u16, access: r}\n"
               "  - {name: y, table: coil, address: 0, type: bool, access: rw}\n"
               "  - {name: z, table: discrete, address: 0, type: bool, count: 16, access: r}\n"),
      "m.yaml");
  EXPECT_TRUE(map) << map.error().message;
}

TEST(RegisterMap, MissingFileIsNotFound) {
  EXPECT_EQ(load_register_map(kDir + "/none.yaml").error().code, ErrorCode::NotFound);
}

// === The shipped maps

class ShippedMap : public ::testing::TestWithParam<const char*> {};

TEST_P(ShippedMap, LoadsAndEveryEnumerationIsReadable) {
  auto map = load_register_map(kDir + "/" + GetParam() + ".yaml");
  ASSERT_TRUE(map) << map.error().message;
  for (const char* name :
       {"command", "command_seq", "command_ack_seq", "command_result", "command_reason", "state",
        "alarm_word", "device_name", "map_version", "host_heartbeat"}) {
    SCOPED_TRACE(name);
    ASSERT_NE(map->find(name), nullptr);
  }
  // The command block is written in one request, the sequence number last.
  const Register& command = *map->find("command");
  const Register& seq = *map->find("command_seq");
  EXPECT_EQ(seq.table, Table::holding);
  EXPECT_EQ(seq.address, command.address + 1);
  EXPECT_FALSE(labels(command).empty());
  EXPECT_FALSE(labels(*map->find("state")).empty());
  EXPECT_TRUE(has_bit_labels(*map->find("alarm_word")));
  for (const Register& reg : map->registers) {
    if (reg.description.find("Codes:") != std::string::npos ||
        reg.description.find("Bits:") != std::string::npos) {
      EXPECT_FALSE(labels(reg).empty()) << reg.name;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(RegisterMap, ShippedMap, ::testing::Values("gantry", "head", "plc"));

TEST(RegisterMap, ThePlcMapCarriesWhatTheDaemonServes) {
  auto map = load_register_map(kDir + "/plc.yaml");
  ASSERT_TRUE(map) << map.error().message;
  for (const char* name : {"plc_heartbeat", "host_heartbeat", "command", "command_seq",
                           "command_ack_seq", "command_result", "plate_id", "state", "iteration",
                           "last_max_mm", "last_rms_mm", "alarm_word", "turn_over_request",
                           "turn_over_done", "heater_permission", "estop_ok", "plate_present"}) {
    EXPECT_NE(map->find(name), nullptr) << name;
  }
  EXPECT_EQ(map->find("plate_id")->type, ValueType::ascii);
  EXPECT_EQ(map->find("plate_id")->count, 16);
  EXPECT_EQ(map->find("last_max_mm")->type, ValueType::f32);
  EXPECT_EQ(map->find("plc_heartbeat")->access, Access::read_write);
  EXPECT_EQ(map->find("host_heartbeat")->access, Access::read);
  const Register& command = *map->find("command");
  for (const auto& [code, text] : std::vector<std::pair<int, const char*>>{{1, "Reset"},
                                                                           {2, "Start"},
                                                                           {3, "Stop"},
                                                                           {4, "Hold"},
                                                                           {5, "Unhold"},
                                                                           {8, "Abort"},
                                                                           {9, "Clear"}}) {
    EXPECT_EQ(label_text(command, code), text);
  }
  const Register& state = *map->find("state");
  EXPECT_EQ(label_text(state, 2), "Stopped");
  EXPECT_EQ(label_text(state, 4), "Idle");
  EXPECT_EQ(label_text(state, 6), "Execute");
  EXPECT_EQ(label_text(state, 9), "Aborted");
  EXPECT_EQ(label_text(state, 11), "Held");
  EXPECT_EQ(label_text(state, 17), "Complete");
  // The PLC writes plate_id and the command in one request: plate_id ends where command starts.
  EXPECT_EQ(map->find("plate_id")->last_address() + 1, command.address);
}

TEST(RegisterMap, TheGantryPageIsReadInBlocksWithinTheLimit) {
  auto map = load_register_map(kDir + "/gantry.yaml");
  ASSERT_TRUE(map) << map.error().message;
  const Register& echo = *map->find("scan_page_echo");
  const Register& profile = *map->find("scan_page_profile");
  const Register& xyz = *map->find("scan_page_xyz_mm");
  const Block page = span_of(echo, profile);
  EXPECT_EQ(page.address, 1000);
  EXPECT_EQ(page.count, 1124);
  EXPECT_EQ(xyz.count, 3 * profile.count);
  auto blocks = split_transfer(Table::input, Transfer::read, page.address, page.count);
  ASSERT_TRUE(blocks);
  EXPECT_EQ(blocks->size(), 9u);
  for (const Block& b : *blocks) EXPECT_LE(b.count, kMaxReadRegisters);
}

TEST(RegisterMap, TheHeadPassBufferHoldsAHundredVertices) {
  auto map = load_register_map(kDir + "/head.yaml");
  ASSERT_TRUE(map) << map.error().message;
  EXPECT_EQ(map->find("pass_path_mm")->count, 300);
  EXPECT_EQ(map->find("pass_speed_mm_s")->count, 99);
  for (const char* name :
       {"job_id", "job_pass_count", "job_crc32", "stored_job_id", "stored_pass_count",
        "stored_job_crc32", "run_job_id", "run_pass_index", "run_fraction", "last_done_pass",
        "heater_on", "estop_ok", "heater_permission", "watchdog_timeout_ms"}) {
    EXPECT_NE(map->find(name), nullptr) << name;
  }
  EXPECT_EQ(label_text(*map->find("alarm_word"), 0b11), "e-stop, host heartbeat lost");
  EXPECT_EQ(label_text(*map->find("alarm_word"), 1 << 12), "bit 12");
  EXPECT_EQ(label_text(*map->find("state"), 42), "code 42");
}

TEST(RegisterMap, ALongNumberInADescriptionIsNoCode) {
  Register reg;
  reg.description = "Codes: 99999999999999999999 = huge; 7 = seven; 123456 = six digits";
  const std::vector<Label> found = labels(reg);
  ASSERT_EQ(found.size(), 1u);
  EXPECT_EQ(found[0].value, 7);
  EXPECT_EQ(found[0].text, "seven");
}

}  // namespace
}  // namespace hullform::drivers
