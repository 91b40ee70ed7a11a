# firmware-app/: the daemon and the CLI. facebox_app is everything but main(), so the tests
# link exactly what the binary runs.
add_library(facebox_app STATIC
  config.cpp
  profile_io.cpp
  csv.cpp
  progress.cpp
  layout_svg.cpp
  cmd_check_config.cpp
  cmd_calibrate.cpp
  cmd_replay.cpp
  cmd_synth.cpp
  cmd_run.cpp
  offline.cpp
)
target_include_directories(facebox_app PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_definitions(facebox_app PUBLIC FACEBOX_DEFAULT_CONFIG="${PROJECT_SOURCE_DIR}/config/facebox.toml")
target_link_libraries(facebox_app PUBLIC facebox_hal facebox_pipeline PkgConfig::TOMLPP
  nlohmann_json::nlohmann_json spdlog::spdlog CLI11::CLI11 Threads::Threads)

add_executable(facebox main.cpp)
target_link_libraries(facebox PRIVATE facebox_app)
