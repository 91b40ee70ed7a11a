include(GoogleTest)

# facebox_test(NAME SOURCES... LIBS ...): one GoogleTest binary, its cases registered in ctest.
function(facebox_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    FACEBOX_SOURCE_DIR="${PROJECT_SOURCE_DIR}" FACEBOX_BINARY_DIR="${PROJECT_BINARY_DIR}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "${T_LABELS}")
endfunction()

facebox_test(pipeline_tests LABELS unit
  SOURCES unit/test_chroma_key.cpp unit/test_chroma_simd.cpp unit/test_tracker.cpp unit/test_recovery.cpp unit/test_slip.cpp unit/test_smoothing.cpp
          unit/test_nnls.cpp unit/test_solver.cpp unit/test_calibration.cpp
          unit/test_eye_measure.cpp unit/test_timecode.cpp
  LIBS facebox_pipeline)

if(NOT FACEBOX_PIPELINE_ONLY)
  # Test doubles (a scripted camera, a button panel without hardware): for the tests only,
  # never in the product.
  add_library(facebox_testing STATIC support/test_camera.cpp support/fake_button_panel.cpp)
  target_link_libraries(facebox_testing PUBLIC facebox_hal)
  facebox_test(app_tests LABELS unit
    SOURCES unit/test_config.cpp unit/test_profile_io.cpp unit/test_sources.cpp
            unit/test_synth.cpp unit/test_layout.cpp unit/test_calibration_controller.cpp
            unit/test_takes.cpp unit/test_channels.cpp unit/test_profile_store.cpp
            unit/test_daemon.cpp unit/test_api_json.cpp unit/test_discovery.cpp
            unit/test_udp_encoders.cpp
            unit/test_preview.cpp unit/test_fuzz_regressions.cpp unit/test_reference_video.cpp
            unit/test_rig_synth.cpp unit/test_rig_eyes.cpp unit/test_lens.cpp unit/test_rig_lighting.cpp
    LIBS facebox_app facebox_testing facebox::opencv_core facebox::opencv_imgcodecs)
  # test_udp_encoders.cpp reads the OSC bundles back with liblo's own parser.
  target_link_libraries(app_tests PRIVATE PkgConfig::LIBLO)
  # test_fuzz_regressions.cpp makes its test JPEG with TurboJPEG.
  target_link_libraries(app_tests PRIVATE PkgConfig::TURBOJPEG)
  facebox_test(e2e_tests LABELS e2e
    SOURCES e2e/test_cli.cpp e2e/test_end_to_end.cpp e2e/test_daemon_cli.cpp
            e2e/test_oscdump.cpp
    LIBS facebox_app)
  add_dependencies(e2e_tests facebox)
  target_compile_definitions(e2e_tests PRIVATE FACEBOX_BIN="$<TARGET_FILE:facebox>")
  # Timecode (issue 14): the clock mapping with injected and real clocks (adjtimex), LTC encoded
  # with libltc's encoder and decoded through hal/ltc_input's decoder, sample clock and tracker
  # (the ALSA capture itself: tests/vm/scenarios/ltc.sh).
  facebox_test(timecode_tests LABELS unit
    SOURCES unit/test_timecode_clock.cpp unit/test_ltc.cpp
    LIBS facebox_timecode facebox_hal_ltc PkgConfig::LTC)
  # hal/: button debounce, press/hold, LED patterns, the fake panel; the libgpiod backend
  # only as far as a machine without GPIO allows (gpio-sim in the VM harness does the rest).
  facebox_test(hal_tests LABELS unit SOURCES unit/test_buttons.cpp unit/test_gpio_panel.cpp
    LIBS facebox_hal facebox_testing)
  # Eyes: the synth's eyes (hal/synth) and their measurement (pipeline/eyes) on its frames,
  # and in the pipeline with the shipped config's [[eye]] windows.
  facebox_test(eye_tests LABELS unit SOURCES unit/test_eyes.cpp unit/test_pipeline_eyes.cpp
            unit/test_eye_channels.cpp
    LIBS facebox_app facebox_hal facebox_config)
  # hal/ cameras: V4L2 logic and the backend over a fake device, MJPEG decoding, the source
  # adapter's pacing, reconnects through the camera manager (real /dev/video*: the VM harness).
  facebox_test(camera_tests LABELS unit
    SOURCES unit/test_camera.cpp unit/test_camera_mjpeg.cpp unit/test_camera_v4l2.cpp
            unit/test_camera_manager.cpp
            unit/test_camera_libcamera.cpp
            unit/test_usb.cpp
            unit/test_device_list.cpp
    LIBS facebox_hal facebox_testing PkgConfig::TURBOJPEG)
endif()

# Own binary: it interposes the allocator to count allocations on the hot path.
facebox_test(alloc_tests LABELS unit SOURCES unit/test_no_alloc.cpp LIBS facebox_pipeline)
if(NOT FACEBOX_PIPELINE_ONLY)
  # ... and with hal/'s OpenCV lens in the pipeline (the cross build has no hal/).
  target_link_libraries(alloc_tests PRIVATE facebox_hal_lens facebox_timecode)
  target_compile_definitions(alloc_tests PRIVATE FACEBOX_WITH_HAL_LENS=1 FACEBOX_WITH_TIMECODE=1)
endif()

if(NOT FACEBOX_PIPELINE_ONLY)
  # The reference video's offer() on the pipeline thread (its own binary for the same reason).
  facebox_test(video_alloc_tests LABELS unit SOURCES unit/test_reference_video_alloc.cpp
    LIBS facebox_app)
endif()

if(NOT FACEBOX_PIPELINE_ONLY)
  # Every tool and module the tests use comes from a package scripts/deps.sh --test installs
  # (tests/requirements.txt): a tool installed by hand cannot hide a fresh machine's failure.
  add_test(NAME test_requirements COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check_requirements.sh ${PROJECT_SOURCE_DIR})
  set_tests_properties(test_requirements PROPERTIES LABELS unit)
endif()

if(NOT FACEBOX_PIPELINE_ONLY)
  # The generated systemd unit: systemd-analyze verify and security (exposure <= 2.5),
  # sysusers.d, and the .deb's maintainer scripts and conffiles.
  add_test(NAME systemd_unit COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/systemd/check_unit.sh ${PROJECT_BINARY_DIR})
  set_tests_properties(systemd_unit PROPERTIES LABELS unit SKIP_RETURN_CODE 77)
endif()

if(NOT FACEBOX_PIPELINE_ONLY)
  # web/: the embedded status page files. The page itself in Chromium against the real daemon
  # (tests/web/run.sh, playwright-core; skipped when chromium or node cannot run).
  facebox_test(web_tests LABELS unit SOURCES unit/test_web_assets.cpp LIBS facebox_web)
  add_test(NAME web_status_page COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/web/run.sh
    $<TARGET_FILE:facebox> ${CMAKE_CURRENT_BINARY_DIR}/web-artifacts)
  set_tests_properties(web_status_page PROPERTIES LABELS e2e SKIP_RETURN_CODE 77 TIMEOUT 300)
endif()

if(NOT FACEBOX_PIPELINE_ONLY)
  # The daemon's HTTP, WebSocket and UDP outputs against real third-party clients: liblo's
  # oscdump, Debian's python3-websockets, a Live Link decoder written from protocols.md.
  add_test(NAME network_e2e
    COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/net/test_network.py $<TARGET_FILE:facebox> ${PROJECT_SOURCE_DIR})
  set_tests_properties(network_e2e PROPERTIES LABELS e2e TIMEOUT 300)
  # Hostile and careless clients: endless WebSocket messages, connection caps, EMFILE, clients
  # that vanish, bytes that are not UTF-8 (issue 10).
  add_test(NAME network_hostile
    COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/net/test_hostile.py $<TARGET_FILE:facebox> ${PROJECT_SOURCE_DIR})
  set_tests_properties(network_hostile PROPERTIES LABELS e2e TIMEOUT 300)
  # Live Link Face's OSC remote verbs with liblo's oscsend and oscdump, /Transport over TCP,
  # the take's Live Link Face CSV read by the importer's rules (tests/stage, issue 14).
  add_test(NAME stage_remote
    COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/stage/test_remote.py $<TARGET_FILE:facebox> ${PROJECT_SOURCE_DIR})
  set_tests_properties(stage_remote PROPERTIES LABELS e2e TIMEOUT 300)
  # Discovery against a real avahi-daemon on a private D-Bus system bus, in network and mount
  # namespaces of its own where allowed (tests/net/test_discovery.py says how): two boxes
  # advertised, `facebox discover` and avahi-browse list them, collisions, no daemon, no bus.
  # Skipped (77) only where avahi-daemon cannot run (not root and no user namespaces).
  add_test(NAME discovery_e2e
    COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/net/test_discovery.py $<TARGET_FILE:facebox> ${PROJECT_SOURCE_DIR})
  set_tests_properties(discovery_e2e PROPERTIES LABELS e2e SKIP_RETURN_CODE 77 TIMEOUT 300)
endif()

if(NOT FACEBOX_PIPELINE_ONLY)
  # tests/vm/: the daemon against real kernel drivers (vivid, vimc, gpio-sim, v4l2loopback) and
  # real power cuts on a virtio disk, in a qemu VM under software emulation (tests/vm/README.md).
  # One test per scenario; skipped (77) only where qemu cannot run. Downloads and builds are cached in the build tree's vm-cache.
  set(FACEBOX_VM_SCENARIOS vivid unplug)
  foreach(scenario buttons libcamera loopback powercut ltc)
    if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/vm/scenarios/${scenario}.sh)
      list(APPEND FACEBOX_VM_SCENARIOS ${scenario})
    endif()
  endforeach()
  foreach(scenario ${FACEBOX_VM_SCENARIOS})
    add_test(NAME vm_${scenario}
      COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/vm/run.sh ${scenario} --facebox $<TARGET_FILE:facebox>
              --cache ${CMAKE_BINARY_DIR}/vm-cache)
    # RESOURCE_LOCK: the scenarios share one cache (and the initramfs rebuild); one VM at a
    # time also keeps TCG's timing on 2 cores honest.
    set_tests_properties(vm_${scenario} PROPERTIES LABELS vm SKIP_RETURN_CODE 77 TIMEOUT 600
      RESOURCE_LOCK facebox_vm)
  endforeach()
  # powercut boots the VM 11 times: ~10 min measured on a busy 2-core machine (load 5-7).
  if(TEST vm_powercut)
    set_tests_properties(vm_powercut PROPERTIES TIMEOUT 1500)
  endif()
endif()
