#pragma once
/// \file
/// Private helpers of hullform_io: whole-file input without copies (one read-only mmap),
/// atomic output (temporary file + rename), and pieces of error messages.

#include <cstddef>
#include <filesystem>
#include <span>
#include <string>
#include <string_view>

#include "hullform/core/result.hpp"

namespace hullform::io::detail {

/// A file's bytes, mapped read-only (regular files) or read into memory (pipes, devices).
/// Move-only; the view stays valid while the object lives.
class InputFile {
 public:
  /// Opens and maps `file`. NotFound when it does not exist, IoError when the OS refuses or it
  /// is a directory.
  [[nodiscard]] static Result<InputFile> open(const std::filesystem::path& file);

  InputFile(InputFile&& other) noexcept;
  InputFile& operator=(InputFile&& other) noexcept;
  InputFile(const InputFile&) = delete;
  InputFile& operator=(const InputFile&) = delete;
  ~InputFile();

  /// The whole file.
  [[nodiscard]] std::string_view bytes() const { return {data_, size_}; }

 private:
  InputFile() = default;
  void release();

  const char* data_ = nullptr;
  std::size_t size_ = 0;
  bool mapped_ = false;
  std::string buffer_;  // used when the file cannot be mapped
};

/// Writes a file so that readers see either the old file or the complete new one: the bytes go
/// to a temporary file in the same directory, which is flushed to disk and renamed over
/// `target` by commit(). Destroying the writer without commit() removes the temporary file.
class AtomicWriter {
 public:
  /// IoError when the temporary file cannot be created (missing directory, permissions).
  [[nodiscard]] static Result<AtomicWriter> create(const std::filesystem::path& target);

  AtomicWriter(AtomicWriter&& other) noexcept;
  AtomicWriter& operator=(AtomicWriter&&) = delete;
  AtomicWriter(const AtomicWriter&) = delete;
  AtomicWriter& operator=(const AtomicWriter&) = delete;
  ~AtomicWriter();

  /// Appends bytes (buffered).
  [[nodiscard]] Result<void> write(std::string_view bytes);
  /// Flushes, syncs and renames the temporary file over the target.
  [[nodiscard]] Result<void> commit();

 private:
  AtomicWriter() = default;
  [[nodiscard]] Result<void> flush();
  void abandon();

  std::filesystem::path target_;
  std::filesystem::path temp_;
  int fd_ = -1;
  std::string buffer_;
};

/// Writes `contents` to `target` atomically (AtomicWriter in one call).
[[nodiscard]] Result<void> write_file_atomic(const std::filesystem::path& target,
                                             std::string_view contents);

/// The file's extension in lower case, with its dot (".yaml"), or "" when it has none.
[[nodiscard]] std::string lower_extension(const std::filesystem::path& file);

/// A token for an error message: quoted, at most ~40 characters, control and non-ASCII bytes
/// as \xNN, so a binary file never puts raw bytes on the user's terminal.
[[nodiscard]] std::string quoted_excerpt(std::string_view token);

/// The names as a list for a message: "a", "a or b", "a, b or c".
[[nodiscard]] std::string one_of(std::span<const std::string_view> names);

/// Shortest text that reads back as exactly `value` (std::to_chars).
void append_double(std::string& out, double value);

/// Parses the whole of `text` as a finite or non-finite double (std::from_chars, general
/// format, an optional leading '+'). False when `text` is not entirely a number.
[[nodiscard]] bool parse_double(std::string_view text, double& value);

}  // namespace hullform::io::detail
