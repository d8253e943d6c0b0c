// `softpick dry-run SOURCE`: detection, tracking and planning on recorded frames
// against a dry arm (softpick/cell/dry_run.hpp), with a progress bar.
#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <optional>

#include "cli/commands.hpp"
#include "cli/png_option.hpp"
#include "softpick/cell/dry_run.hpp"
#include "softpick/core/errors.hpp"

namespace softpick::cli {
namespace {

struct DryRunCliOptions {
  std::string source;
  std::string config;
  std::string out;
  std::string pose;
  bool no_annotate = false;
  PngEncoding annotated_png = PngEncoding::Compact;
  bool quiet = false;
};

/// dry-run-<name of the source> in the current folder ("clip" for clip.avi).
std::filesystem::path default_out_dir(const std::filesystem::path& source) {
  std::filesystem::path p = source.lexically_normal();
  if (p.filename().empty()) p = p.parent_path();
  std::error_code ec;
  const std::string name = std::filesystem::is_directory(p, ec) ? p.filename().string() : p.stem().string();
  return std::filesystem::current_path() / ("dry-run-" + (name.empty() || name == "." ? "source" : name));
}

/// frames done/total, frames/s and ETA on one terminal line (stderr).
class ProgressBar {
 public:
  explicit ProgressBar(bool enabled) : enabled_(enabled) {}
  void update(const DryRunProgress& p) {
    if (!enabled_) return;
    // Redrawing every frame at hundreds of frames/s would cost more than the work.
    if (p.elapsed_s - last_draw_s_ < 0.1 && p.frames_done != p.frames_total) return;
    last_draw_s_ = p.elapsed_s;
    const double fps = p.elapsed_s > 0 ? static_cast<double>(p.frames_done) / p.elapsed_s : 0.0;
    std::string line;
    if (p.frames_total > 0) {
      constexpr int kWidth = 30;
      const double f = std::min(1.0, static_cast<double>(p.frames_done) / static_cast<double>(p.frames_total));
      const int filled = static_cast<int>(f * kWidth);
      const double eta_s = fps > 0 ? static_cast<double>(p.frames_total - std::min(p.frames_done, p.frames_total)) / fps : 0.0;
      line = fmt::format("[{}{}] {}/{} frames  {:.1f} frames/s  ETA {:.0f} s", std::string(filled, '#'),
                         std::string(kWidth - filled, '.'), p.frames_done, p.frames_total, fps, eta_s);
    } else {
      line = fmt::format("{} frames  {:.1f} frames/s", p.frames_done, fps);
    }
    std::fprintf(stderr, "\r\033[K%s", line.c_str());
    std::fflush(stderr);
    drawn_ = true;
  }
  void end() {
    if (drawn_) std::fprintf(stderr, "\n");
  }

 private:
  bool enabled_;
  bool drawn_ = false;
  double last_draw_s_ = -1;
};

int dry_run_main(const DryRunCliOptions& o) {
  if (o.quiet) spdlog::set_level(spdlog::level::warn);
  const std::filesystem::path source(o.source);
  DryRunConfig resolved = dry_run_config(source, o.config);
  for (const auto& n : resolved.notes) spdlog::info("dry-run: {}", n);
  DryRunOptions options;
  options.source = source;
  options.out_dir = o.out.empty() ? default_out_dir(source) : std::filesystem::path(o.out);
  options.annotate = !o.no_annotate;
  options.annotated_png = o.annotated_png;
  if (!o.pose.empty()) options.pose = parse_ur_pose(o.pose);
  DryRun dry_run(std::move(resolved.config), options);
  ProgressBar bar(!o.quiet && isatty(STDERR_FILENO) == 1);
  DryRunSummary summary = dry_run.run([&](const DryRunProgress& p) { bar.update(p); });
  bar.end();
  summary.notes.insert(summary.notes.begin(), resolved.notes.begin(), resolved.notes.end());
  if (!o.quiet) {
    std::cout << dry_run_summary_text(summary);
    std::cout << fmt::format("  outputs in {}\n", options.out_dir.string());
  }
  return 0;
}

}  // namespace

CommandRunner register_dry_run(CLI::App& app) {
  auto o = std::make_shared<DryRunCliOptions>();
  CLI::App* cmd = app.add_subcommand("dry-run", "Detect, track and plan on recorded frames with no arm moving");
  cmd->add_option("source", o->source, "Session folder (softpick run --record), image folder or video file")
      ->required();
  cmd->add_option("-c,--config", o->config,
                  "Cell config (default: the session's copy, else config/sim.yaml)");
  cmd->add_option("--out", o->out, "Output folder (default dry-run-<source name> here)");
  cmd->add_option("--pose", o->pose, "Flange pose x,y,z,rx,ry,rz [m, rad] for frames without one "
                                     "(default the config's look_pose)");
  cmd->add_flag("--no-annotate", o->no_annotate, "Do not write annotated frames");
  add_png_encoding_option(cmd, "--annotated-png", o->annotated_png,
                          "How annotated frames are written: compact is about half the size, stored (raw "
                          "pixels) the fastest to write");
  cmd->add_flag("--quiet", o->quiet, "No progress bar or summary (warnings only)");
  return [o] { return dry_run_main(*o); };
}

}  // namespace softpick::cli
