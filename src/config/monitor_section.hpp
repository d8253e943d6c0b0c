#pragma once
// Reading the `monitor:` section (private to the config part).
#include "softpick/config/yaml_reader.hpp"
#include "softpick/monitor/monitor_config.hpp"

namespace softpick::config_detail {

/// Validates every key: the source and its cameras/folders, the calibration
/// (stereo_file, or rectified with focal_px and baseline_m), hand_stereo_file,
/// thresholds 0 < ease_at_mm < abort_at_mm, the matcher's parameters. An absent
/// or disabled section gives a disabled monitor (its other keys still checked).
MonitorConfig read_monitor(const YamlMap& m);

}  // namespace softpick::config_detail
