#include "hullform/daemon/reconcile.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>

#include "hullform/testing/process.hpp"

namespace hullform::daemon {
namespace {

namespace fs = std::filesystem;

PassRecord running(std::uint32_t job_id, int pass_index, double fraction) {
  PassRecord pass;
  pass.job_id = job_id;
  pass.pass_index = pass_index;
  pass.status = PassStatus::Running;
  pass.fraction_done = fraction;
  return pass;
}

TEST(Settle, APassIsDoneOnlyWhenTheHeadSaysItHeatedThatPassOfThatJob) {
  HeadProgress head;
  head.run_job_id = 12;
  head.run_pass_index = 3;
  head.run_fraction = 1.0;
  head.last_done_pass = 3;
  const auto done = settle(running(12, 3, 0.6), head);
  ASSERT_TRUE(done);
  EXPECT_EQ(done->status, PassStatus::Done);
  EXPECT_DOUBLE_EQ(done->fraction_done, 1.0);

  // The same pass index in another job proves nothing about this one.
  const auto other_job = settle(running(11, 3, 0.6), head);
  ASSERT_TRUE(other_job);
  EXPECT_EQ(other_job->status, PassStatus::Interrupted);
  EXPECT_DOUBLE_EQ(other_job->fraction_done, 0.6);
  EXPECT_NE(other_job->reason.find("no record"), std::string::npos);
}

TEST(Settle, AStoppedPassIsInterruptedAtTheFractionTheHeadReports) {
  HeadProgress head;
  head.run_job_id = 12;
  head.run_pass_index = 4;
  head.run_fraction = 0.37;
  head.last_done_pass = 3;
  head.interrupted_pass = 4;
  head.interrupted_fraction = 0.37;
  const auto settled = settle(running(12, 4, 0.2), head);
  ASSERT_TRUE(settled);
  EXPECT_EQ(settled->status, PassStatus::Interrupted);
  EXPECT_DOUBLE_EQ(settled->fraction_done, 0.37);
}

TEST(Settle, AHeadThatLostItsMemoryLeavesThePassInterruptedNeverDone) {
  HeadProgress power_cycled;  // every progress register at its power-on value
  const auto settled = settle(running(12, 4, 0.55), power_cycled);
  ASSERT_TRUE(settled);
  EXPECT_EQ(settled->status, PassStatus::Interrupted);
  EXPECT_DOUBLE_EQ(settled->fraction_done, 0.55);
}

TEST(Settle, APassTheHeadStillHeatsIsNotSettled) {
  HeadProgress head;
  head.run_job_id = 12;
  head.run_pass_index = 4;
  head.run_fraction = 0.5;
  head.heater_on = true;
  const auto settled = settle(running(12, 4, 0.4), head);
  ASSERT_FALSE(settled);
  EXPECT_EQ(settled.error().code, ErrorCode::WrongState);
}

class ReconcileTest : public ::testing::Test {
 protected:
  hullform::testing::TestDir dir_{"hullform-reconcile"};
};

TEST_F(ReconcileTest, TheStoreEndsWithNoUnsettledPassAndASecondRunChangesNothing) {
  auto store = Store::open(dir_).value();
  const auto cycle_id = store.begin_cycle("P-3", "d.yaml", 20.0, 0.0).value();
  const auto job_id = store.next_job_id().value();
  ASSERT_TRUE(store.plan_job(cycle_id, 1, job_id, 3, 0.0));
  ASSERT_TRUE(store.mark_commanded(job_id, 0, 1, 1.0));
  ASSERT_TRUE(store.mark_done(job_id, 0, 2.0));
  // The daemon died after commanding pass 1; the head finished it on its own.
  ASSERT_TRUE(store.mark_commanded(job_id, 1, 2, 3.0));

  HeadProgress head;
  head.run_job_id = job_id;
  head.run_pass_index = 1;
  head.run_fraction = 1.0;
  head.last_done_pass = 1;
  const auto reconciled = reconcile(store, head, 10.0);
  ASSERT_TRUE(reconciled) << reconciled.error().message;
  ASSERT_EQ(reconciled->size(), 1u);
  EXPECT_EQ((*reconciled)[0].before.pass_index, 1);
  EXPECT_EQ((*reconciled)[0].after.status, PassStatus::Done);

  const auto passes = store.passes(job_id).value();
  EXPECT_EQ(passes[0].status, PassStatus::Done);
  EXPECT_EQ(passes[1].status, PassStatus::Done);
  EXPECT_EQ(passes[2].status, PassStatus::Planned);
  EXPECT_TRUE(store.unsettled_passes().value().empty());
  EXPECT_TRUE(reconcile(store, head, 11.0).value().empty());
}

TEST_F(ReconcileTest, AHeadStillHeatingLeavesTheStoreAsItWas) {
  auto store = Store::open(dir_).value();
  const auto cycle_id = store.begin_cycle("P-3", "d.yaml", 20.0, 0.0).value();
  const auto job_id = store.next_job_id().value();
  ASSERT_TRUE(store.plan_job(cycle_id, 1, job_id, 1, 0.0));
  ASSERT_TRUE(store.mark_commanded(job_id, 0, 1, 1.0));
  HeadProgress head;
  head.run_job_id = job_id;
  head.heater_on = true;
  EXPECT_FALSE(reconcile(store, head, 2.0));
  EXPECT_EQ(store.passes(job_id).value()[0].status, PassStatus::Commanded);
}

}  // namespace
}  // namespace hullform::daemon
