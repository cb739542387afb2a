#pragma once
// The kernel's parallel loops (private to geometry). Every caller gives each item (or chunk) an
// output of its own and combines them in item order, so its results do not depend on how many
// threads ran or how the items were shared out.

#include <cstddef>
#include <functional>

namespace hullform::geometry::detail {

// The threads `threads` asks for: itself when > 0, else the hardware's (at least 1).
std::size_t thread_count(int threads);

// fn(begin, end) over [0, count) split into contiguous chunks of equal size, one per thread
// (the caller's thread takes the first), on thread_count(threads) threads but no more than one
// per `min_per_thread` items: below that a thread costs more than it saves.
void parallel_for_chunks(std::size_t count, int threads,
                         const std::function<void(std::size_t, std::size_t)>& fn,
                         std::size_t min_per_thread = 512);

// fn(i) for every i in [0, count), handed out one at a time to thread_count(threads) threads
// (at most count; the caller's thread among them): for items of uneven cost.
void parallel_for_each(std::size_t count, int threads, const std::function<void(std::size_t)>& fn);

}  // namespace hullform::geometry::detail
