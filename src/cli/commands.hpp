#pragma once
// Each subcommand of `softpick` lives in its own cmd_<name>.cpp and registers itself
// here. A command's run function returns the process exit code: 0 ok, 1 runtime
// failure, 2 bad input (main maps InputError to 2 and any other Error to 1).
#include <CLI/CLI.hpp>
#include <functional>

namespace softpick::cli {

using CommandRunner = std::function<int()>;

/// Registers the subcommand on `app` and returns what runs it when chosen.
CommandRunner register_detect(CLI::App& app);
CommandRunner register_arm(CLI::App& app);
CommandRunner register_valve(CLI::App& app);
CommandRunner register_run(CLI::App& app);
CommandRunner register_calibrate(CLI::App& app);
CommandRunner register_dry_run(CLI::App& app);
CommandRunner register_check(CLI::App& app);
CommandRunner register_monitor(CLI::App& app);

}  // namespace softpick::cli
