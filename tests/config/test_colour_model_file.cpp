// The learned colour model's file and the labels it is learned from: written and
// read back unchanged, and every malformed file named with its key and what was
// expected; the config's vision.colour_model_file loads it into the detector.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>

#include "softpick/config/cell_config.hpp"
#include "softpick/config/colour_model_file.hpp"
#include "softpick/config/training_labels.hpp"
#include "softpick/core/errors.hpp"
#include "softpick/vision/colour_model.hpp"
#include "support/cell_folder.hpp"
#include "support/synthetic_scene.hpp"
#include "support/temp_dir.hpp"

namespace softpick {
namespace {

using ::testing::HasSubstr;
using testing::FruitColour;
using testing::TempDir;

/// A model learned from a synthetic belt with an orange and a yellow fruit.
ColourModel small_model() {
  testing::SceneParams p;
  p.seed = 5;
  p.fruits = {{200, 200, 30, 28, 0, FruitColour::orange}, {420, 260, 28, 26, 30, FruitColour::yellow}};
  const auto scene = testing::render_scene(p);
  LabelledFrame f{"belt.png", scene.bgr, {{"orange", {200, 200}, 28}, {"lemon", {420, 260}, 26}}};
  return learn_colour_model({f});
}

/// `load(path)` throws an `Error` (a FileKeyError) naming the file, `key` and `message`.
template <typename Error, typename Load>
void expect_file_key_error(Load&& load, const std::filesystem::path& path, const std::string& key,
                           const std::string& message) {
  SCOPED_TRACE(key + ": " + message);
  try {
    load(path);
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(e.file(), path.string());
    EXPECT_EQ(e.key(), key) << e.what();
    EXPECT_THAT(e.what(), HasSubstr(message));
  }
}

std::string read_text(const std::filesystem::path& p) {
  std::ifstream in(p);
  return {std::istreambuf_iterator<char>(in), {}};
}

TEST(ColourModelFile, SavedAndLoadedBackTheSame) {
  TempDir dir;
  const ColourModel model = small_model();
  const auto path = dir / "calib" / "colour_model.yaml";  // the folder is created
  save_colour_model(path, model, {"belt.png"});
  EXPECT_THAT(read_text(path), HasSubstr("# Learned from: belt.png"));
  const ColourModel back = load_colour_model(path);
  EXPECT_EQ(back.bins(), model.bins());
  EXPECT_EQ(back.min_intensity(), model.min_intensity());
  ASSERT_EQ(back.classes().size(), 2u);
  EXPECT_EQ(back.classes()[0].name, "orange");
  EXPECT_EQ(back.classes()[1].name, "lemon");
  // The same decision for every colour (counts are written to 5 digits).
  int differ = 0;
  for (int b = 0; b < 256; b += 5)
    for (int g = 0; g < 256; g += 5)
      for (int r = 0; r < 256; r += 5)
        differ += std::abs(back.fruit_probability8(b, g, r) - model.fruit_probability8(b, g, r)) > 1;
  EXPECT_EQ(differ, 0);
  // Orange and yellow are fruit, the green belt is not.
  EXPECT_GT(back.fruit_probability8(20, 125, 240), 200);
  EXPECT_GT(back.fruit_probability8(40, 210, 235), 200);
  EXPECT_LT(back.fruit_probability8(60, 135, 50), 30);
  // Written atomically: nothing left beside it.
  int files = 0;
  for (const auto& e : std::filesystem::directory_iterator(path.parent_path())) files += e.is_regular_file();
  EXPECT_EQ(files, 1);
}

TEST(ColourModelFile, MalformedFilesNameFileKeyAndExpectation) {
  TempDir dir;
  const auto good_path = dir / "good.yaml";
  save_colour_model(good_path, small_model());
  const std::string good = read_text(good_path);
  auto edit = [&](const std::string& from, const std::string& to) {
    std::string text = good;
    const auto at = text.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    if (at != std::string::npos) text.replace(at, from.size(), to);
    return text;
  };
  // The first row of the orange's histogram, whatever its numbers.
  const auto orange_at = good.find("\"orange\": [[");
  ASSERT_NE(orange_at, std::string::npos);
  const std::string orange_row = good.substr(orange_at, good.find(']', orange_at) + 1 - orange_at);
  struct Case {
    std::string text, key, message;
  };
  const std::vector<Case> cases{
      {edit("kind: softpick_colour_model", "kind: camera_info"), "kind", "expected 'softpick_colour_model'"},
      {edit("version: 1", "version: 2"), "version", "expected 1, got 2"},
      {edit("bins: 32", "bins: 3"), "bins", "[4, 256]"},
      {edit(orange_row, "\"orange\": [[32, 0, 5.0]"), "classes.orange", "integer bins in [0, 31]"},
      {edit(orange_row, "\"orange\": [[1.5, 0, 5.0]"), "classes.orange", "integer bins"},
      {edit(orange_row, "\"orange\": [[0, 0, -5.0]"), "classes.orange", "count >= 0"},
      {edit(orange_row, "\"orange\": [[0, 0, 1], [0, 0, 2]"), "classes.orange", "listed twice"},
      {edit(orange_row, "\"orange\": [[0, 0]"), "classes.orange", "row 0: expected a list of 3 numbers"},
      {edit("version: 1", "version: 1\nlearned: yesterday"), "learned", "unknown key"},
      {good.substr(0, good.find("classes:")) + "classes: {}\n", "classes", "at least one fruit class"},
      {edit("bins: 32\n", ""), "bins", "missing"},
  };
  for (std::size_t i = 0; i < cases.size(); ++i)
    expect_file_key_error<CalibrationError>(load_colour_model,
                                            dir.write("bad" + std::to_string(i) + ".yaml", cases[i].text),
                                            cases[i].key, cases[i].message);
  try {
    load_colour_model(dir / "missing.yaml");
    ADD_FAILURE() << "no error for a missing file";
  } catch (const CalibrationError& e) {
    EXPECT_THAT(e.what(), HasSubstr("missing.yaml"));
    EXPECT_THAT(e.what(), HasSubstr("cannot open"));
  }
}

TEST(TrainingLabels, ReadsCirclesByImageAndClass) {
  TempDir dir;
  const auto path = dir.write("labels.yaml",
                              "images:\n"
                              "  a.png:\n"
                              "    orange: [[312.5, 240.0, 38.0]]\n"
                              "    lime: [[200, 310, 26], [420, 118.5, 24]]\n"
                              "  empty.png: {}\n");
  const auto labels = load_training_labels(path);
  ASSERT_EQ(labels.size(), 2u);
  EXPECT_EQ(labels[0].image, dir / "a.png");
  ASSERT_EQ(labels[0].fruits.size(), 3u);
  EXPECT_EQ(labels[0].fruits[0].fruit_class, "orange");
  EXPECT_DOUBLE_EQ(labels[0].fruits[0].centre_px.x, 312.5);
  EXPECT_DOUBLE_EQ(labels[0].fruits[0].radius_px, 38.0);
  EXPECT_EQ(labels[0].fruits[2].fruit_class, "lime");
  EXPECT_DOUBLE_EQ(labels[0].fruits[2].centre_px.y, 118.5);
  EXPECT_TRUE(labels[1].fruits.empty());
}

TEST(TrainingLabels, MalformedLabelsNameFileKeyAndExpectation) {
  TempDir dir;
  struct Case {
    std::string text, key, message;
  };
  const std::vector<Case> cases{
      {"images:\n  a.png:\n    orange: [[312.5, 240.0]]\n", "images.a.png.orange",
       "row 0: expected a list of 3 numbers"},
      {"images:\n  a.png:\n    orange: [[312.5, 240.0, 0]]\n", "images.a.png.orange", "radius_px > 0"},
      {"images:\n  a.png:\n    orange: [[312.5, big, 30]]\n", "images.a.png.orange", "expected a finite number"},
      {"images:\n  a.png:\n    \"red apple\": [[1, 2, 3]]\n", "images.a.png.red apple", "letters, digits"},
      {"images:\n  a.png: [[1, 2, 3]]\n", "images.a.png", "expected a map"},
      {"images: {}\n", "images", "at least one image"},
      {"pictures:\n  a.png: {}\n", "images", "missing"},
  };
  for (std::size_t i = 0; i < cases.size(); ++i)
    expect_file_key_error<ConfigError>(load_training_labels,
                                       dir.write("labels" + std::to_string(i) + ".yaml", cases[i].text),
                                       cases[i].key, cases[i].message);
}

TEST(CellConfig, VisionColourModelFileLoadsTheModel) {
  TempDir dir;
  const auto config_path = testing::make_cell_folder(dir, [](std::string& yaml) {
    yaml.replace(yaml.find("vision:\n"), 8, "vision:\n  colour_model_file: ../calib/colour_model.yaml\n");
  });
  const auto model_path = dir / "calib" / "colour_model.yaml";
  save_colour_model(model_path, small_model());
  const CellConfig c = load_cell_config(config_path);
  EXPECT_EQ(c.vision.colour_model_file, model_path);
  ASSERT_NE(c.vision.chroma.colour_model, nullptr);
  EXPECT_EQ(c.vision.chroma.colour_model->classes().size(), 2u);
  // `softpick detect --learn` reads the config before the model exists.
  std::filesystem::remove(model_path);
  const CellConfig without = load_cell_config(config_path, ColourModelLoading::skip);
  EXPECT_EQ(without.vision.colour_model_file, model_path);
  EXPECT_EQ(without.vision.chroma.colour_model, nullptr);
  try {
    load_cell_config(config_path);
    ADD_FAILURE() << "no error for a missing colour model";
  } catch (const CalibrationError& e) {
    EXPECT_THAT(e.what(), HasSubstr("colour_model.yaml"));
    EXPECT_THAT(e.what(), HasSubstr("cannot open"));
  }
}

}  // namespace
}  // namespace softpick
