// softpick: the command-line front end. Each subcommand is a thin layer over the
// library (see commands.hpp); this file only dispatches and maps errors to exit codes.
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <iostream>
#include <vector>

#include "cli/commands.hpp"
#include "softpick/core/errors.hpp"

int main(int argc, char** argv) {
  CLI::App app{"softpick: controller for a soft-gripper fruit-picking cell (eye-in-hand UR arm)", "softpick"};
  app.require_subcommand(1);
  app.set_version_flag("--version", std::string("softpick ") + SOFTPICK_VERSION);
  bool verbose = false;
  app.add_flag("-v,--verbose", verbose, "Debug logging");

  std::vector<std::pair<CLI::App*, softpick::cli::CommandRunner>> commands;
  auto add = [&](auto reg) {
    const std::size_t before = app.get_subcommands({}).size();
    auto runner = reg(app);
    commands.emplace_back(app.get_subcommands({})[before], std::move(runner));
  };
  add(softpick::cli::register_detect);
  add(softpick::cli::register_arm);
  add(softpick::cli::register_valve);
  add(softpick::cli::register_run);
  add(softpick::cli::register_calibrate);
  add(softpick::cli::register_dry_run);
  add(softpick::cli::register_check);
  add(softpick::cli::register_monitor);

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    // CLI11 reports a word that is no command as "A subcommand is required":
    // name the word, and the commands there are.
    std::string names;
    bool known = false;
    for (const auto* sub : app.get_subcommands({})) {
      names += (names.empty() ? "" : ", ") + sub->get_name();
      known = known || (argc > 1 && sub->get_name() == argv[1]);
    }
    if (argc > 1 && argv[1][0] != '-' && !known) {
      std::cerr << "softpick: unknown command '" << argv[1] << "' (commands: " << names << "; see softpick --help)\n";
      return 2;
    }
    app.exit(e);
    return 2;  // bad input, whatever CLI11's own code
  }

  auto logger = spdlog::stderr_color_mt("softpick");
  spdlog::set_default_logger(logger);
  spdlog::set_level(verbose ? spdlog::level::debug : spdlog::level::info);
  spdlog::set_pattern("[%H:%M:%S.%e] [%^%l%$] %v");

  for (auto& [sub, run] : commands) {
    if (!sub->parsed()) continue;
    try {
      return run();
    } catch (const softpick::InputError& e) {
      std::cerr << "softpick " << sub->get_name() << ": error: " << e.what() << "\n";
      return 2;
    } catch (const softpick::Error& e) {
      std::cerr << "softpick " << sub->get_name() << ": error: " << e.what() << "\n";
      return 1;
    } catch (const std::exception& e) {
      std::cerr << "softpick " << sub->get_name() << ": unexpected error: " << e.what() << "\n";
      return 1;
    }
  }
  return 2;
}
