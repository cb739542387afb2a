#include "parallel.hpp"

#include <algorithm>
#include <atomic>
#include <thread>
#include <vector>

namespace hullform::geometry::detail {

std::size_t thread_count(int threads) {
  return threads > 0 ? static_cast<std::size_t>(threads)
                     : std::max(1U, std::thread::hardware_concurrency());
}

void parallel_for_chunks(std::size_t count, int threads,
                         const std::function<void(std::size_t, std::size_t)>& fn,
                         std::size_t min_per_thread) {
  const std::size_t workers =
      std::min(thread_count(threads), std::max<std::size_t>(1, count / min_per_thread));
  if (workers <= 1) {
    if (count > 0) fn(0, count);
    return;
  }
  std::vector<std::thread> pool;
  pool.reserve(workers - 1);
  const std::size_t chunk = (count + workers - 1) / workers;
  for (std::size_t w = 1; w < workers; ++w) {
    const std::size_t begin = std::min(count, w * chunk);
    const std::size_t end = std::min(count, begin + chunk);
    pool.emplace_back([&fn, begin, end] {
      if (begin < end) fn(begin, end);
    });
  }
  fn(0, std::min(count, chunk));
  for (std::thread& t : pool) t.join();
}

void parallel_for_each(std::size_t count, int threads, const std::function<void(std::size_t)>& fn) {
  const std::size_t workers = std::min(thread_count(threads), count);
  std::atomic<std::size_t> next{0};
  const auto work = [&] {
    for (std::size_t i = next++; i < count; i = next++) fn(i);
  };
  std::vector<std::thread> pool;
  if (workers > 1) pool.reserve(workers - 1);
  for (std::size_t w = 1; w < workers; ++w) pool.emplace_back(work);
  work();
  for (std::thread& t : pool) t.join();
}

}  // namespace hullform::geometry::detail
