// The soak (issue 15): the picking loop on the simulated crowded belt (a fruit
// every ~0.6 s, so the arm never waits for one) for many picks, through the same
// code as `softpick run`, watching the process for leaks: resident memory, open
// file descriptors and threads are sampled every 25 completed picks.
//
// LongSoak.ManyPicks (label "long"): SOFTPICK_SOAK_PICKS picks, 500 by default.
// It asserts no fault, no failed recovery, and after a warm-up of 50 picks: RSS
// growth under 16 MiB, and the fd and thread counts back where they were (they
// vary by a few while a reconnect or a frame is in flight).
#include <gtest/gtest.h>

#include <fmt/format.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>

#include "picking_rig.hpp"
#include "support/temp_dir.hpp"

namespace softpick {
namespace {

struct ProcessSample {
  int picks = 0;
  double rss_mib = 0;
  int fds = 0, threads = 0;
};

ProcessSample sample_process(int picks) {
  ProcessSample s;
  s.picks = picks;
  std::ifstream status("/proc/self/status");
  std::string line;
  while (std::getline(status, line)) {
    if (line.rfind("VmRSS:", 0) == 0) s.rss_mib = std::stod(line.substr(6)) / 1024.0;
    if (line.rfind("Threads:", 0) == 0) s.threads = std::stoi(line.substr(8));
  }
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator("/proc/self/fd")) ++s.fds;
  return s;
}

int soak_picks() {
  const char* v = std::getenv("SOFTPICK_SOAK_PICKS");
  return v ? std::max(60, std::atoi(v)) : 500;
}

TEST(LongSoak, ManyPicks) {
  const int picks = soak_picks();
  testing::TempDir dir;
  CellConfig config = testing::sim_config("crowded_belt.yaml", 7);
  auto hw = CellHardware::create(config);
  std::vector<ProcessSample> samples;
  std::mutex mu;
  PickingCellOptions o;
  o.pick_log_file = dir.path() / "picks.jsonl";
  o.on_pick = [&](const RunSummary& s) {
    if (s.picks_attempted % 25 != 0) return;
    const auto p = sample_process(s.picks_attempted);
    std::lock_guard lock(mu);
    samples.push_back(p);
    std::printf("[ soak ] %5d picks: RSS %.1f MiB, %d fds, %d threads, %.1f picks/min\n", p.picks, p.rss_mib, p.fds,
                p.threads, s.picks_per_min);
    std::fflush(stdout);
  };
  PickingCell cell(config, hw->arm(), hw->valve(), hw->camera(), hw->pose_history(), o);
  RunLimits limits;
  limits.picks = picks;
  limits.duration_s = picks * 10.0;
  const RunSummary s = cell.run(limits);
  EXPECT_FALSE(s.fault) << s.stop_reason;
  EXPECT_EQ(s.picks_attempted, picks);
  EXPECT_EQ(s.pick_records_lost, 0);
  const auto score = hw->simulator()->score().report();
  std::printf("[ soak ] %d picks in %.0f s (%.1f picks/min); simulator: %d picked, %d missed, %d knocked, %d dropped, "
              "%d damaged; %d recoveries\n",
              s.picks_attempted, s.duration_s, s.picks_per_min, score.picked, score.missed, score.knocked,
              score.dropped, score.damaged, s.recoveries);
  std::lock_guard lock(mu);
  ASSERT_GE(samples.size(), 3u);
  // After the warm-up (caches, the tracker's history, the pose history filled).
  const auto warm = std::find_if(samples.begin(), samples.end(), [](const auto& p) { return p.picks >= 50; });
  ASSERT_NE(warm, samples.end());
  const auto& last = samples.back();
  const double growth_mib = last.rss_mib - warm->rss_mib;
  const double per_1000 = growth_mib / std::max(1, last.picks - warm->picks) * 1000.0;
  std::printf("[ soak ] RSS %.1f MiB at %d picks → %.1f MiB at %d (%.2f MiB per 1000 picks); fds %d → %d; threads "
              "%d → %d\n",
              warm->rss_mib, warm->picks, last.rss_mib, last.picks, per_1000, warm->fds, last.fds, warm->threads,
              last.threads);
  EXPECT_LT(growth_mib, 16.0);
  EXPECT_LE(last.fds, warm->fds + 2);
  EXPECT_LE(last.threads, warm->threads + 2);
}

}  // namespace
}  // namespace softpick
