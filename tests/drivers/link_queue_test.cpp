// The link's bounded queue and shutdown, without a peer: what the caller gets when the link
// cannot take more work, and that queued work is answered, never dropped, when it stops.

#include <gtest/gtest.h>

#include <atomic>
#include <thread>

#include "hullform/drivers/link.hpp"

namespace {

using namespace hullform::drivers;
using hullform::ErrorCode;
using hullform::Result;
using std::chrono::milliseconds;

TEST(LinkQueue, AFullQueueRefusesAtOnceAndStoppingAnswersWhatWasQueued) {
  boost::asio::io_context io;
  LinkOptions o;
  o.port = 1;  // nothing listens: no job here talks to the wire
  o.queue_capacity = 2;
  auto link = std::make_unique<Link>(io, o);
  std::atomic<bool> running{false};
  std::vector<Result<int>> results;
  auto done = [&](Result<int> r) { results.push_back(std::move(r)); };
  link->submit<int>(
      [&](Session& s) -> Result<int> {
        running = true;
        s.wait(milliseconds(300));
        return 1;
      },
      done);
  while (!running) std::this_thread::yield();
  for (int k = 2; k <= 4; ++k) link->submit<int>([k](Session&) -> Result<int> { return k; }, done);
  io.run();  // the refusal is posted at once; nothing else is due yet
  ASSERT_EQ(results.size(), 1u);
  ASSERT_FALSE(results[0]);
  EXPECT_EQ(results[0].error().code, ErrorCode::Unavailable);
  EXPECT_NE(results[0].error().message.find("request queue full (2 waiting)"), std::string::npos)
      << results[0].error().message;
  EXPECT_EQ(link->counters().rejected, 1u);
  link.reset();  // stops: the running job ends its wait, the queued ones are answered
  io.restart();
  io.run();
  ASSERT_EQ(results.size(), 4u);
  int stopped = 0;
  for (std::size_t i = 1; i < results.size(); ++i) {
    if (!results[i]) {
      EXPECT_EQ(results[i].error().code, ErrorCode::Unavailable);
      ++stopped;
    }
  }
  EXPECT_EQ(stopped, 2);  // the two queued jobs never ran
}

}  // namespace
