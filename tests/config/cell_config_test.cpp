// The cell configuration: the shipped example, --set overrides checked like the file, and
// errors naming FILE:LINE:COL and the key.

#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "hullform/config/cell.hpp"

namespace {

namespace fs = std::filesystem;
using hullform::ErrorCode;
using hullform::config::CellConfig;
using hullform::config::parse_cell_config;
using hullform::config::Transport;

const fs::path kRegisters = HULLFORM_REGISTERS_DIR;
const fs::path kExample = fs::path(HULLFORM_CONFIG_DIR) / "examples" / "sim-cell.yaml";

// A cell file in the examples folder's place, so its maps resolve like the example's.
hullform::Result<CellConfig> parse(const std::string& text,
                                   const std::vector<std::string>& overrides = {}) {
  return parse_cell_config(text, "cell.yaml", kExample.parent_path(), overrides);
}

const char* kTwoDevices =
    "cell: {name: cell-1}\n"
    "devices:\n"
    "  gantry:\n"
    "    transport: tcp\n"
    "    host: 127.0.0.1\n"
    "    port: 1502\n"
    "    unit: 1\n"
    "    map: ../registers/gantry.yaml\n"
    "    response_timeout_ms: 300\n"
    "  head:\n"
    "    transport: rtu\n"
    "    serial: /dev/ttyUSB0\n"
    "    baud: 115200\n"
    "    parity: E\n"
    "    data_bits: 8\n"
    "    stop_bits: 1\n"
    "    unit: 2\n"
    "    map: ../registers/head.yaml\n";

TEST(CellConfig, TheShippedExampleLoadsWithBothDevicesAndTheirMaps) {
  auto cell = hullform::config::load_cell_config(kExample);
  ASSERT_TRUE(cell) << cell.error().message;
  EXPECT_EQ(cell->name, "sim-cell");
  ASSERT_EQ(cell->devices.size(), 2u);
  const auto* gantry = cell->find("gantry");
  ASSERT_NE(gantry, nullptr);
  EXPECT_EQ(gantry->transport, Transport::tcp);
  EXPECT_EQ(gantry->host, "127.0.0.1");
  EXPECT_EQ(fs::canonical(gantry->map), fs::canonical(kRegisters / "gantry.yaml"));
  EXPECT_EQ(fs::canonical(cell->find("head")->map), fs::canonical(kRegisters / "head.yaml"));
}

TEST(CellConfig, EveryKeyOfTcpAndRtuDevicesIsRead) {
  auto cell = parse(kTwoDevices);
  ASSERT_TRUE(cell) << cell.error().message;
  const auto& g = *cell->find("gantry");
  EXPECT_EQ(g.port, 1502);
  EXPECT_EQ(g.unit, 1);
  EXPECT_EQ(g.response_timeout_ms, 300);
  EXPECT_EQ(g.endpoint(), "tcp 127.0.0.1:1502 unit 1");
  const auto& h = *cell->find("head");
  EXPECT_EQ(h.transport, Transport::rtu);
  EXPECT_EQ(h.serial, "/dev/ttyUSB0");
  EXPECT_EQ(h.baud, 115200);
  EXPECT_EQ(h.parity, 'E');
  EXPECT_EQ(h.unit, 2);
  EXPECT_EQ(h.endpoint(), "rtu /dev/ttyUSB0 unit 2");
  EXPECT_FALSE(h.rs485);
  auto rs485 = parse(kTwoDevices, {"devices.head.rs485=true"});
  ASSERT_TRUE(rs485) << rs485.error().message;
  EXPECT_TRUE(rs485->find("head")->rs485);
}

TEST(CellConfig, SetOverridesAValueAndAddsAMissingOne) {
  auto cell = parse(kTwoDevices, {"devices.gantry.port=40124", "devices.head.baud=9600",
                                  "cell.name=night-shift", "devices.gantry.host=::1"});
  ASSERT_TRUE(cell) << cell.error().message;
  EXPECT_EQ(cell->find("gantry")->port, 40124);
  EXPECT_EQ(cell->find("head")->baud, 9600);
  EXPECT_EQ(cell->name, "night-shift");
  EXPECT_EQ(cell->find("gantry")->endpoint(), "tcp [::1]:40124 unit 1");
  auto added = parse(kTwoDevices, {"devices.head.response_timeout_ms=50"});
  ASSERT_TRUE(added) << added.error().message;
  EXPECT_EQ(added->find("head")->response_timeout_ms, 50);
}

TEST(CellConfig, ABadSetValueIsCheckedLikeTheFileAndNamesTheSet) {
  auto cell = parse(kTwoDevices, {"devices.gantry.port=abc"});
  ASSERT_FALSE(cell);
  EXPECT_EQ(cell.error().code, ErrorCode::InvalidConfig);
  EXPECT_EQ(cell.error().message,
            "--set devices.gantry.port=abc: devices.gantry.port: expected an integer, found "
            "'abc'");
  auto range = parse(kTwoDevices, {"devices.gantry.port=70000"});
  ASSERT_FALSE(range);
  EXPECT_EQ(range.error().message,
            "--set devices.gantry.port=70000: devices.gantry.port: 70000 is outside [1, 65535]");
}

TEST(CellConfig, AnUnknownSetKeyListsTheKnownOnes) {
  auto cell = parse(kTwoDevices, {"devices.head.prot=1"});
  ASSERT_FALSE(cell);
  EXPECT_EQ(cell.error().message,
            "--set devices.head.prot=1: unknown key 'prot' in devices.head (known: transport, "
            "host, port, unit, serial, baud, parity, data_bits, stop_bits, rs485, map, "
            "response_timeout_ms; did you mean 'port'?)");
  auto device = parse(kTwoDevices, {"devices.plc.port=1"});
  ASSERT_FALSE(device);
  EXPECT_NE(device.error().message.find("unknown key 'plc' in devices (known: gantry, head"),
            std::string::npos)
      << device.error().message;
  auto no_value = parse(kTwoDevices, {"devices.head.port"});
  ASSERT_FALSE(no_value);
  EXPECT_EQ(no_value.error().message, "--set devices.head.port: expected dotted.key=value");
  auto section = parse(kTwoDevices, {"devices.head=1"});
  ASSERT_FALSE(section);
  EXPECT_NE(section.error().message.find("--set devices.head=1: --set takes a key holding one"),
            std::string::npos)
      << section.error().message;
}

TEST(CellConfig, AnUnknownKeyInTheFileNamesItsLineAndColumnAndTheKnownKeys) {
  std::string text = kTwoDevices;
  text.replace(text.find("    port: 1502"), 14, "    prot: 1502");
  auto cell = parse(text);
  ASSERT_FALSE(cell);
  EXPECT_EQ(cell.error().code, ErrorCode::InvalidConfig);
  EXPECT_EQ(cell.error().message.rfind("cell.yaml:6:5: unknown key 'prot' in devices.gantry "
                                       "(known: transport, host, port,",
                                       0),
            0u)
      << cell.error().message;
  EXPECT_NE(cell.error().message.find("did you mean 'port'?"), std::string::npos);
  auto top = parse(std::string(kTwoDevices) + "plcs: {}\n");
  ASSERT_FALSE(top);
  EXPECT_EQ(top.error().message,
            "cell.yaml:19:1: unknown key 'plcs' in the cell file (known: cell, devices, plc, "
            "designs_dir, store, control, cycle; did you mean 'plc'?)");
}

TEST(CellConfig, ValuesOutOfRangeOrMisplacedNameTheirPlaceAndKey) {
  std::string text = kTwoDevices;
  text.replace(text.find("response_timeout_ms: 300"), 24, "response_timeout_ms: 0");
  auto timeout = parse(text);
  ASSERT_FALSE(timeout);
  EXPECT_EQ(timeout.error().message,
            "cell.yaml:9:26: devices.gantry.response_timeout_ms: 0 is outside [10, 60000]");
  text = kTwoDevices;
  text.replace(text.find("parity: E"), 9, "parity: X");
  auto parity = parse(text);
  ASSERT_FALSE(parity);
  EXPECT_EQ(parity.error().message,
            "cell.yaml:14:13: devices.head.parity: expected N, E or O, found 'X'");
  auto tcp_key = parse(kTwoDevices, {"devices.head.port=502"});
  ASSERT_FALSE(tcp_key);
  EXPECT_EQ(tcp_key.error().message,
            "--set devices.head.port=502: devices.head.port: only for transport tcp (this "
            "device is rtu)");
  text = kTwoDevices;
  text.replace(text.find("    host: 127.0.0.1\n"), 20, "");
  auto no_host = parse(text);
  ASSERT_FALSE(no_host);
  EXPECT_EQ(no_host.error().message, "cell.yaml:4:5: devices.gantry: missing key 'host'");
}

TEST(CellConfig, AMissingMapIsNotFoundNamingThePathAndTheKey) {
  std::string text = kTwoDevices;
  text.replace(text.find("../registers/gantry.yaml"), 24, "../registers/nothing.yaml");
  auto cell = parse(text);
  ASSERT_FALSE(cell);
  EXPECT_EQ(cell.error().code, ErrorCode::NotFound);
  EXPECT_EQ(
      cell.error().message.rfind("cell.yaml:8:10: devices.gantry.map: no register map at ", 0), 0u)
      << cell.error().message;
  EXPECT_NE(cell.error().message.find("nothing.yaml"), std::string::npos);
}

TEST(CellConfig, ANonMappingOrEmptyFileIsRefused) {
  EXPECT_FALSE(parse(""));
  EXPECT_FALSE(parse("- a\n- b\n"));
  auto no_devices = parse("cell: {name: c}\n");
  ASSERT_FALSE(no_devices);
  EXPECT_NE(no_devices.error().message.find("missing key 'devices'"), std::string::npos);
  auto missing = hullform::config::load_cell_config("/nonexistent/cell.yaml");
  ASSERT_FALSE(missing);
  EXPECT_EQ(missing.error().code, ErrorCode::NotFound);
}

}  // namespace
