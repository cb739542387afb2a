#include "file_util.hpp"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cctype>
#include <cerrno>
#include <charconv>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <system_error>
#include <utility>

#include "hullform/config/text.hpp"

namespace hullform::io::detail {
namespace {

std::string os_message(int err) { return std::generic_category().message(err); }

Error open_error(const std::filesystem::path& file, int err, std::string_view what) {
  const ErrorCode code =
      (err == ENOENT || err == ENOTDIR) ? ErrorCode::NotFound : ErrorCode::IoError;
  return Error{code, file.string() + ": cannot " + std::string(what) + ": " + os_message(err)};
}

constexpr std::size_t kWriteBuffer = std::size_t{1} << 20;

}  // namespace

// === InputFile

Result<InputFile> InputFile::open(const std::filesystem::path& file) {
  const int fd = ::open(file.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return tl::unexpected(open_error(file, errno, "open"));
  struct stat info {};
  if (::fstat(fd, &info) != 0) {
    const int err = errno;
    ::close(fd);
    return tl::unexpected(open_error(file, err, "read"));
  }
  if (S_ISDIR(info.st_mode)) {
    ::close(fd);
    return make_error(ErrorCode::IoError, file.string() + ": is a directory, not a file");
  }
  InputFile out;
  if (S_ISREG(info.st_mode)) {
    out.size_ = static_cast<std::size_t>(info.st_size);
    if (out.size_ == 0) {
      ::close(fd);
      return out;
    }
    void* map = ::mmap(nullptr, out.size_, PROT_READ, MAP_PRIVATE, fd, 0);
    if (map != MAP_FAILED) {
      ::madvise(map, out.size_, MADV_SEQUENTIAL);
      ::close(fd);
      out.data_ = static_cast<const char*>(map);
      out.mapped_ = true;
      return out;
    }
    out.size_ = 0;  // fall through to reading
  }
  // Pipes, character devices, file systems without mmap: read in fixed-size chunks.
  constexpr std::size_t kChunk = 1 << 16;
  for (;;) {
    const std::size_t old = out.buffer_.size();
    out.buffer_.resize(old + kChunk);
    const ssize_t got = ::read(fd, out.buffer_.data() + old, kChunk);
    if (got < 0) {
      if (errno == EINTR) {
        out.buffer_.resize(old);
        continue;
      }
      const int err = errno;
      ::close(fd);
      return tl::unexpected(open_error(file, err, "read"));
    }
    out.buffer_.resize(old + static_cast<std::size_t>(got));
    if (got == 0) break;
  }
  ::close(fd);
  out.data_ = out.buffer_.data();
  out.size_ = out.buffer_.size();
  return out;
}

InputFile::InputFile(InputFile&& other) noexcept { *this = std::move(other); }

InputFile& InputFile::operator=(InputFile&& other) noexcept {
  if (this == &other) return *this;
  release();
  mapped_ = std::exchange(other.mapped_, false);
  size_ = std::exchange(other.size_, 0);
  buffer_ = std::move(other.buffer_);
  const char* data = std::exchange(other.data_, nullptr);
  data_ = mapped_ ? data : buffer_.data();
  other.buffer_.clear();
  return *this;
}

InputFile::~InputFile() { release(); }

void InputFile::release() {
  if (mapped_ && data_ != nullptr) {
    ::munmap(const_cast<char*>(data_), size_);
  }
  data_ = nullptr;
  size_ = 0;
  mapped_ = false;
  buffer_.clear();
}

// === AtomicWriter

Result<AtomicWriter> AtomicWriter::create(const std::filesystem::path& target) {
  std::filesystem::path dir = target.parent_path();
  if (dir.empty()) dir = ".";
  if (target.filename().empty()) {
    return make_error(ErrorCode::IoError, target.string() + ": not a file name");
  }
  std::string pattern = (dir / ("." + target.filename().string() + ".tmp-XXXXXX")).string();
  const int fd = ::mkstemp(pattern.data());
  if (fd < 0) {
    const int err = errno;
    return make_error(ErrorCode::IoError, target.string() + ": cannot create a file in " +
                                              dir.string() + ": " + os_message(err));
  }
  // mkstemp makes 0600; give the file the target's mode, or rw-r--r-- for a new file.
  struct stat info {};
  const mode_t mode = ::stat(target.c_str(), &info) == 0 ? (info.st_mode & 07777) : 0644;
  ::fchmod(fd, mode);
  AtomicWriter out;
  out.target_ = target;
  out.temp_ = pattern;
  out.fd_ = fd;
  out.buffer_.reserve(kWriteBuffer);
  return out;
}

AtomicWriter::AtomicWriter(AtomicWriter&& other) noexcept
    : target_(std::move(other.target_)),
      temp_(std::move(other.temp_)),
      fd_(std::exchange(other.fd_, -1)),
      buffer_(std::move(other.buffer_)) {}

AtomicWriter::~AtomicWriter() { abandon(); }

void AtomicWriter::abandon() {
  if (fd_ >= 0) {
    ::close(fd_);
    fd_ = -1;
    ::unlink(temp_.c_str());
  }
}

Result<void> AtomicWriter::write(std::string_view bytes) {
  if (fd_ < 0) return make_error(ErrorCode::Internal, target_.string() + ": write after close");
  if (buffer_.size() + bytes.size() > kWriteBuffer) {
    if (auto flushed = flush(); !flushed) return flushed;
  }
  if (bytes.size() >= kWriteBuffer) {
    buffer_.assign(bytes);
    return flush();
  }
  buffer_.append(bytes);
  return {};
}

Result<void> AtomicWriter::flush() {
  const char* p = buffer_.data();
  std::size_t left = buffer_.size();
  while (left > 0) {
    const ssize_t put = ::write(fd_, p, left);
    if (put < 0) {
      if (errno == EINTR) continue;
      const int err = errno;
      abandon();
      return make_error(ErrorCode::IoError,
                        target_.string() + ": cannot write: " + os_message(err));
    }
    p += put;
    left -= static_cast<std::size_t>(put);
  }
  buffer_.clear();
  return {};
}

Result<void> AtomicWriter::commit() {
  if (fd_ < 0) return make_error(ErrorCode::Internal, target_.string() + ": commit after close");
  if (auto flushed = flush(); !flushed) return flushed;
  if (::fsync(fd_) != 0) {
    const int err = errno;
    abandon();
    return make_error(ErrorCode::IoError, target_.string() + ": cannot sync: " + os_message(err));
  }
  if (::close(fd_) != 0) {
    const int err = errno;
    fd_ = -1;
    ::unlink(temp_.c_str());
    return make_error(ErrorCode::IoError, target_.string() + ": cannot close: " + os_message(err));
  }
  fd_ = -1;
  if (::rename(temp_.c_str(), target_.c_str()) != 0) {
    const int err = errno;
    ::unlink(temp_.c_str());
    return make_error(ErrorCode::IoError,
                      target_.string() + ": cannot replace the file: " + os_message(err));
  }
  // Make the rename itself durable (best effort).
  std::filesystem::path dir = target_.parent_path();
  if (dir.empty()) dir = ".";
  const int dir_fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dir_fd >= 0) {
    ::fsync(dir_fd);
    ::close(dir_fd);
  }
  return {};
}

Result<void> write_file_atomic(const std::filesystem::path& target, std::string_view contents) {
  auto writer = AtomicWriter::create(target);
  if (!writer) return tl::unexpected(writer.error());
  if (auto written = writer->write(contents); !written) return written;
  return writer->commit();
}

// === Message pieces and numbers

std::string lower_extension(const std::filesystem::path& file) {
  std::string ext = file.extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return ext;
}

std::string one_of(std::span<const std::string_view> names) {
  std::string out;
  for (std::size_t i = 0; i < names.size(); ++i) {
    if (i > 0) out += i + 1 == names.size() ? " or " : ", ";
    out += names[i];
  }
  return out;
}

std::string quoted_excerpt(std::string_view token) { return config::quoted_excerpt(token); }

void append_double(std::string& out, double value) {
  char buf[32];
  const auto [end, ec] = std::to_chars(buf, buf + sizeof buf, value);
  (void)ec;  // 32 bytes always hold the shortest form of a double
  out.append(buf, end);
}

bool parse_double(std::string_view text, double& value) {
  return config::parse_double(text, value);
}

}  // namespace hullform::io::detail
