// The cell configuration: the shipped example, --set overrides checked like the file, and
// errors naming FILE:LINE:COL and the key; hullformd's sections and the plate files of
// designs_dir.

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <random>
#include <string>

#include "hullform/config/cell.hpp"
#include "hullform/config/yaml.hpp"

namespace {

namespace fs = std::filesystem;
using hullform::ErrorCode;
using hullform::config::CellConfig;
using hullform::config::parse_cell_config;
using hullform::config::Transport;

const fs::path kRegisters = HULLFORM_REGISTERS_DIR;
const fs::path kExample = fs::path(HULLFORM_CONFIG_DIR) / "examples" / "sim-cell.yaml";
const fs::path kScenarios = HULLFORM_SCENARIOS_DIR;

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
  EXPECT_EQ(fs::canonical(cell->base_dir), fs::canonical(kExample.parent_path()));
  ASSERT_TRUE(cell->plc.has_value());
  EXPECT_EQ(cell->plc->listen_host, "127.0.0.1");
  EXPECT_EQ(cell->plc->listen_port, 1504);
  EXPECT_EQ(cell->plc->heartbeat_timeout_ms, 1000);
  EXPECT_EQ(fs::canonical(cell->plc->map), fs::canonical(kRegisters / "plc.yaml"));
  EXPECT_EQ(fs::canonical(cell->designs_dir), fs::canonical(kScenarios / "designs"));
  EXPECT_EQ(cell->store.dir, "/tmp/hullform-sim/store");
  EXPECT_EQ(cell->control.socket, "/tmp/hullform-sim/control.sock");
  EXPECT_EQ(cell->control.operators_group, "hullform-op");
  EXPECT_EQ(cell->cycle.tolerance_max_mm, 10.0);
  EXPECT_EQ(cell->cycle.tolerance_rms_mm, 3.0);
  EXPECT_EQ(cell->cycle.max_iterations, 8);
  EXPECT_TRUE(cell->cycle.process_model.empty());
}

TEST(CellConfig, LoadingMakesTheBaseFolderAbsoluteWhateverTheWorkingFolder) {
  const fs::path before = fs::current_path();
  fs::current_path(kExample.parent_path());
  auto cell = hullform::config::load_cell_config("sim-cell.yaml");
  fs::current_path(before);
  ASSERT_TRUE(cell) << cell.error().message;
  EXPECT_TRUE(cell->base_dir.is_absolute()) << cell->base_dir;
  EXPECT_TRUE(cell->plc->map.is_absolute()) << cell->plc->map;
  EXPECT_TRUE(fs::is_regular_file(cell->plc->map));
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
            "designs_dir, store, control, cycle, scan; did you mean 'plc'?)");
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

// === hullformd's sections

// A folder of its own for files a test writes, removed at the end.
class TempDir {
 public:
  TempDir()
      : path_(fs::temp_directory_path() /
              ("hullform-cell-test-" + std::to_string(getpid()) + "-" + std::to_string(next_++))) {
    fs::remove_all(path_);
    fs::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  [[nodiscard]] const fs::path& path() const { return path_; }
  void write(const fs::path& relative, const std::string& text) const {
    fs::create_directories((path_ / relative).parent_path());
    std::ofstream(path_ / relative) << text;
  }

 private:
  static inline int next_ = 0;
  fs::path path_;
};

// kTwoDevices with `extra` appended.
std::string with(const std::string& extra) { return std::string(kTwoDevices) + extra; }

TEST(CellConfig, WithoutTheDaemonSectionsEveryDefaultHolds) {
  auto cell = parse(kTwoDevices);
  ASSERT_TRUE(cell) << cell.error().message;
  EXPECT_FALSE(cell->plc.has_value());
  EXPECT_TRUE(cell->designs_dir.empty());
  EXPECT_EQ(cell->store.dir, "/var/lib/hullform");
  EXPECT_EQ(cell->control.socket, "/run/hullform/control.sock");
  EXPECT_EQ(cell->control.operators_group, "hullform-op");
  EXPECT_EQ(cell->cycle.tolerance_max_mm, 10.0);
  EXPECT_EQ(cell->cycle.tolerance_rms_mm, 3.0);
  EXPECT_EQ(cell->cycle.max_iterations, 8);
  EXPECT_TRUE(cell->cycle.process_model.empty());
  EXPECT_EQ(cell->base_dir, kExample.parent_path());
  // A section given with only some keys keeps the defaults of the others.
  auto partial =
      parse(with("plc: {map: ../registers/plc.yaml}\ncycle: {tolerance: {rms_mm: 2}}\n"));
  ASSERT_TRUE(partial) << partial.error().message;
  ASSERT_TRUE(partial->plc.has_value());
  EXPECT_EQ(partial->plc->listen_host, "127.0.0.1");
  EXPECT_EQ(partial->plc->listen_port, 1503);
  EXPECT_EQ(partial->plc->heartbeat_timeout_ms, 1000);
  EXPECT_EQ(partial->cycle.tolerance_max_mm, 10.0);
  EXPECT_EQ(partial->cycle.tolerance_rms_mm, 2.0);
}

TEST(CellConfig, EveryDaemonKeyIsReadAndRelativePathsResolveAgainstTheCellFilesFolder) {
  const TempDir dir;
  dir.write("designs/PL-1.yaml", "design: plate.yaml\n");
  dir.write("models/line-heating.yaml", "angle_gain: 1\n");
  fs::copy_file(kRegisters / "plc.yaml", dir.path() / "plc.yaml");
  std::string text = kTwoDevices;
  for (const char* device : {"gantry", "head"}) {
    const std::string relative = std::string("../registers/") + device + ".yaml";
    text.replace(text.find(relative), relative.size(),
                 (kRegisters / (device + std::string(".yaml"))).string());
  }
  text +=
      "plc: {listen_host: ::1, listen_port: 0, map: plc.yaml, heartbeat_timeout_ms: 250}\n"
      "designs_dir: designs\n"
      "store: {dir: state}\n"
      "control: {socket: run/control.sock, operators_group: forming}\n"
      "cycle:\n"
      "  tolerance: {max_mm: 4.5, rms_mm: 1.25}\n"
      "  max_iterations: 3\n"
      "  process_model: models/line-heating.yaml\n";
  auto cell = parse_cell_config(text, "cell.yaml", dir.path());
  ASSERT_TRUE(cell) << cell.error().message;
  ASSERT_TRUE(cell->plc.has_value());
  EXPECT_EQ(cell->plc->listen_host, "::1");
  EXPECT_EQ(cell->plc->listen_port, 0);  // any free port
  EXPECT_EQ(cell->plc->map, dir.path() / "plc.yaml");
  EXPECT_EQ(cell->plc->heartbeat_timeout_ms, 250);
  EXPECT_EQ(cell->designs_dir, dir.path() / "designs");
  EXPECT_EQ(cell->store.dir, dir.path() / "state");
  EXPECT_EQ(cell->control.socket, dir.path() / "run/control.sock");
  EXPECT_EQ(cell->control.operators_group, "forming");
  EXPECT_EQ(cell->cycle.tolerance_max_mm, 4.5);
  EXPECT_EQ(cell->cycle.tolerance_rms_mm, 1.25);
  EXPECT_EQ(cell->cycle.max_iterations, 3);
  EXPECT_EQ(cell->cycle.process_model, dir.path() / "models/line-heating.yaml");
  EXPECT_EQ(cell->base_dir, dir.path());
  // Absolute paths stay as they are.
  auto absolute = parse_cell_config(text, "cell.yaml", dir.path(),
                                    {"store.dir=/srv/hullform", "control.socket=/run/h.sock"});
  ASSERT_TRUE(absolute) << absolute.error().message;
  EXPECT_EQ(absolute->store.dir, "/srv/hullform");
  EXPECT_EQ(absolute->control.socket, "/run/h.sock");
  // A null or empty process_model is the built-in constants.
  auto empty_model = parse(with("cycle: {process_model: }\n"));
  ASSERT_TRUE(empty_model) << empty_model.error().message;
  EXPECT_TRUE(empty_model->cycle.process_model.empty());
}

TEST(CellConfig, TheScanAreaAndAnEmptyOperatorsGroupAreRead) {
  auto cell =
      parse(with("scan: {area_mm: [-100, -1200.5, 1700, 600], line_spacing_mm: 20, "
                 "point_spacing_mm: 5, noise_mm: 0.3}\ncontrol: {operators_group: ''}\n"));
  ASSERT_TRUE(cell) << cell.error().message;
  EXPECT_EQ(cell->scan.area_mm, (std::array<double, 4>{-100, -1200.5, 1700, 600}));
  EXPECT_EQ(cell->scan.line_spacing_mm, 20);
  EXPECT_EQ(cell->scan.point_spacing_mm, 5);
  EXPECT_EQ(cell->scan.noise_mm, 0.3);
  // An empty group: root alone may command.
  EXPECT_EQ(cell->control.operators_group, "");
  auto set = parse(with(""), {"scan.noise_mm=0.8", "control.operators_group="});
  ASSERT_TRUE(set) << set.error().message;
  EXPECT_EQ(set->scan.noise_mm, 0.8);
  EXPECT_EQ(set->control.operators_group, "");
}

TEST(CellConfig, DaemonValuesOutOfRangeNameTheirPlaceAndKey) {
  auto expect_error = [](const std::string& text, const std::string& message) {
    auto cell = parse(text);
    ASSERT_FALSE(cell) << text;
    EXPECT_EQ(cell.error().code, ErrorCode::InvalidConfig);
    EXPECT_EQ(cell.error().message, message);
  };
  expect_error(with("cycle: {tolerance: {max_mm: 0}}\n"),
               "cell.yaml:19:29: cycle.tolerance.max_mm: expected a number > 0, found '0'");
  expect_error(with("cycle: {tolerance: {rms_mm: -1}}\n"),
               "cell.yaml:19:29: cycle.tolerance.rms_mm: expected a number > 0, found '-1'");
  expect_error(with("cycle: {tolerance: {rms_mm: .nan}}\n"),
               "cell.yaml:19:29: cycle.tolerance.rms_mm: expected a finite number, found '.nan'");
  expect_error(with("cycle: {max_iterations: 0}\n"),
               "cell.yaml:19:25: cycle.max_iterations: 0 is outside [1, 100]");
  expect_error(with("plc: {map: ../registers/plc.yaml, heartbeat_timeout_ms: -5}\n"),
               "cell.yaml:19:57: plc.heartbeat_timeout_ms: -5 is outside [1, 60000]");
  expect_error(with("plc: {map: ../registers/plc.yaml, listen_port: 65536}\n"),
               "cell.yaml:19:48: plc.listen_port: 65536 is outside [0, 65535]");
  expect_error(with("plc: {map: ../registers/plc.yaml, listen_host: ''}\n"),
               "cell.yaml:19:48: plc.listen_host: empty");
  expect_error(with("plc: {listen_port: 1503}\n"), "cell.yaml:19:6: plc: missing key 'map'");
  expect_error(with("plc:\n"),
               "cell.yaml:20:1: plc: expected a mapping of keys, found nothing (null)");
  expect_error(with("scan: {area_mm: [0, 0, 100]}\n"),
               "cell.yaml:19:17: scan.area_mm: expected 4 numbers, found 3");
  expect_error(with("scan: {area_mm: [100, 0, 0, 100]}\n"),
               "cell.yaml:19:17: scan.area_mm: expected [x0, y0, x1, y1] with x1 > x0 and y1 > y0");
  expect_error(with("scan: {line_spacing_mm: 0}\n"),
               "cell.yaml:19:25: scan.line_spacing_mm: 0 is outside [0.5, 1000]");
  expect_error(with("store: {dir: [a]}\n"),
               "cell.yaml:19:14: store.dir: expected a string, found a list");
  expect_error(with("designs_dir: ''\n"), "cell.yaml:19:14: designs_dir: empty");
  const std::string deep = "/tmp/" + std::string(110, 'd') + "/control.sock";
  auto socket = parse(with("control: {socket: " + deep + "}\n"));
  ASSERT_FALSE(socket);
  EXPECT_EQ(socket.error().message, "cell.yaml:19:19: control.socket: " + deep +
                                        " is 128 bytes, more than a Unix socket path holds (107)");
}

TEST(CellConfig, DaemonFilesThatDoNotExistAreNotFoundNamingThePathAndTheKey) {
  auto expect_missing = [](const std::string& text, const std::string& start,
                           const std::string& path) {
    auto cell = parse(text);
    ASSERT_FALSE(cell) << text;
    EXPECT_EQ(cell.error().code, ErrorCode::NotFound);
    EXPECT_EQ(cell.error().message.rfind(start, 0), 0u) << cell.error().message;
    EXPECT_NE(cell.error().message.find(path), std::string::npos) << cell.error().message;
  };
  expect_missing(with("plc: {map: ../registers/nothing.yaml}\n"),
                 "cell.yaml:19:12: plc.map: no register map at ", "registers/nothing.yaml");
  expect_missing(with("cycle: {process_model: models/none.yaml}\n"),
                 "cell.yaml:19:24: cycle.process_model: no process model at ",
                 "examples/models/none.yaml");
  expect_missing(with("designs_dir: no-such-folder\n"),
                 "cell.yaml:19:14: designs_dir: no folder at ", "examples/no-such-folder");
  expect_missing(with("designs_dir: sim-cell.yaml\n"),
                 "cell.yaml:19:14: designs_dir: no folder at ", "sim-cell.yaml");
}

TEST(CellConfig, SetReachesNestedDaemonKeysAndCreatesTheirSections) {
  auto cell =
      parse(kTwoDevices,
            {"cycle.tolerance.max_mm=5", "cycle.tolerance.rms_mm=1.5", "cycle.max_iterations=12",
             "plc.map=../registers/plc.yaml", "plc.listen_port=0", "plc.heartbeat_timeout_ms=300",
             "store.dir=/tmp/cell-store", "control.socket=/tmp/c.sock",
             "control.operators_group=night", "designs_dir=.", "cycle.process_model="});
  ASSERT_TRUE(cell) << cell.error().message;
  EXPECT_EQ(cell->cycle.tolerance_max_mm, 5.0);
  EXPECT_EQ(cell->cycle.tolerance_rms_mm, 1.5);
  EXPECT_EQ(cell->cycle.max_iterations, 12);
  ASSERT_TRUE(cell->plc.has_value());
  EXPECT_EQ(cell->plc->listen_port, 0);
  EXPECT_EQ(cell->plc->heartbeat_timeout_ms, 300);
  EXPECT_EQ(fs::canonical(cell->plc->map), fs::canonical(kRegisters / "plc.yaml"));
  EXPECT_EQ(cell->store.dir, "/tmp/cell-store");
  EXPECT_EQ(cell->control.socket, "/tmp/c.sock");
  EXPECT_EQ(cell->control.operators_group, "night");
  EXPECT_EQ(fs::canonical(cell->designs_dir), fs::canonical(kExample.parent_path()));
  EXPECT_TRUE(cell->cycle.process_model.empty());
  // Over the file's values.
  auto example = hullform::config::load_cell_config(
      kExample, {"plc.listen_port=40200", "store.dir=/tmp/other", "cycle.tolerance.max_mm=7"});
  ASSERT_TRUE(example) << example.error().message;
  EXPECT_EQ(example->plc->listen_port, 40200);
  EXPECT_EQ(example->store.dir, "/tmp/other");
  EXPECT_EQ(example->cycle.tolerance_max_mm, 7.0);
  EXPECT_EQ(example->cycle.tolerance_rms_mm, 3.0);
}

TEST(CellConfig, ABadNestedSetValueNamesTheSet) {
  auto zero = parse(kTwoDevices, {"cycle.tolerance.max_mm=0"});
  ASSERT_FALSE(zero);
  EXPECT_EQ(zero.error().code, ErrorCode::InvalidConfig);
  EXPECT_EQ(zero.error().message,
            "--set cycle.tolerance.max_mm=0: cycle.tolerance.max_mm: expected a number > 0, "
            "found '0'");
  auto timeout =
      parse(kTwoDevices, {"plc.map=../registers/plc.yaml", "plc.heartbeat_timeout_ms=-1"});
  ASSERT_FALSE(timeout);
  EXPECT_EQ(timeout.error().message,
            "--set plc.heartbeat_timeout_ms=-1: plc.heartbeat_timeout_ms: -1 is outside [1, "
            "60000]");
  auto no_map = parse(kTwoDevices, {"plc.listen_port=1600"});
  ASSERT_FALSE(no_map);
  EXPECT_EQ(no_map.error().message, "cell.yaml: plc: missing key 'map'");
  auto model = parse(kTwoDevices, {"cycle.process_model=/nonexistent/model.yaml"});
  ASSERT_FALSE(model);
  EXPECT_EQ(model.error().code, ErrorCode::NotFound);
  EXPECT_EQ(model.error().message,
            "--set cycle.process_model=/nonexistent/model.yaml: cycle.process_model: no process "
            "model at /nonexistent/model.yaml");
}

TEST(CellConfig, AnUnknownNestedKeyListsTheKnownOnesInTheFileAndInASet) {
  auto set = parse(kTwoDevices, {"cycle.tolerance.max_nm=5"});
  ASSERT_FALSE(set);
  EXPECT_EQ(set.error().code, ErrorCode::InvalidConfig);
  EXPECT_EQ(set.error().message,
            "--set cycle.tolerance.max_nm=5: unknown key 'max_nm' in cycle.tolerance (known: "
            "max_mm, rms_mm; did you mean 'max_mm'?)");
  auto top = parse(kTwoDevices, {"designs=x"});
  ASSERT_FALSE(top);
  EXPECT_EQ(top.error().message,
            "--set designs=x: unknown key 'designs' in the cell file (known: cell, devices, plc, "
            "designs_dir, store, control, cycle, scan)");
  auto plc = parse(kTwoDevices, {"plc.port=1"});
  ASSERT_FALSE(plc);
  EXPECT_EQ(plc.error().message,
            "--set plc.port=1: unknown key 'port' in plc (known: listen_host, listen_port, map, "
            "heartbeat_timeout_ms)");
  auto file = parse(with("cycle:\n  tolerance: {max_mm: 10, rms: 3}\n"));
  ASSERT_FALSE(file);
  EXPECT_EQ(file.error().message,
            "cell.yaml:20:27: unknown key 'rms' in cycle.tolerance (known: max_mm, rms_mm)");
  auto store = parse(with("store: {dri: /tmp}\n"));
  ASSERT_FALSE(store);
  EXPECT_EQ(store.error().message,
            "cell.yaml:19:9: unknown key 'dri' in store (known: dir; did you mean 'dir'?)");
}

TEST(CellConfig, SetTakesOnlyKeysHoldingOneValue) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"cycle.tolerance=5", "such as cycle.tolerance.max_mm"},
      {"cycle=5", "such as cycle.tolerance.max_mm"},
      {"store.dir.x=1", "such as store.dir"},
      {"designs_dir.x=1", "such as designs_dir"},
      {"plc=1", "such as plc.listen_host"},
  };
  for (const auto& [set, example] : cases) {
    auto cell = parse(kTwoDevices, {set});
    ASSERT_FALSE(cell) << set;
    EXPECT_EQ(cell.error().message,
              "--set " + set + ": --set takes a key holding one value, " + example);
  }
  auto empty_part = parse(kTwoDevices, {"cycle..max_iterations=3"});
  ASSERT_FALSE(empty_part);
  EXPECT_EQ(empty_part.error().message, "--set cycle..max_iterations=3: expected dotted.key=value");
}

// === Plate files of designs_dir

using hullform::config::check_plate_id;
using hullform::config::load_plate_design;

TEST(PlateDesign, APlateIdCanNeverNameAFileOutsideTheDesignsFolder) {
  for (const std::string& bad :
       std::vector<std::string>{"../x", "a/b", ".hidden", "", std::string(33, 'p'), "a b",
                                std::string("nul\0l", 5), "..", "x\\y", "plate\n"}) {
    auto ok = check_plate_id(bad);
    ASSERT_FALSE(ok) << bad;
    EXPECT_EQ(ok.error().code, ErrorCode::InvalidInput) << bad;
    EXPECT_EQ(ok.error().message.rfind("plate id", 0), 0u) << ok.error().message;
  }
  EXPECT_EQ(check_plate_id("a/b").error().message,
            "plate id 'a/b': character '/' is not allowed (1 to 32 characters of A-Z a-z 0-9 . _ "
            "-, not starting with '.')");
  EXPECT_EQ(check_plate_id(".hidden").error().message,
            "plate id '.hidden': starts with '.' (1 to 32 characters of A-Z a-z 0-9 . _ -, not "
            "starting with '.')");
  EXPECT_EQ(check_plate_id(std::string(33, 'p')).error().message,
            "plate id '" + std::string(33, 'p') + "': 33 characters, at most 32");
  EXPECT_EQ(check_plate_id("").error().message,
            "plate id: empty (1 to 32 characters of A-Z a-z 0-9 . _ -, not starting with '.')");
  for (const std::string& good :
       std::vector<std::string>{"PL-001_a.2", "p", std::string(32, 'Z'), "saddle", "a..b"}) {
    EXPECT_TRUE(check_plate_id(good)) << good;
  }
}

TEST(PlateDesign, TheShippedPlatesLoadAndTheSaddleMatchesItsScenario) {
  const fs::path designs = kScenarios / "designs";
  auto sample = load_plate_design(designs, "sample-plate");
  ASSERT_TRUE(sample) << sample.error().message;
  EXPECT_EQ(sample->plate_id, "sample-plate");
  EXPECT_EQ(fs::canonical(sample->design),
            fs::canonical(kScenarios / ".." / "data" / "samples" / "plate.yaml"));
  EXPECT_EQ(sample->thickness_mm, 29.0);
  EXPECT_EQ(sample->source, (designs / "sample-plate.yaml").string());
  auto saddle = load_plate_design(designs, "saddle");
  ASSERT_TRUE(saddle) << saddle.error().message;
  auto scenario = hullform::config::read_yaml(kScenarios / "saddle.yaml");
  ASSERT_TRUE(scenario) << scenario.error().message;
  EXPECT_EQ(fs::canonical(saddle->design),
            fs::canonical(kScenarios / scenario->root["design"].as<std::string>()));
  ASSERT_TRUE(saddle->thickness_mm.has_value());
  EXPECT_EQ(*saddle->thickness_mm, scenario->root["thickness_mm"].as<double>());
}

TEST(PlateDesign, AMissingOrRefusedPlateNamesTheFileOrTheId) {
  const TempDir dir;
  dir.write("x.yaml", "design: x.yaml\n");  // a real file, never reached through "../x"
  dir.write("designs/ok.yaml", "design: ../x.yaml\n");
  const fs::path designs = dir.path() / "designs";
  auto ok = load_plate_design(designs, "ok");
  ASSERT_TRUE(ok) << ok.error().message;
  EXPECT_EQ(ok->design, designs / "../x.yaml");
  EXPECT_FALSE(ok->thickness_mm.has_value());
  auto escape = load_plate_design(designs, "../x");
  ASSERT_FALSE(escape);
  EXPECT_EQ(escape.error().code, ErrorCode::InvalidInput);
  EXPECT_NE(escape.error().message.find("'../x'"), std::string::npos);
  auto missing = load_plate_design(designs, "PL-404");
  ASSERT_FALSE(missing);
  EXPECT_EQ(missing.error().code, ErrorCode::NotFound);
  EXPECT_EQ(missing.error().message, (designs / "PL-404.yaml").string() +
                                         ": no plate file for plate 'PL-404' in designs_dir");
  auto unset = load_plate_design("", "PL-1");
  ASSERT_FALSE(unset);
  EXPECT_EQ(unset.error().code, ErrorCode::InvalidConfig);
}

TEST(PlateDesign, AMalformedPlateFileNamesFileLineAndColumn) {
  const TempDir dir;
  dir.write("plate.yaml", "a plate\n");
  const std::string file = (dir.path() / "P.yaml").string();
  auto expect_error = [&](const std::string& text, ErrorCode code, const std::string& message) {
    dir.write("P.yaml", text);
    auto plate = load_plate_design(dir.path(), "P");
    ASSERT_FALSE(plate) << text;
    EXPECT_EQ(plate.error().code, code) << text;
    EXPECT_EQ(plate.error().message, file + ":" + message) << text;
  };
  expect_error("design: [plate.yaml]\n", ErrorCode::InvalidConfig,
               "1:9: design: expected a string, found a list");
  expect_error("design: plate.yaml\nthickness_mm: 0\n", ErrorCode::InvalidConfig,
               "2:15: thickness_mm: expected a number > 0, found '0'");
  expect_error("design: plate.yaml\nthickness_mm: thick\n", ErrorCode::InvalidConfig,
               "2:15: thickness_mm: expected a number, found 'thick'");
  expect_error("design: plate.yaml\nthickness: 25\n", ErrorCode::InvalidConfig,
               "2:1: unknown key 'thickness' in the plate file (known: design, thickness_mm; did "
               "you mean 'thickness_mm'?)");
  expect_error("thickness_mm: 25\n", ErrorCode::InvalidConfig,
               "1:1: the plate file: missing key 'design'");
  expect_error("design: {\n", ErrorCode::InvalidConfig,
               "2:1: expected valid YAML: end of map flow not found");
  expect_error("design: nothing.yaml\n", ErrorCode::NotFound,
               "1:9: design: no design file at " + (dir.path() / "nothing.yaml").string());
  dir.write("P.yaml", "design: plate.yaml\nthickness_mm: 12.5\n");
  auto plate = load_plate_design(dir.path(), "P");
  ASSERT_TRUE(plate) << plate.error().message;
  EXPECT_EQ(plate->thickness_mm, 12.5);
}

// === Hostile input

// Whatever the bytes and the --set options, an error comes back as a value naming the file or
// the --set; nothing throws. Mutations of the shipped example reach deep into every section.
TEST(CellConfig, NoInputEndsInAnExceptionAndEveryErrorNamesItsSource) {
  std::ifstream in(kExample);
  const std::string example((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_FALSE(example.empty());
  auto check = [](const std::string& text, const std::vector<std::string>& sets) {
    hullform::Result<CellConfig> cell;
    EXPECT_NO_THROW(cell = parse(text, sets)) << text;
    if (!cell) {
      const std::string& m = cell.error().message;
      EXPECT_TRUE(m.rfind("cell.yaml", 0) == 0 || m.rfind("--set ", 0) == 0) << m;
    }
  };
  for (const std::string& text :
       std::vector<std::string>{"", "[", "{", "cell: *x", "&a [*a]", std::string(4000, '['),
                                std::string("\0\xff\xfe", 3), "cell: {name: c}\ndevices: [1]\n",
                                "plc: {map: {a: b}}\n", "cycle: {tolerance: []}\n"}) {
    check(text, {});
    check(text, {"cycle.tolerance.max_mm=1", "plc.listen_port=1"});
  }
  for (const std::string& set : std::vector<std::string>{
           "=", "=x", ".=1", "a.=1", "cell.name.x.y=1", "cycle.tolerance=", "\xff=1",
           std::string(200, '.') + "=1", "devices.head.map="}) {
    check(example, {set});
  }
  // Characters that mean something to YAML, and some that do not.
  constexpr std::string_view kNoise = " :-{}[]&*!|>'\"#,?\n\t0a.";
  std::mt19937 random(15);
  for (int k = 0; k < 1500; ++k) {
    std::string text = example;
    const int edits = 1 + static_cast<int>(random() % 4);
    for (int e = 0; e < edits; ++e) {
      const std::size_t at = random() % text.size();
      switch (random() % 3) {
        case 0:
          text.erase(at, 1 + random() % 8);
          break;
        case 1:
          text[at] = kNoise[random() % kNoise.size()];
          break;
        default:
          text.insert(at, text.substr(random() % text.size(), 1 + random() % 16));
      }
      if (text.empty()) text = "x";
    }
    check(text, {});
  }
}

}  // namespace
