// The simulated cell's world: scene files, belt motion, spawning, removal, determinism.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <map>
#include <set>

#include "softpick/core/errors.hpp"
#include "softpick/core/pose.hpp"
#include "softpick/sim/scene.hpp"
#include "softpick/sim/world.hpp"
#include "support/temp_dir.hpp"

namespace softpick::sim {
namespace {

std::filesystem::path scene_path(const std::string& name) {
  return std::filesystem::path(SOFTPICK_SOURCE_DIR) / "config" / "scenes" / (name + ".yaml");
}

TEST(SceneFile, EveryShippedSceneLoadsWithTheTrueCamera) {
  for (const char* name :
       {"static_table", "slow_belt", "fast_belt", "crowded_belt", "calibration", "hard_light", "changing_light"}) {
    SCOPED_TRACE(name);
    const Scene s = load_scene(scene_path(name));
    EXPECT_EQ(s.name, name);
    // The true camera, the same in every scene and unlike the nominal calibration.
    const auto& k = s.camera.intrinsics;
    EXPECT_EQ(k.image_width_px, 640);
    EXPECT_EQ(k.image_height_px, 480);
    EXPECT_DOUBLE_EQ(k.fx_px, 618.4);
    EXPECT_DOUBLE_EQ(k.fy_px, 616.9);
    EXPECT_DOUBLE_EQ(k.cx_px, 324.7);
    EXPECT_DOUBLE_EQ(k.cy_px, 236.2);
    EXPECT_DOUBLE_EQ(k.distortion[0], -0.131);
    EXPECT_DOUBLE_EQ(k.distortion[4], -0.008);
    EXPECT_NEAR((s.camera.T_flange_camera.translation() - Eigen::Vector3d(0.0612, -0.0018, 0.0463)).norm(), 0, 1e-12);
    EXPECT_NEAR(Eigen::AngleAxisd(s.camera.T_flange_camera.linear()).angle(),
                Eigen::Vector3d(0.006, -0.009, 0.004).norm(), 1e-12);
    World w(s);  // every scene also builds a world
  }
  EXPECT_DOUBLE_EQ(load_scene(scene_path("slow_belt")).belt.speed_m_s, 0.1);
  EXPECT_DOUBLE_EQ(load_scene(scene_path("fast_belt")).belt.speed_m_s, 0.3);
  EXPECT_TRUE(load_scene(scene_path("static_table")).is_static());
  const Scene cal = load_scene(scene_path("calibration"));
  EXPECT_TRUE(cal.checkerboard.enabled);
  EXPECT_EQ(cal.checkerboard.cols, 11);
  EXPECT_EQ(cal.checkerboard.rows, 8);
  EXPECT_DOUBLE_EQ(cal.checkerboard.square_mm, 9.55);
}

std::string replace(std::string text, const std::string& from, const std::string& to) {
  const auto pos = text.find(from);
  EXPECT_NE(pos, std::string::npos) << from;
  if (pos != std::string::npos) text.replace(pos, from.size(), to);
  return text;
}

int line_of(const std::string& text, const std::string& needle) {
  const auto pos = text.find(needle);
  return 1 + static_cast<int>(std::count(text.begin(), text.begin() + static_cast<std::ptrdiff_t>(pos), '\n'));
}

/// Loading `file` throws a ConfigError naming it, `key` and `needle`, and the line
/// when `line` > 0.
void expect_scene_error(const std::filesystem::path& file, const std::string& key, const std::string& needle,
                        int line = 0) {
  try {
    load_scene(file);
    ADD_FAILURE() << "no error for " << key;
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.file(), file.string());
    EXPECT_EQ(e.key(), key) << e.what();
    if (line > 0) {
      EXPECT_EQ(e.line(), line) << e.what();
    }
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(SceneFile, MalformedFilesNameFileKeyAndLine) {
  testing::TempDir dir;
  std::ifstream in(scene_path("slow_belt"));
  const std::string shipped((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  // The bad copies live elsewhere: the shared camera written inline (the other
  // form a scene may take), so its keys can be broken too.
  std::ifstream camera_in(scene_path("cameras/sim_eye_in_hand"));
  std::string camera((std::istreambuf_iterator<char>(camera_in)), std::istreambuf_iterator<char>());
  camera = camera.substr(camera.find("camera:"));
  const std::string shared = "camera_file: cameras/sim_eye_in_hand.yaml";
  ASSERT_NE(shipped.find(shared), std::string::npos);
  const std::string line = shipped.substr(shipped.find(shared), shipped.find('\n', shipped.find(shared)) - shipped.find(shared));
  const std::string good = replace(shipped, line, camera);
  ASSERT_NO_THROW(load_scene(dir.write("good.yaml", good)));
  struct Case {
    std::string from, to, key, needle_in_message, line_needle;
  };
  const std::vector<Case> cases{
      {"  speed_m_s: 0.1", "  speed_m_s: 0.1\n  sped_m_s: 0.2", "belt.sped_m_s", "unknown key", "sped_m_s"},
      {"  speed_m_s: 0.1", "  speed_m_s: -0.1", "belt.speed_m_s", "-0.1", "speed_m_s: -0.1"},
      {"    lime:", "    banana: {diameter_range_mm: [150, 190], colour_bgr: [0, 200, 230]}\n    lime:",
       "fruit.types.banana", "unknown key", "banana"},
      {"diameter_range_mm: [65, 85]", "diameter_range_mm: [85, 65]", "fruit.types.apple.diameter_range_mm", "[85, 65]",
       "[85, 65]"},
      {"  direction: [1.0, 0.0]", "  direction: [1.0, 1.0]", "belt.direction", "unit vector", "direction: [1.0, 1.0]"},
      {"  spawn_interval_s: 5.0", "  count: 3", "fruit.count", "static table", "count: 3"},
      {"  fx_px: 618.4", "  fx_px: fast", "camera.fx_px", "'fast'", "fx_px: fast"},
      {"camera:", "camera_file: " + scene_path("cameras/sim_eye_in_hand").string() + "\ncamera:", "camera",
       "either camera or camera_file", "camera:"},
  };
  for (std::size_t i = 0; i < cases.size(); ++i) {
    const auto& c = cases[i];
    SCOPED_TRACE(c.key);
    const std::string text = replace(good, c.from, c.to);
    const auto file = dir.write("bad" + std::to_string(i) + ".yaml", text);
    expect_scene_error(file, c.key, c.needle_in_message, line_of(text, c.line_needle));
  }
  EXPECT_THROW(load_scene(dir / "missing.yaml"), ConfigError);
  // A camera file that is not there is named.
  const auto lost = dir.write("lost_camera.yaml", replace(good, camera, "camera_file: no_such_camera.yaml\n"));
  try {
    load_scene(lost);
    ADD_FAILURE() << "no error for a missing camera file";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("no_such_camera.yaml"), std::string::npos) << e.what();
  }
}

TEST(SceneFile, HardLightIsOptionalAndChecked) {
  for (const char* name : {"static_table", "slow_belt", "fast_belt", "crowded_belt", "calibration"})
    EXPECT_FALSE(load_scene(scene_path(name)).lighting.hard_light.has_value()) << name;
  const Scene hard = load_scene(scene_path("hard_light"));
  ASSERT_TRUE(hard.lighting.hard_light.has_value());
  EXPECT_DOUBLE_EQ(hard.lighting.hard_light->elevation_deg, 30);
  EXPECT_DOUBLE_EQ(hard.lighting.hard_light->ambient, 0.08);
  EXPECT_DOUBLE_EQ(hard.lighting.hard_light->azimuth_sweep_deg, 0);
  EXPECT_TRUE(hard.is_static());
  const Scene changing = load_scene(scene_path("changing_light"));
  ASSERT_TRUE(changing.lighting.hard_light.has_value());
  EXPECT_GT(changing.lighting.hard_light->azimuth_sweep_deg, 0);
  EXPECT_GT(changing.lighting.variation_amplitude, 0);

  testing::TempDir dir;
  std::ifstream in(scene_path("hard_light"));
  const std::string shipped((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  // The copies live elsewhere: point them at the scenes' shared camera file.
  const std::string cameras = (std::filesystem::path(SOFTPICK_SOURCE_DIR) / "config/scenes/cameras/").string();
  const std::string good = replace(shipped, "camera_file: cameras/", "camera_file: " + cameras);
  ASSERT_NO_THROW(load_scene(dir.write("good.yaml", good)));
  struct Case {
    std::string from, to, key, needle_in_message;
  };
  const std::vector<Case> cases{
      {"    elevation_deg: 30", "    elevation_deg: 5", "lighting.hard_light.elevation_deg", "[10, 90]"},
      {"    elevation_deg: 30", "    elevation_deg: 30\n    elevation_sweep_deg: 25",
       "lighting.hard_light.elevation_sweep_deg", "within [10, 90]"},
      {"    ambient: 0.08", "    ambient: 0.08\n    ambiant: 0.2", "lighting.hard_light.ambiant", "unknown key"},
      {"    azimuth_deg: 150", "    azimuth: 150", "lighting.hard_light.azimuth_deg", "missing"},
  };
  for (std::size_t i = 0; i < cases.size(); ++i) {
    const auto& c = cases[i];
    SCOPED_TRACE(c.key);
    expect_scene_error(dir.write("bad" + std::to_string(i) + ".yaml", replace(good, c.from, c.to)), c.key,
                       c.needle_in_message);
  }
}

double belt_s(const World& w, const Fruit& f) { return w.belt_s(f.position_m); }

TEST(World, BeltCarriesFruitAtTheConfiguredSpeed) {
  for (const char* name : {"slow_belt", "fast_belt"}) {
    SCOPED_TRACE(name);
    World w(load_scene(scene_path(name)), 11);
    const double v = w.scene().belt.speed_m_s;
    ASSERT_GE(w.fruits().size(), 1u) << "a moving belt starts populated";
    std::map<std::uint64_t, Eigen::Vector3d> before;
    for (const auto& f : w.fruits()) {
      before[f.id] = f.position_m;
      // Resting on the belt: centre at belt height + vertical semi-axis.
      EXPECT_NEAR(f.position_m.z(), w.scene().belt.height_m + f.semi_axes_m.z(), 1e-12);
      EXPECT_NEAR(f.diameter_mm, 2000 * f.semi_axes_m.x(), 1e-9);
      EXPECT_LE(std::fabs(w.belt_coordinates_w(f.position_m)), 0.5 * w.scene().belt.width_m);
    }
    const std::uint64_t probe = w.fruits().front().id;
    const auto predicted = w.fruit_position_at(probe, 0.1);
    w.advance_to(0.1);
    int compared = 0;
    for (const auto& f : w.fruits()) {
      if (!before.count(f.id)) continue;
      const Eigen::Vector3d d = f.position_m - before[f.id];
      EXPECT_NEAR(d.x(), v * 0.1, 1e-9);  // the belt runs along +x
      EXPECT_NEAR(d.y(), 0, 1e-12);
      EXPECT_NEAR(d.z(), 0, 1e-12);
      ++compared;
    }
    EXPECT_GT(compared, 0);
    if (const Fruit* f = w.find_fruit(probe)) {
      EXPECT_NEAR((*predicted - f->position_m).norm(), 0, 1e-12);
    }
    EXPECT_THROW(w.advance_to(0.05), InputError);  // time only moves forward
  }
}

TEST(World, FruitLeaveAtTheEndAndNewOnesArrive) {
  World w(load_scene(scene_path("fast_belt")), 3);
  int callbacks = 0;
  w.set_on_removed([&](const RemovedFruit& r) {
    ++callbacks;
    EXPECT_EQ(r.reason, kLeftBelt);
  });
  std::set<std::uint64_t> initial;
  for (const auto& f : w.fruits()) initial.insert(f.id);
  const double L = w.scene().belt.end_m - w.scene().belt.start_m;
  w.advance_to(L / w.scene().belt.speed_m_s + 0.5);  // long enough for every initial fruit to leave
  for (const auto& f : w.fruits()) EXPECT_FALSE(initial.count(f.id)) << f.id;
  EXPECT_GE(w.removed().size(), initial.size());
  EXPECT_EQ(callbacks, static_cast<int>(w.removed().size()));
  for (const auto& r : w.removed()) {
    EXPECT_NEAR(w.belt_s(r.fruit.position_m), w.scene().belt.end_m, 1e-9) << "recorded as it crossed the end";
    EXPECT_LE(r.time_s, w.time_s());
  }
  for (std::size_t i = 1; i < w.removed().size(); ++i) EXPECT_LE(w.removed()[i - 1].time_s, w.removed()[i].time_s);
  EXPECT_FALSE(w.fruits().empty()) << "new fruit arrived upstream";
  for (const auto& f : w.fruits()) {
    EXPECT_GE(belt_s(w, f), w.scene().belt.start_m - 0.2);
    EXPECT_LE(belt_s(w, f), w.scene().belt.end_m);
  }
}

TEST(World, StaticTableHoldsStill) {
  World w(load_scene(scene_path("static_table")), 11);
  ASSERT_EQ(w.fruits().size(), 8u);
  const auto before = w.fruits();
  w.advance_to(30.0);
  ASSERT_EQ(w.fruits().size(), 8u);
  EXPECT_TRUE(w.removed().empty());
  for (std::size_t i = 0; i < before.size(); ++i) {
    EXPECT_EQ(w.fruits()[i].position_m, before[i].position_m);
    for (std::size_t j = 0; j < i; ++j)
      EXPECT_GT((before[i].position_m - before[j].position_m).head<2>().norm(),
                before[i].semi_axes_m.x() + before[j].semi_axes_m.x())
          << "fruit " << before[i].id << " overlaps " << before[j].id;
  }
  EXPECT_FALSE(w.encoder_count(1.0).has_value()) << "static_table has no encoder";
}

TEST(World, RemoveAndAddFruitAreRecorded) {
  World w(load_scene(scene_path("static_table")), 1);
  const std::uint64_t id = w.fruits()[2].id;
  const Eigen::Vector3d p = w.fruits()[2].position_m;
  std::vector<std::string> reasons;
  w.set_on_removed([&](const RemovedFruit& r) { reasons.push_back(r.reason); });
  const auto removed = w.remove_fruit(id, "picked");
  ASSERT_TRUE(removed.has_value());
  EXPECT_EQ(removed->position_m, p);
  EXPECT_EQ(w.find_fruit(id), nullptr);
  EXPECT_FALSE(w.fruit_position_at(id, 0.0).has_value());
  EXPECT_FALSE(w.remove_fruit(id, "picked").has_value());
  ASSERT_EQ(w.removed().size(), 1u);
  EXPECT_EQ(w.removed()[0].fruit.id, id);
  EXPECT_EQ(reasons, std::vector<std::string>{"picked"});
  Fruit f;
  f.type = "lime";
  f.position_m = {0.1, -0.4, 0.025};
  const std::uint64_t new_id = w.add_fruit(f);
  EXPECT_NE(new_id, id);
  ASSERT_NE(w.find_fruit(new_id), nullptr);
  f.id = id;
  EXPECT_THROW(w.add_fruit(f), InputError) << "ids are never reused";
}

TEST(World, EncoderCountsBeltTravel) {
  World w(load_scene(scene_path("slow_belt")));
  ASSERT_TRUE(w.encoder_count(0.0).has_value());
  EXPECT_EQ(*w.encoder_count(0.0), 0);
  EXPECT_EQ(*w.encoder_count(2.5), 2500);  // 0.1 m/s × 2.5 s × 10000 counts/m
}

std::vector<std::tuple<std::uint64_t, std::string, double, double, double>> summary(const World& w) {
  std::vector<std::tuple<std::uint64_t, std::string, double, double, double>> out;
  for (const auto& f : w.fruits()) out.emplace_back(f.id, f.type, f.diameter_mm, f.position_m.x(), f.position_m.y());
  return out;
}

TEST(World, DeterministicForASeed) {
  const Scene s = load_scene(scene_path("crowded_belt"));
  World a(s, 5), b(s, 5), c(s, 6);
  for (double t : {0.5, 3.0, 9.0}) {
    a.advance_to(t), b.advance_to(t), c.advance_to(t);
    EXPECT_EQ(summary(a), summary(b));
    EXPECT_NE(summary(a), summary(c));
  }
  EXPECT_EQ(a.removed().size(), b.removed().size());
  World d(s);  // no seed: the scene's
  EXPECT_EQ(d.seed(), s.seed);
}

TEST(World, CrowdedBeltFruitNeverInterpenetrate) {
  World w(load_scene(scene_path("crowded_belt")), 8);
  for (double t : {0.0, 5.0, 20.0}) {
    w.advance_to(t);
    const auto& f = w.fruits();
    ASSERT_GT(f.size(), 5u);
    for (std::size_t i = 0; i < f.size(); ++i)
      for (std::size_t j = 0; j < i; ++j)
        EXPECT_GE((f[i].position_m - f[j].position_m).head<2>().norm(),
                  f[i].semi_axes_m.x() + f[j].semi_axes_m.x() - 1e-3 - (f[i].semi_axes_m.x() - f[i].semi_axes_m.y()) -
                      (f[j].semi_axes_m.x() - f[j].semi_axes_m.y()))
            << f[i].id << " and " << f[j].id << " at t = " << t;
  }
}

TEST(World, TouchingPairsTouch) {
  Scene s = load_scene(scene_path("crowded_belt"));
  s.fruit.touching_probability = 1.0;
  s.fruit.squash_max = 0.0;  // spheres: touching means centre distance = sum of radii
  World w(s, 2);
  int pairs = 0;
  for (const auto& f : w.fruits()) {
    if (f.touching_id == 0 || f.touching_id < f.id) continue;
    const Fruit* g = w.find_fruit(f.touching_id);
    if (g == nullptr) continue;
    ++pairs;
    EXPECT_NEAR((f.position_m - g->position_m).head<2>().norm(), f.semi_axes_m.x() + g->semi_axes_m.x(), 1e-9);
  }
  EXPECT_GT(pairs, 2);
}

TEST(World, FruitInViewUnderTheLookPose) {
  World w(load_scene(scene_path("static_table")), 4);
  const Eigen::Isometry3d look = isometry_from_ur_pose({0.0, -0.40, 0.45, M_PI, 0, 0});
  const auto seen = w.fruit_in_view(look);
  EXPECT_FALSE(seen.empty());
  PinholeCamera cam(w.scene().camera.intrinsics);
  const Eigen::Isometry3d T_camera_base = (look * w.scene().camera.T_flange_camera).inverse();
  for (const auto& v : seen) {
    const Eigen::Vector2d px = cam.project(T_camera_base * v.position_m);
    EXPECT_NEAR((px - v.pixel).norm(), 0, 1e-9);
    EXPECT_GE(px.x(), 0);
    EXPECT_LE(px.x(), 639);
  }
  // Looking up at the sky sees nothing.
  EXPECT_TRUE(w.fruit_in_view(isometry_from_ur_pose({0.0, -0.40, 0.45, 0, 0, 0})).empty());
}

}  // namespace
}  // namespace softpick::sim
