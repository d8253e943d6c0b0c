// FruitTracker against simulated fruit whose true positions are known: seeded
// Gaussian localisation noise of 1.5 mm, frames at 15 Hz.
#include "softpick/cell/fruit_tracker.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "softpick/core/errors.hpp"

namespace softpick {
namespace {

constexpr double kFrame_s = 1.0 / 15.0;
constexpr double kNoise_m = 0.0015;
// A belt runs at constant speed: a small process noise. (The configured default
// 0.05 m/s²/√Hz keeps the velocity σ at ~16 mm/s; see DefaultNoiseCovarianceMatchesScatter.)
constexpr double kBeltProcessNoise = 0.001;

const auto kAlwaysInView = [](const Eigen::Vector3d&) { return true; };
const auto kNeverInView = [](const Eigen::Vector3d&) { return false; };

TrackingConfig belt_config() {
  TrackingConfig c;
  c.process_noise_m_s2 = kBeltProcessNoise;
  c.measurement_noise_m = kNoise_m;
  c.max_velocity_sigma_m_s = 1.0;  // these tests are about association and windows, not the velocity gate
  return c;
}

FruitObservation observe(const Eigen::Vector3d& truth, std::mt19937& rng, double diameter_mm = 70) {
  std::normal_distribution<double> noise(0.0, kNoise_m);
  FruitObservation o;
  o.position_m = truth + Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
  o.diameter_mm = diameter_mm;
  o.score = 0.9;
  return o;
}

struct RunResult {
  double velocity_error_m_s, position_error_m;
  Eigen::Vector2d velocity;
};

// One fruit moving at `velocity` from `start`, observed for `frames` frames.
RunResult track_one(const TrackingConfig& config, const Eigen::Vector2d& velocity, int frames, unsigned seed) {
  std::mt19937 rng(seed);
  FruitTracker tracker(config, -0.35, 0.35);
  const Eigen::Vector3d start(-0.3, -0.4, 0.03);
  double t = 0;
  for (int k = 0; k < frames; ++k) {
    t = 10.0 + k * kFrame_s;
    Eigen::Vector3d truth = start;
    truth.head<2>() += velocity * k * kFrame_s;
    tracker.update(t, {observe(truth, rng)}, kAlwaysInView);
  }
  EXPECT_EQ(tracker.tracks().size(), 1u) << "seed " << seed;
  const FruitTrack& track = tracker.tracks().front();
  EXPECT_EQ(track.hits, frames);
  Eigen::Vector3d truth = start;
  truth.head<2>() += velocity * (frames - 1) * kFrame_s;
  return {(track.velocity_m_s() - velocity).norm(), (track.position_at(t) - truth).head<2>().norm(),
          track.velocity_m_s()};
}

TEST(FruitTracker, ConvergesToBeltVelocity) {
  // 30 frames (2 s): the velocity of 1.5 mm-noise positions is known to ~0.9 mm/s
  // per axis then. (After 10 frames even a least-squares slope has σ 2.5 mm/s.)
  for (double speed : {0.1, 0.3}) {
    double sum_v2 = 0, sum_p2 = 0;
    const int runs = 10;
    for (int run = 0; run < runs; ++run) {
      const RunResult r = track_one(belt_config(), {speed, 0.0}, 30, 100u + static_cast<unsigned>(run));
      EXPECT_LT(r.velocity_error_m_s, 0.003) << "speed " << speed << " run " << run;
      EXPECT_LT(r.position_error_m, 0.002) << "speed " << speed << " run " << run;
      sum_v2 += r.velocity_error_m_s * r.velocity_error_m_s;
      sum_p2 += r.position_error_m * r.position_error_m;
    }
    EXPECT_LT(std::sqrt(sum_v2 / runs), 0.002) << "RMS velocity error at " << speed << " m/s";
    EXPECT_LT(std::sqrt(sum_p2 / runs), 0.0015) << "RMS position error at " << speed << " m/s";
  }
}

TEST(FruitTracker, StaticFruitGetsNoInventedVelocity) {
  // Zero prior, 20 frames of noise only: the velocity must stay near zero.
  for (unsigned seed = 1; seed <= 10; ++seed) {
    const RunResult r = track_one(belt_config(), {0.0, 0.0}, 20, seed);
    EXPECT_LT(r.velocity.norm(), 0.005) << "seed " << seed;
  }
}

TEST(FruitTracker, DefaultNoiseCovarianceMatchesScatter) {
  // Fruit whose true motion follows the filter's own model (white-noise
  // acceleration, q = process_noise², sampled exactly per frame): the filter's
  // velocity and position variances must then match the scatter of its errors.
  TrackingConfig config;
  config.process_noise_m_s2 = 0.05;  // a loose filter, whose steady state is worked out below
  config.initial_speed_sigma_m_s = 0.05;  // true start speeds drawn from it stay inside the gate
  const double q = config.process_noise_m_s2 * config.process_noise_m_s2, dt = kFrame_s;
  // Cholesky factor of one axis' [[dt³/3, dt²/2], [dt²/2, dt]]·q.
  const double l11 = std::sqrt(q * dt * dt * dt / 3), l21 = q * dt * dt / 2 / l11;
  const double l22 = std::sqrt(q * dt - l21 * l21);
  double sum_v2 = 0, sum_x2 = 0, predicted_v = 0, predicted_x = 0;
  const int runs = 300;
  for (int run = 0; run < runs; ++run) {
    std::mt19937 rng(5000u + static_cast<unsigned>(run));
    std::normal_distribution<double> unit(0.0, 1.0), noise(0.0, kNoise_m);
    FruitTracker tracker(config, -0.35, 0.35);
    Eigen::Vector2d x(0, -0.4), v(0.05 * unit(rng), 0.05 * unit(rng));
    for (int k = 0; k < 20; ++k) {
      if (k > 0)
        for (int a = 0; a < 2; ++a) {
          const double z1 = unit(rng), z2 = unit(rng);
          x(a) += v(a) * dt + l11 * z1;
          v(a) += l21 * z1 + l22 * z2;
        }
      FruitObservation o;
      o.position_m = {x(0) + noise(rng), x(1) + noise(rng), 0.03};
      tracker.update(k * dt, {o}, kAlwaysInView);
    }
    ASSERT_EQ(tracker.tracks().size(), 1u) << "run " << run;
    const FruitTrack& track = tracker.tracks().front();
    sum_v2 += std::pow(track.state(2) - v(0), 2);
    sum_x2 += std::pow(track.state(0) - x(0), 2);
    predicted_v = track.covariance(2, 2);
    predicted_x = track.covariance(0, 0);
  }
  // Steady-state σ computed independently for these numbers: 15.6 mm/s, 1.22 mm.
  EXPECT_NEAR(std::sqrt(predicted_v), 0.0156, 0.0005);
  EXPECT_NEAR(std::sqrt(predicted_x), 0.00122, 0.00005);
  // 300 samples: a sample variance is within ±25 % of the truth at > 3σ.
  EXPECT_NEAR(sum_v2 / runs / predicted_v, 1.0, 0.25);
  EXPECT_NEAR(sum_x2 / runs / predicted_x, 1.0, 0.25);
}

TEST(FruitTracker, NewTrackStartsAtMeasurementWithPrior) {
  TrackingConfig c = belt_config();
  c.belt_velocity_prior_m_s = {0.2, -0.01};
  c.initial_speed_sigma_m_s = 0.05;
  FruitTracker tracker(c, -0.35, 0.35);
  FruitObservation o;
  o.position_m = {0.1, -0.4, 0.03};
  o.diameter_mm = 66;
  const auto ids = tracker.update(1.0, {o}, kAlwaysInView);
  ASSERT_EQ(ids.size(), 1u);
  const FruitTrack* track = tracker.find(ids[0]);
  ASSERT_NE(track, nullptr);
  EXPECT_EQ(track->id, 1);
  EXPECT_DOUBLE_EQ(track->state(0), 0.1);
  EXPECT_DOUBLE_EQ(track->state(2), 0.2);
  EXPECT_DOUBLE_EQ(track->state(3), -0.01);
  EXPECT_DOUBLE_EQ(track->covariance(2, 2), 0.05 * 0.05);
  EXPECT_DOUBLE_EQ(track->covariance(0, 0), kNoise_m * kNoise_m);
  EXPECT_NEAR(track->position_at(2.0).x(), 0.3, 1e-12);
  EXPECT_DOUBLE_EQ(track->position_at(2.0).z(), 0.03);
  EXPECT_NEAR(track->position_sigma_at(1.0, c.process_noise_m_s2), kNoise_m, 1e-12);
  EXPECT_GT(track->position_sigma_at(2.0, c.process_noise_m_s2), 0.05 * 0.99);  // σ_v · 1 s dominates
}

TEST(FruitTracker, RunningMeansOfHeightAndDiameter) {
  FruitTracker tracker(belt_config(), -0.35, 0.35);
  const double z[] = {0.030, 0.034, 0.026};
  const double d[] = {60, 66, 72};
  for (int k = 0; k < 3; ++k) {
    FruitObservation o;
    o.position_m = {0.0, -0.4, z[k]};
    o.diameter_mm = d[k];
    tracker.update(k * kFrame_s, {o}, kAlwaysInView);
  }
  ASSERT_EQ(tracker.tracks().size(), 1u);
  EXPECT_NEAR(tracker.tracks()[0].z_m, 0.030, 1e-12);
  EXPECT_NEAR(tracker.tracks()[0].diameter_mm, 66, 1e-12);
}

TEST(FruitTracker, TwoFruit40mmApartStaySeparate) {
  std::mt19937 rng(7);
  FruitTracker tracker(belt_config(), -0.35, 0.35);
  const Eigen::Vector2d v(0.1, 0);
  const Eigen::Vector3d a(-0.2, -0.4, 0.03), b(-0.16, -0.4, 0.03);
  int id_a = 0, id_b = 0;
  for (int k = 0; k < 30; ++k) {
    Eigen::Vector3d ta = a, tb = b;
    ta.head<2>() += v * k * kFrame_s;
    tb.head<2>() += v * k * kFrame_s;
    // Order swapped every other frame so the association cannot lean on it.
    std::vector<FruitObservation> obs{observe(ta, rng), observe(tb, rng)};
    if (k % 2) std::swap(obs[0], obs[1]);
    auto ids = tracker.update(k * kFrame_s, obs, kAlwaysInView);
    if (k % 2) std::swap(ids[0], ids[1]);
    if (k == 0) {
      id_a = ids[0];
      id_b = ids[1];
      EXPECT_NE(id_a, id_b);
    }
    EXPECT_EQ(ids[0], id_a) << "frame " << k;
    EXPECT_EQ(ids[1], id_b) << "frame " << k;
  }
  EXPECT_EQ(tracker.tracks().size(), 2u);
  EXPECT_NEAR(tracker.find(id_b)->state(0) - tracker.find(id_a)->state(0), 0.04, 0.003);
}

TEST(FruitTracker, OutOfViewFramesDoNotAgeTracks) {
  FruitTracker tracker(belt_config(), -0.35, 0.35);
  FruitObservation o;
  o.position_m = {0.0, -0.4, 0.03};
  tracker.update(0.0, {o}, kAlwaysInView);
  for (int k = 1; k <= 50; ++k) tracker.update(k * kFrame_s, {}, kNeverInView);
  ASSERT_EQ(tracker.tracks().size(), 1u);
  EXPECT_EQ(tracker.tracks()[0].missed, 0);
  EXPECT_EQ(tracker.tracks()[0].hits, 1);
}

TEST(FruitTracker, DroppedAfterMaxMissesInView) {
  TrackingConfig c = belt_config();
  c.max_missed_frames = 8;
  FruitTracker tracker(c, -0.35, 0.35);
  FruitObservation o;
  o.position_m = {0.0, -0.4, 0.03};
  tracker.update(0.0, {o}, kAlwaysInView);
  tracker.update(kFrame_s, {o}, kAlwaysInView);
  for (int k = 1; k <= 7; ++k) tracker.update((1 + k) * kFrame_s, {}, kAlwaysInView);
  ASSERT_EQ(tracker.tracks().size(), 1u);
  EXPECT_EQ(tracker.tracks()[0].missed, 7);
  // A detection resets the count.
  tracker.update(9 * kFrame_s, {o}, kAlwaysInView);
  EXPECT_EQ(tracker.tracks()[0].missed, 0);
  for (int k = 1; k <= 7; ++k) tracker.update((9 + k) * kFrame_s, {}, kAlwaysInView);
  EXPECT_EQ(tracker.tracks().size(), 1u);
  tracker.update(17 * kFrame_s, {}, kAlwaysInView);
  EXPECT_TRUE(tracker.tracks().empty());
}

TEST(FruitTracker, AttemptedTrackAbsorbsDetectionsButIsNotOffered) {
  FruitTracker tracker(belt_config(), -0.35, 0.35, /*max_attempts=*/1);
  FruitObservation o;
  o.position_m = {0.0, -0.4, 0.03};
  const int id = tracker.update(0.0, {o}, kAlwaysInView)[0];
  EXPECT_TRUE(tracker.pickable(0.0).empty()) << "one hit is below min_hits";
  tracker.update(kFrame_s, {o}, kAlwaysInView);
  ASSERT_EQ(tracker.pickable(kFrame_s).size(), 1u);
  EXPECT_EQ(tracker.pickable(kFrame_s)[0]->id, id);
  tracker.mark_attempted(id);
  EXPECT_EQ(tracker.find(id)->attempts, 1);
  for (int k = 2; k < 6; ++k) {
    EXPECT_EQ(tracker.update(k * kFrame_s, {o}, kAlwaysInView)[0], id) << "same fruit, same track";
    EXPECT_TRUE(tracker.pickable(k * kFrame_s).empty());
  }
  EXPECT_EQ(tracker.tracks().size(), 1u);
  EXPECT_THROW(tracker.mark_attempted(999), InputError);
}

// The default: a fruit seen again where it was after a grasp (the grasp missed)
// is offered once more, after min_hits new frames; one that is not seen again
// (grasped) never is, and no fruit is offered a third time.
TEST(FruitTracker, RetriesAFruitSeenAgainAfterAnAttemptOnce) {
  FruitTracker tracker(belt_config(), -0.35, 0.35);
  FruitObservation o;
  o.position_m = {0.0, -0.4, 0.03};
  const int id = tracker.update(0.0, {o}, kAlwaysInView)[0];
  tracker.update(kFrame_s, {o}, kAlwaysInView);
  ASSERT_EQ(tracker.pickable(kFrame_s).size(), 1u);
  tracker.mark_attempted(id);
  EXPECT_TRUE(tracker.pickable(kFrame_s).empty()) << "not offered again before it is seen again";
  // Out of view (the arm is away): it coasts, and is still not offered.
  tracker.update(2 * kFrame_s, {}, [](const Eigen::Vector3d&) { return false; });
  EXPECT_TRUE(tracker.pickable(2 * kFrame_s).empty());
  EXPECT_EQ(tracker.update(3 * kFrame_s, {o}, kAlwaysInView)[0], id);
  EXPECT_TRUE(tracker.pickable(3 * kFrame_s).empty()) << "one frame is below min_hits";
  EXPECT_EQ(tracker.update(4 * kFrame_s, {o}, kAlwaysInView)[0], id);
  ASSERT_EQ(tracker.pickable(4 * kFrame_s).size(), 1u) << "seen again twice: the grasp missed, retry";
  EXPECT_EQ(tracker.pickable(4 * kFrame_s)[0]->id, id);
  tracker.mark_attempted(id);
  EXPECT_EQ(tracker.find(id)->attempts, 2);
  for (int k = 5; k < 12; ++k) {
    EXPECT_EQ(tracker.update(k * kFrame_s, {o}, kAlwaysInView)[0], id);
    EXPECT_TRUE(tracker.pickable(k * kFrame_s).empty()) << "at max attempts (2), frame " << k;
  }
}

TEST(FruitTracker, PickableOnlyInsideWindow) {
  FruitTracker tracker(belt_config(), -0.35, 0.35);
  for (double x : {-0.5, 0.0, 0.5}) {
    FruitObservation o;
    o.position_m = {x, -0.4, 0.03};
    tracker.update(0.0, {o}, kAlwaysInView);
    tracker.update(0.0, {o}, kAlwaysInView);
  }
  ASSERT_EQ(tracker.tracks().size(), 3u);
  const auto p = tracker.pickable(0.0);
  ASSERT_EQ(p.size(), 1u);
  EXPECT_DOUBLE_EQ(p[0]->state(0), 0.0);
}

TEST(FruitTracker, PrunePastDownstreamEnd) {
  TrackingConfig c = belt_config();
  c.belt_velocity_prior_m_s = {0.1, 0.0};
  FruitTracker tracker(c, -0.35, 0.35);
  FruitObservation moving, still;
  moving.position_m = {0.30, -0.4, 0.03};
  still.position_m = {0.50, -0.2, 0.03};  // outside the window but not moving: not pruned
  tracker.update(0.0, {moving}, kAlwaysInView);
  TrackingConfig c0 = belt_config();
  FruitTracker still_tracker(c0, -0.35, 0.35);
  still_tracker.update(0.0, {still}, kAlwaysInView);

  tracker.prune(0.4);  // predicted x 0.34
  EXPECT_EQ(tracker.tracks().size(), 1u);
  tracker.prune(0.6);  // predicted x 0.36
  EXPECT_TRUE(tracker.tracks().empty());
  still_tracker.prune(100.0);
  EXPECT_EQ(still_tracker.tracks().size(), 1u);
}

TEST(FruitTracker, RejectsBadInput) {
  TrackingConfig c;
  c.gate_m = 0;
  EXPECT_THROW(FruitTracker(c, -0.35, 0.35), InputError);
  c = TrackingConfig{};
  c.measurement_noise_m = -1;
  EXPECT_THROW(FruitTracker(c, -0.35, 0.35), InputError);
  c = TrackingConfig{};
  c.process_noise_m_s2 = 0;
  EXPECT_THROW(FruitTracker(c, -0.35, 0.35), InputError);
  FruitTracker tracker(TrackingConfig{}, -0.35, 0.35);
  FruitObservation o;
  tracker.update(1.0, {o}, kAlwaysInView);
  EXPECT_THROW(tracker.update(0.5, {o}, kAlwaysInView), InputError);
  o.position_m.x() = std::nan("");
  EXPECT_THROW(tracker.update(2.0, {o}, kAlwaysInView), InputError);
}

TEST(FruitTracker, ColdVelocityGatesPickingAndTheBeltEstimateWarmsNewTracks) {
  TrackingConfig c = belt_config();
  c.max_velocity_sigma_m_s = 0.01;
  c.min_hits = 2;
  FruitTracker tracker(c, -0.35, 0.35);
  std::mt19937 rng(77);
  const double dt = 1.0 / 30, v = 0.1;
  // The first fruit: its velocity starts unknown (σ 0.5 m/s) and needs frames.
  int frames_to_pickable = -1;
  for (int k = 0; k < 40; ++k) {
    tracker.update(k * dt, {observe({-0.2 + v * k * dt, -0.4, 0.03}, rng)}, kAlwaysInView);
    if (frames_to_pickable < 0 && !tracker.pickable(k * dt).empty()) frames_to_pickable = k + 1;
  }
  EXPECT_GT(frames_to_pickable, c.min_hits) << "a cold track must not be offered after min_hits frames";
  ASSERT_TRUE(tracker.belt_velocity().has_value());
  EXPECT_NEAR(tracker.belt_velocity()->x(), v, 0.005);
  EXPECT_NEAR(tracker.belt_velocity()->y(), 0.0, 0.005);
  // A second fruit arriving now starts at the belt's velocity (σ 20 mm/s instead of
  // 500 mm/s): it needs fewer frames than the first one did.
  const double t0 = 40 * dt;
  int second_to_pickable = -1;
  for (int k = 0; k < 40 && second_to_pickable < 0; ++k) {
    const double t = t0 + k * dt;
    const auto ids = tracker.update(t, {observe({-0.2 + v * t, -0.4, 0.03}, rng),
                                        observe({-0.2 + v * (t - t0), -0.3, 0.03}, rng)},
                                    kAlwaysInView);
    for (const auto* track : tracker.pickable(t))
      if (track->id == ids[1]) second_to_pickable = k + 1;
  }
  ASSERT_GT(second_to_pickable, 0);
  EXPECT_LT(second_to_pickable, frames_to_pickable);
}

}  // namespace
}  // namespace softpick
