# Every dependency comes from Debian; a missing one stops the configure step with
# the package that provides it, so `tools/install-deps` is the only fix needed.
function(softpick_require found what debian_package)
  if(NOT ${found})
    message(FATAL_ERROR
      "softpick: ${what} not found. Install the Debian package '${debian_package}' "
      "(or run tools/install-deps, which installs every dependency).")
  endif()
endfunction()

find_package(Threads REQUIRED)
find_package(Eigen3 3.4 QUIET NO_MODULE)
softpick_require(Eigen3_FOUND "Eigen 3.4" libeigen3-dev)
find_package(OpenCV 4 QUIET COMPONENTS core imgproc imgcodecs videoio calib3d highgui)
softpick_require(OpenCV_FOUND "OpenCV 4 (core imgproc imgcodecs videoio calib3d)" libopencv-dev)
# libpng directly, for PNG frames written without row filters (camera/png_writer).
find_package(PNG QUIET)
softpick_require(PNG_FOUND "libpng" libpng-dev)
find_package(yaml-cpp QUIET)
softpick_require(yaml-cpp_FOUND "yaml-cpp" libyaml-cpp-dev)
find_package(fmt QUIET)
softpick_require(fmt_FOUND "fmt" libfmt-dev)
find_package(spdlog QUIET)
softpick_require(spdlog_FOUND "spdlog" libspdlog-dev)
find_package(CLI11 QUIET)
softpick_require(CLI11_FOUND "CLI11" libcli11-dev)

find_package(PkgConfig QUIET)
softpick_require(PkgConfig_FOUND "pkg-config" pkg-config)
pkg_check_modules(MODBUS QUIET IMPORTED_TARGET libmodbus)
softpick_require(MODBUS_FOUND "libmodbus" libmodbus-dev)
pkg_check_modules(GPIOD QUIET IMPORTED_TARGET libgpiodcxx libgpiod)
softpick_require(GPIOD_FOUND "libgpiod (C and C++ bindings)" libgpiod-dev)

if(SOFTPICK_BUILD_TESTS)
  find_package(GTest QUIET)
  softpick_require(GTest_FOUND "GoogleTest" "libgtest-dev libgmock-dev")
endif()
if(SOFTPICK_BUILD_BENCH)
  find_package(benchmark QUIET)
  softpick_require(benchmark_FOUND "Google Benchmark" libbenchmark-dev)
endif()
