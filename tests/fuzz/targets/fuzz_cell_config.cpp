// The cell config YAML: arbitrary bytes as a config file, loaded with
// load_cell_config (src/config/cell_config.cpp over yaml_reader.cpp), as
// `softpick --config FILE` does. The file is written to a scratch folder per run
// (there is no from-string loader); a relative colour_model_file resolves into
// that folder, where nothing else exists.
// Expected outcome for bad input: ConfigError / CalibrationError / InputError
// naming the file and key. A raw YAML::Exception (or anything not softpick::Error)
// escaping is a finding.
#include "fuzz_support.hpp"
#include "softpick/config/cell_config.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = softpick::fuzz::write_file("cell.yaml", data, size);
  softpick::fuzz::guard([&] { (void)softpick::load_cell_config(path); });
  return 0;
}
