// The kernel's parallel loops: every item is run exactly once, in the chunks promised, for any
// thread count.

#include "parallel.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <string>
#include <vector>

namespace hullform::geometry::detail {
namespace {

TEST(ParallelFor, CoversEveryIndexExactlyOnceInContiguousChunks) {
  for (std::size_t count : {0u, 1u, 2u, 5u, 1000u, 4097u}) {
    for (int threads : {0, 1, 2, 3, 7, 64}) {
      SCOPED_TRACE("count=" + std::to_string(count) + " threads=" + std::to_string(threads));
      std::vector<std::atomic<int>> hits(count);
      for (auto& h : hits) h.store(0);
      std::atomic<bool> bad_range{false};
      parallel_for_chunks(count, threads, [&](std::size_t b, std::size_t e) {
        if (b > e || e > count) bad_range = true;
        for (std::size_t i = b; i < e && i < count; ++i) ++hits[i];
      });
      EXPECT_FALSE(bad_range);
      std::size_t wrong = 0;
      for (auto& h : hits) wrong += h.load() == 1 ? 0 : 1;
      EXPECT_EQ(wrong, 0u);
    }
  }
}

TEST(ParallelFor, ChunksAreEqualAndNoSmallerThanAsked) {
  // 4097 items at 512 a thread: 8 threads at most, so chunks of 513 (the last shorter).
  std::atomic<std::size_t> chunks{0};
  std::atomic<bool> wrong_size{false};
  parallel_for_chunks(4097, 64, [&](std::size_t b, std::size_t e) {
    ++chunks;
    if (e - b != 513 && e != 4097) wrong_size = true;
  });
  EXPECT_EQ(chunks.load(), 8u);
  EXPECT_FALSE(wrong_size);
  // Below one thread's worth, one call over everything.
  chunks = 0;
  parallel_for_chunks(
      4000, 8,
      [&](std::size_t b, std::size_t e) {
        ++chunks;
        EXPECT_EQ(b, 0u);
        EXPECT_EQ(e, 4000u);
      },
      2048);
  EXPECT_EQ(chunks.load(), 1u);
}

TEST(ParallelForEach, RunsEveryItemExactlyOnce) {
  for (std::size_t count : {0u, 1u, 3u, 100u, 5000u}) {
    for (int threads : {0, 1, 2, 7}) {
      SCOPED_TRACE("count=" + std::to_string(count) + " threads=" + std::to_string(threads));
      std::vector<std::atomic<int>> hits(count);
      for (auto& h : hits) h.store(0);
      parallel_for_each(count, threads, [&](std::size_t i) { ++hits[i]; });
      std::size_t wrong = 0;
      for (auto& h : hits) wrong += h.load() == 1 ? 0 : 1;
      EXPECT_EQ(wrong, 0u);
    }
  }
}

}  // namespace
}  // namespace hullform::geometry::detail
