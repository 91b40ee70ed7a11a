# firmware-app/: the daemon and the CLI, in rooms (docs/ARCHITECTURE.md, "Where to put what"):
#   cli/      main() and one cmd_*.cpp per subcommand, the offline calibrate/replay driver
#   config/   facebox.toml -> Config (fills the hal/ settings structs), the compiled-in default
#   storage/  files on disk: profiles, takes, CSV
#   daemon/   the services `facebox run` wires together, and the controllers the buttons and
#             the HTTP API share
#   net/      HTTP/WebSocket server, routes, UDP outputs, preview
# facebox_app is everything but main(), so the tests link exactly what the binary runs.

# Parts of facebox_app that stand alone, as small libraries of their own so that the fuzz
# build (tests/fuzz, FACEBOX_FUZZ) compiles only them: the config reader, the profile and take
# files, and the HTTP API's routing. facebox_app links them all.
add_library(facebox_config STATIC
  config/config.cpp
  config/config_reader.cpp
  config/config_layout.cpp
  config/host_port.cpp
  config/box_name.cpp
)
target_include_directories(facebox_config PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(facebox_config PUBLIC facebox_hal_core facebox_pipeline)
if(FACEBOX_FUZZ)
  # toml++ compiled in (header-only) rather than Debian's shared library, so that its parser
  # is instrumented too and the fuzzer is guided through it.
  target_include_directories(facebox_config SYSTEM PUBLIC ${TOMLPP_INCLUDE_DIRS})
  # Two known toml++ 3.3 bugs the fuzzer finds at once would stop every run there; both are
  # fixed upstream after 3.4, and on both the library facebox links (Debian's, built by GCC
  # with NDEBUG) reports a parse error: see tests/fuzz/README.md. tests/unit/
  # test_fuzz_regressions.cpp holds that behaviour; the fuzz build works around them:
  #  - parse_table_header() calls parse_key() on a character that starts no key (`[[[1]]]`,
  #    `[&`): an assert (tomlplusplus issue 294, PR 301). Asserts off, as in a release build.
  #  - is_non_ascii_horizontal_whitespace() reaches TOML_UNREACHABLE on some non-ASCII code
  #    points (issues 190, 295, PR 305): UBSan's `unreachable` check off for this library.
  target_compile_definitions(facebox_config PUBLIC TOML_HEADER_ONLY=1)
  target_compile_options(facebox_config PRIVATE -fno-sanitize=unreachable
    -include ${PROJECT_SOURCE_DIR}/tests/fuzz/toml_asserts_off.h)
else()
  target_link_libraries(facebox_config PUBLIC PkgConfig::TOMLPP)
endif()

add_library(facebox_files STATIC
  storage/profile_io.cpp
  storage/csv.cpp
  storage/takes.cpp
  storage/livelink_values.cpp
  storage/livelink_csv.cpp
)
target_include_directories(facebox_files PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(facebox_files PUBLIC facebox_pipeline nlohmann_json::nlohmann_json)

# The timecode clock (daemon/timecode_clock.cpp): capture timestamps -> time of day ->
# timecode, with adjtimex's sync state and LTC from hal/. Alone, so that the allocation test
# links it without the daemon.
add_library(facebox_timecode STATIC daemon/timecode_clock.cpp)
target_include_directories(facebox_timecode PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(facebox_timecode PUBLIC facebox_hal_ltc facebox_pipeline spdlog::spdlog
  Threads::Threads)

find_package(Boost 1.74 REQUIRED)
add_library(facebox_router STATIC
  daemon/box_state.cpp
  net/api_json.cpp
  net/router.cpp
  net/api_routes.cpp
)
target_include_directories(facebox_router PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(facebox_router PUBLIC facebox_config facebox_files facebox_hal_core
  facebox_pipeline Boost::headers nlohmann_json::nlohmann_json spdlog::spdlog
  PRIVATE facebox_web)

add_library(facebox_app STATIC
  cli/progress.cpp
  cli/layout_svg.cpp
  cli/cmd_check_config.cpp
  cli/cmd_calibrate.cpp
  cli/cmd_replay.cpp
  cli/cmd_synth.cpp
  cli/cmd_synth_rig.cpp
  cli/synth_cli.cpp
  cli/cmd_run.cpp
  cli/cmd_bench.cpp
  cli/cmd_devices.cpp
  cli/cmd_lens.cpp
  cli/offline.cpp
  storage/profile_store.cpp
  storage/reference_video.cpp
  daemon/calibration_controller.cpp
  daemon/daemon.cpp
  daemon/camera_service.cpp
  daemon/control_loop.cpp
  daemon/pipeline_loop.cpp
  daemon/preview_tap.cpp
  daemon/printer.cpp
  daemon/take_recorder.cpp
  net/udp_encoders.cpp
  net/preview.cpp
  net/preview_service.cpp
  net/http_server.cpp
  net/streams.cpp
  net/udp_outputs.cpp
  net/remote_control.cpp
  net/network.cpp
  net/discovery.cpp
  cli/cmd_discover.cpp
)
target_include_directories(facebox_app PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_definitions(facebox_app PUBLIC FACEBOX_DEFAULT_CONFIG="${PROJECT_SOURCE_DIR}/config/facebox.toml")
# The default config is compiled in (default_config.hpp), so an installed binary has it
# without the source tree. Generated into the build tree; cmake re-runs when the file changes.
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/config/facebox.toml)
file(READ ${PROJECT_SOURCE_DIR}/config/facebox.toml FACEBOX_DEFAULT_CONFIG_TEXT)
configure_file(config/default_config.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/default_config.cpp @ONLY)
target_sources(facebox_app PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/default_config.cpp)
target_link_libraries(facebox_app PUBLIC facebox_config facebox_files facebox_router facebox_hal facebox_timecode facebox_pipeline PkgConfig::TOMLPP
  nlohmann_json::nlohmann_json spdlog::spdlog CLI11::CLI11 Threads::Threads
  PRIVATE facebox::opencv_core facebox::opencv_imgproc)

# sd_notify (READY=1, WATCHDOG=1, STATUS=) for the Type=notify unit: libsystemd.
pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
target_link_libraries(facebox_app PRIVATE PkgConfig::SYSTEMD)
# The vmc and osc outputs (net/udp_encoders.cpp) build their OSC bundles with liblo (GLOBAL:
# the unit tests parse them back with it).
pkg_check_modules(LIBLO REQUIRED IMPORTED_TARGET GLOBAL liblo)
target_link_libraries(facebox_app PRIVATE PkgConfig::LIBLO)
# The HTTP preview (net/preview.cpp) encodes its JPEGs with libjpeg-turbo (TurboJPEG API).
target_link_libraries(facebox_app PRIVATE PkgConfig::TURBOJPEG)
# A take's reference video (storage/reference_video.cpp): the .mov muxed by libavformat (its
# JPEGs come from hal/frame_jpeg). libavcodec only for AVPacket: no encoder of it is used.
pkg_check_modules(LIBAV REQUIRED IMPORTED_TARGET libavformat libavcodec libavutil)
target_link_libraries(facebox_app PRIVATE PkgConfig::LIBAV)

# HTTP, WebSocket and UDP on one Asio loop: Boost.Beast / Boost.Asio (header-only in 1.74),
# serving the status page embedded from web/ (Boost is found above, for facebox_router).
target_link_libraries(facebox_app PRIVATE Boost::headers facebox_web)

# Discovery (net/discovery.cpp, `facebox discover`): mDNS / DNS-SD through the system's
# avahi-daemon over D-Bus, with libavahi-client; the TXT records carry the project version.
pkg_check_modules(AVAHI REQUIRED IMPORTED_TARGET avahi-client)
target_link_libraries(facebox_app PRIVATE PkgConfig::AVAHI)
set_property(SOURCE net/discovery.cpp APPEND PROPERTY COMPILE_DEFINITIONS
  FACEBOX_VERSION="${PROJECT_VERSION}")

add_executable(facebox cli/main.cpp)
target_link_libraries(facebox PRIVATE facebox_app)
