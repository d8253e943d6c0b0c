#pragma once
// The `--record-png` / `--annotated-png` style option of the commands that write
// PNG frames: one way to spell and check the encoding (softpick/camera/png_writer.hpp).
#include <CLI/CLI.hpp>
#include <string>

#include "softpick/camera/png_writer.hpp"
#include "softpick/core/errors.hpp"

namespace softpick::cli {

/// Adds `name` (stored|compact), parsed straight into `out`, whose current value
/// is the default. A bad value is a CLI parse error naming the option (exit 2).
inline CLI::Option* add_png_encoding_option(CLI::App* cmd, const std::string& name, PngEncoding& out,
                                            const std::string& help) {
  return cmd->add_option_function<std::string>(
      name,
      [&out, name](const std::string& text) {
        try {
          out = parse_png_encoding(text, name);
        } catch (const InputError& e) {
          throw CLI::ValidationError(e.what());  // the text already names the option
        }
      },
      help + " (stored|compact; default " + to_string(out) + ")");
}

}  // namespace softpick::cli
