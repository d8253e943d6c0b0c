// PickLog: every line is one valid JSON object carrying the record's values,
// reopening appends, and write failures name the file.
#include "softpick/cell/pick_log.hpp"

#include <gtest/gtest.h>

#include <unistd.h>

#include <cctype>
#include <fstream>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "softpick/core/errors.hpp"
#include "softpick/core/pose.hpp"
#include "support/temp_dir.hpp"
#include "support/text_files.hpp"

namespace softpick {
namespace {

// A minimal strict JSON parser, enough to check the log's lines.
struct Json {
  enum Kind { null, boolean, number, string, array, object } kind = null;
  bool b = false;
  double n = 0;
  std::string s;
  std::vector<Json> items;
  std::map<std::string, Json> fields;
  const Json& operator[](const std::string& k) const { return fields.at(k); }
};

class Parser {
 public:
  explicit Parser(const std::string& text) : t_(text) {}
  Json parse_document() {
    Json v = parse_value();
    skip_ws();
    if (i_ != t_.size()) fail("trailing characters");
    return v;
  }

 private:
  [[noreturn]] void fail(const std::string& what) const {
    throw std::runtime_error(what + " at offset " + std::to_string(i_) + " in: " + t_);
  }
  void skip_ws() {
    while (i_ < t_.size() && std::isspace(static_cast<unsigned char>(t_[i_]))) ++i_;
  }
  void expect(char c) {
    skip_ws();
    if (i_ >= t_.size() || t_[i_] != c) fail(std::string("expected '") + c + "'");
    ++i_;
  }
  bool literal(const std::string& word) {
    if (t_.compare(i_, word.size(), word) != 0) return false;
    i_ += word.size();
    return true;
  }
  std::string parse_string() {
    expect('"');
    std::string out;
    while (true) {
      if (i_ >= t_.size()) fail("unterminated string");
      const char c = t_[i_++];
      if (c == '"') return out;
      if (static_cast<unsigned char>(c) < 0x20) fail("control character in string");
      if (c != '\\') {
        out += c;
        continue;
      }
      if (i_ >= t_.size()) fail("bad escape");
      const char e = t_[i_++];
      switch (e) {
        case '"': out += '"'; break;
        case '\\': out += '\\'; break;
        case '/': out += '/'; break;
        case 'n': out += '\n'; break;
        case 't': out += '\t'; break;
        case 'r': out += '\r'; break;
        case 'b': out += '\b'; break;
        case 'f': out += '\f'; break;
        case 'u':
          if (i_ + 4 > t_.size()) fail("bad \\u escape");
          out += '?';  // code point not needed by these tests
          i_ += 4;
          break;
        default: fail("bad escape");
      }
    }
  }
  Json parse_value() {
    skip_ws();
    if (i_ >= t_.size()) fail("unexpected end");
    Json v;
    const char c = t_[i_];
    if (c == '{') {
      v.kind = Json::object;
      ++i_;
      skip_ws();
      if (i_ < t_.size() && t_[i_] == '}') return ++i_, v;
      while (true) {
        skip_ws();
        std::string k = parse_string();
        expect(':');
        if (!v.fields.emplace(k, parse_value()).second) fail("duplicate key " + k);
        skip_ws();
        if (i_ < t_.size() && t_[i_] == ',') {
          ++i_;
          continue;
        }
        expect('}');
        return v;
      }
    }
    if (c == '[') {
      v.kind = Json::array;
      ++i_;
      skip_ws();
      if (i_ < t_.size() && t_[i_] == ']') return ++i_, v;
      while (true) {
        v.items.push_back(parse_value());
        skip_ws();
        if (i_ < t_.size() && t_[i_] == ',') {
          ++i_;
          continue;
        }
        expect(']');
        return v;
      }
    }
    if (c == '"') {
      v.kind = Json::string;
      v.s = parse_string();
      return v;
    }
    if (literal("null")) return v;
    if (literal("true")) return v.kind = Json::boolean, v.b = true, v;
    if (literal("false")) return v.kind = Json::boolean, v;
    // JSON number grammar: -?(0|[1-9]d*)(.d+)?([eE][+-]?d+)?
    const std::size_t start = i_;
    if (t_[i_] == '-') ++i_;
    const auto digits = [&] {
      const std::size_t s0 = i_;
      while (i_ < t_.size() && std::isdigit(static_cast<unsigned char>(t_[i_]))) ++i_;
      if (i_ == s0) fail("expected digits");
    };
    if (i_ < t_.size() && t_[i_] == '0') ++i_;
    else digits();
    if (i_ < t_.size() && t_[i_] == '.') ++i_, digits();
    if (i_ < t_.size() && (t_[i_] == 'e' || t_[i_] == 'E')) {
      ++i_;
      if (i_ < t_.size() && (t_[i_] == '+' || t_[i_] == '-')) ++i_;
      digits();
    }
    v.kind = Json::number;
    v.n = std::stod(t_.substr(start, i_ - start));
    return v;
  }
  const std::string& t_;
  std::size_t i_ = 0;
};

Json parse(const std::string& line) { return Parser(line).parse_document(); }

using testing::read_lines;

GraspPlan sample_plan() {
  GraspPlan p;
  p.track_id = 7;
  p.plan_time_s = 12.5;
  p.diameter_mm = 71.25;
  p.inflate_s = 0.17;
  p.fruit_at_plan_m = {0.1, -0.4, 0.03};
  p.belt_velocity_m_s = {0.1, 0.0};
  p.moving = true;
  p.intercept_time_s = 13.25;
  p.valve_on_time_s = 13.57;
  p.closed_time_s = 13.72;
  p.lift_time_s = 13.74;
  p.grasp_point_m = {0.2, -0.4, 0.03};
  p.approach_flange = isometry_from_ur_pose({0.18, -0.4, 0.23, 3.14159265, 0, 0});
  p.ideal_cycle_s = 3.5;
  return p;
}

PickRecord sample_record(int id, const std::string& outcome) {
  PickRecord r;
  r.id = "20260102T030405.678Z-4242-" + std::to_string(id);
  r.robot_time_s = 14.125;
  r.wall_time = "2026-01-02T03:04:05.678Z";
  r.fruit_id = id;
  r.pixel = {320.5, 240.25};
  r.estimate_m = {0.1, -0.4, 0.03};
  r.plan = sample_plan();
  r.outcome = outcome;
  r.state_s = {{"APPROACH", 0.75}, {"GRASP", 0.5}};
  return r;
}

TEST(PickLog, LineIsJsonWithTheRecordsValues) {
  const std::string line = PickLog::to_json_line(sample_record(7, "fault: arm \"stopped\"\n"));
  EXPECT_EQ(line.find('\n'), std::string::npos);
  const Json j = parse(line);
  ASSERT_EQ(j.kind, Json::object);
  EXPECT_EQ(line.rfind("{\"id\":\"20260102T030405.678Z-4242-7\",", 0), 0u) << "the id is the first key: " << line;
  EXPECT_EQ(j["id"].s, "20260102T030405.678Z-4242-7");
  EXPECT_DOUBLE_EQ(j["robot_time_s"].n, 14.125);
  EXPECT_EQ(j["wall_time"].s, "2026-01-02T03:04:05.678Z");
  EXPECT_EQ(j["fruit_id"].n, 7);
  ASSERT_EQ(j["pixel"].items.size(), 2u);
  EXPECT_DOUBLE_EQ(j["pixel"].items[1].n, 240.25);
  ASSERT_EQ(j["estimate_m"].items.size(), 3u);
  EXPECT_DOUBLE_EQ(j["estimate_m"].items[1].n, -0.4);
  EXPECT_EQ(j["outcome"].s, "fault: arm \"stopped\"\n");
  EXPECT_DOUBLE_EQ(j["state_s"]["APPROACH"].n, 0.75);
  EXPECT_DOUBLE_EQ(j["state_s"]["GRASP"].n, 0.5);
  const Json& plan = j["plan"];
  ASSERT_EQ(plan.kind, Json::object);
  EXPECT_EQ(plan["track_id"].n, 7);
  EXPECT_DOUBLE_EQ(plan["intercept_time_s"].n, 13.25);
  EXPECT_DOUBLE_EQ(plan["lift_time_s"].n, 13.74);
  EXPECT_DOUBLE_EQ(plan["diameter_mm"].n, 71.25);
  EXPECT_TRUE(plan["moving"].b);
  ASSERT_EQ(plan["approach_flange"].items.size(), 6u);
  EXPECT_NEAR(plan["approach_flange"].items[2].n, 0.23, 1e-12);
  EXPECT_NEAR(plan["approach_flange"].items[3].n, 3.14159265, 1e-9);
  EXPECT_DOUBLE_EQ(plan["grasp_point_m"].items[0].n, 0.2);
}

TEST(PickLog, NoPlanIsNull) {
  PickRecord r = sample_record(3, "aborted");
  r.plan.reset();
  const Json j = parse(PickLog::to_json_line(r));
  EXPECT_EQ(j["plan"].kind, Json::null);
  EXPECT_EQ(j["outcome"].s, "aborted");
}

TEST(PickLog, FeedbackDecisionsAreRecordedWithTheirMeasure) {
  PickRecord r = sample_record(4, "placed");
  r.feedback.push_back({12.5, "reduce_pressure", "indentation 2.3 mm \u2265 ease_at 2.0 mm (frame 14)"});
  r.feedback.push_back({12.9, "abort", "indentation 4.1 mm \u2265 abort_at 4.0 mm"});
  const Json j = parse(PickLog::to_json_line(r));
  ASSERT_EQ(j["feedback"].items.size(), 2u);
  EXPECT_DOUBLE_EQ(j["feedback"].items[0]["robot_time_s"].n, 12.5);
  EXPECT_EQ(j["feedback"].items[0]["action"].s, "reduce_pressure");
  EXPECT_EQ(j["feedback"].items[1]["reason"].s, "indentation 4.1 mm \u2265 abort_at 4.0 mm");
  EXPECT_EQ(parse(PickLog::to_json_line(sample_record(5, "placed")))["feedback"].items.size(), 0u);
}

TEST(PickLog, AppendsAcrossReopenAndCreatesFolder) {
  testing::TempDir dir;
  const auto path = dir / "logs/run1/picks.jsonl";
  {
    PickLog log(path);
    EXPECT_EQ(log.path(), path);
    log.append(sample_record(1, "grasped"));
    log.append(sample_record(2, "verified_missed"));
    // Synced on return: visible to a reader while the log is still open.
    EXPECT_EQ(read_lines(path).size(), 2u);
  }
  {
    PickLog log(path);
    PickRecord r = sample_record(3, "grasped");
    r.wall_time.clear();  // filled in with the current UTC time
    log.append(r);
  }
  const auto lines = read_lines(path);
  ASSERT_EQ(lines.size(), 3u);
  for (int k = 0; k < 3; ++k) EXPECT_EQ(parse(lines[static_cast<std::size_t>(k)])["fruit_id"].n, k + 1);
  EXPECT_EQ(parse(lines[1])["outcome"].s, "verified_missed");
  const std::string stamp = parse(lines[2])["wall_time"].s;
  ASSERT_EQ(stamp.size(), 24u) << stamp;  // YYYY-MM-DDTHH:MM:SS.mmmZ
  EXPECT_EQ(stamp[10], 'T');
  EXPECT_EQ(stamp.back(), 'Z');
}

TEST(PickLog, AttemptIdsAreTheRunIdAndACount) {
  testing::TempDir dir;
  PickLog log(dir / "picks.jsonl");
  // "<UTC yyyymmddThhmmss.mmmZ>-<pid>[.k]"
  const std::string run = log.run_id();
  ASSERT_GE(run.size(), 21u) << run;
  EXPECT_EQ(run[8], 'T') << run;
  EXPECT_EQ(run.substr(19, 2), "Z-") << run;
  EXPECT_EQ(run.substr(21, std::to_string(::getpid()).size()), std::to_string(::getpid())) << run;
  EXPECT_EQ(log.next_attempt_id(), run + "-1");
  EXPECT_EQ(log.next_attempt_id(), run + "-2");
  PickRecord r = sample_record(1, "started");
  r.id = log.next_attempt_id();
  log.append(r);
  EXPECT_EQ(parse(read_lines(log.path()).at(0))["id"].s, run + "-3");
}

TEST(PickLog, UnopenablePathThrowsNamingIt) {
  testing::TempDir dir;
  const auto file = dir.write("not_a_folder", "x");
  const auto path = file / "picks.jsonl";
  try {
    PickLog log(path);
    FAIL() << "opened a log below a regular file";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(path.string()), std::string::npos) << e.what();
  }
}

TEST(PickLog, FailedWriteIsCountedNotThrown) {
  // /dev/full opens but refuses every write (ENOSPC). Losing a log line must not
  // stop the cell: append() reports it by its result and failed_records().
  ASSERT_TRUE(std::filesystem::exists("/dev/full")) << "Linux provides /dev/full; this test needs it";
  PickLog log("/dev/full");
  bool written = true;
  EXPECT_NO_THROW(written = log.append(sample_record(1, "grasped")));
  EXPECT_FALSE(written);
  EXPECT_EQ(log.failed_records(), 1u);
}

}  // namespace
}  // namespace softpick
