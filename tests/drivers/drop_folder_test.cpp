// The scanner's drop folder: a point file is handed out only once complete (closed after
// writing, or renamed into place), never while it is still being written.

#include "hullform/drivers/drop_folder.hpp"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "hullform/drivers/link.hpp"

namespace {

namespace fs = std::filesystem;
using hullform::ErrorCode;
using hullform::drivers::DropFolder;
using std::chrono::milliseconds;

class Drop : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("hullform-drop-" + std::to_string(getpid()) + "-" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(Drop, AFileStillBeingWrittenIsNotTakenUntilItIsClosed) {
  std::ofstream(dir_ / "before.xyz") << "0 0 0\n";  // already there: not a new scan
  auto folder = DropFolder::open(dir_, {".xyz"}, milliseconds(20));
  ASSERT_TRUE(folder) << folder.error().message;
  const int fd = ::open((dir_ / "scan.xyz").c_str(), O_WRONLY | O_CREAT, 0644);
  ASSERT_GE(fd, 0);
  ASSERT_EQ(::write(fd, "1 2 3\n", 6), 6);
  auto early = folder->next(milliseconds(200));
  ASSERT_FALSE(early);
  EXPECT_EQ(early.error().code, ErrorCode::Timeout);
  ASSERT_EQ(::write(fd, "4 5 6\n", 6), 6);
  ::close(fd);
  auto file = folder->next(milliseconds(2000));
  ASSERT_TRUE(file) << file.error().message;
  EXPECT_EQ(*file, dir_ / "scan.xyz");
  EXPECT_EQ(fs::file_size(*file), 12u);
  EXPECT_FALSE(folder->next(milliseconds(50)));  // before.xyz is never handed out
}

TEST_F(Drop, AFileRenamedIntoPlaceIsTakenAndTemporaryNamesAreNot) {
  auto folder = DropFolder::open(dir_, {".ply"}, milliseconds(20));
  ASSERT_TRUE(folder) << folder.error().message;
  std::ofstream(dir_ / ".scan.ply") << "ply\n";      // a hidden temporary file, closed
  std::ofstream(dir_ / "scan.ply.part") << "ply\n";  // another extension, closed
  ASSERT_FALSE(folder->next(milliseconds(100)));
  fs::rename(dir_ / "scan.ply.part", dir_ / "scan-1.ply");
  auto file = folder->next(milliseconds(2000));
  ASSERT_TRUE(file) << file.error().message;
  EXPECT_EQ(*file, dir_ / "scan-1.ply");
}

TEST_F(Drop, AMissingFolderIsNotFound) {
  auto folder = DropFolder::open(dir_ / "nothing");
  ASSERT_FALSE(folder);
  EXPECT_EQ(folder.error().code, ErrorCode::NotFound);
}

TEST(Quality, AGoodValueTurnsStaleWithAgeAndABadOneStaysBad) {
  using namespace hullform::drivers;
  Sample<double> s;
  s.value = 1;
  s.at = SteadyClock::now();
  s.quality = Quality::good;
  EXPECT_EQ(s.quality_at(s.at + milliseconds(50), milliseconds(100)), Quality::good);
  EXPECT_EQ(s.quality_at(s.at + milliseconds(150), milliseconds(100)), Quality::stale);
  s.quality = Quality::bad;
  EXPECT_EQ(s.quality_at(s.at, milliseconds(100)), Quality::bad);
}

}  // namespace
