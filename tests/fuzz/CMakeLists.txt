# tests/fuzz: libFuzzer targets (FACEBOX_FUZZ, the `fuzz` preset; see README.md). Each links
# only the small library it fuzzes. The libraries are compiled with
# -fsanitize=fuzzer-no-link,address,undefined (the preset's CMAKE_CXX_FLAGS); the targets get
# libFuzzer's main with -fsanitize=fuzzer.
set(FACEBOX_FUZZ_TARGETS "")
function(facebox_fuzz name)
  cmake_parse_arguments(F "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${name}.cpp ${F_SOURCES})
  target_link_libraries(${name} PRIVATE ${F_LIBS})
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  # Replay: the target over its seed corpus and the regression inputs (crashes it found,
  # fixed since), once each, no fuzzing. tests/fuzz/run.sh does the fuzzing itself.
  set(dict "")
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${name}.dict)
    set(dict -dict=${CMAKE_CURRENT_SOURCE_DIR}/${name}.dict)
  endif()
  set(inputs ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${name})
    list(APPEND inputs ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${name})
  endif()
  add_test(NAME fuzz_replay_${name} COMMAND ${name} -runs=0 ${dict} ${inputs})
  set_tests_properties(fuzz_replay_${name} PROPERTIES LABELS fuzz)
  set(FACEBOX_FUZZ_TARGETS ${FACEBOX_FUZZ_TARGETS} ${name} PARENT_SCOPE)
endfunction()

facebox_fuzz(fuzz_config LIBS facebox_config)
facebox_fuzz(fuzz_profile LIBS facebox_files)
facebox_fuzz(fuzz_http LIBS facebox_router)
target_compile_definitions(fuzz_http PRIVATE FACEBOX_FUZZ_CONFIG="${PROJECT_SOURCE_DIR}/config/facebox.toml"
  # Boost.Beast 1.74's parse_chunk_header asserts n >= 5 where a chunked body's "0\r\n" can
  # end the input (fixed upstream by Beast PR 2861, Boost 1.86): Boost's asserts off, as in
  # the product's NDEBUG build, where the parser then asks for more. README.md, item 5.
  BOOST_DISABLE_ASSERTS)
facebox_fuzz(fuzz_mjpeg LIBS facebox_hal_formats)
# frame_source.cpp (the source-string parser) is compiled in with stand-ins for the OpenCV and
# demo sources it can also open, so that only the yuyv: path is linked.
facebox_fuzz(fuzz_yuyv SOURCES ${PROJECT_SOURCE_DIR}/hal/frame_source.cpp LIBS facebox_hal_formats facebox_hal_core)
