# web/: the status page. Every asset file here is embedded into the binary at build time
# (embed.cmake) as facebox_web; the HTTP server serves only what is in that table.
# Build and documentation files are not assets:
set(FACEBOX_WEB_NOT_ASSETS CMakeLists.txt embed.cmake README.md web_assets.hpp web_assets.cpp)
file(GLOB web_files CONFIGURE_DEPENDS RELATIVE ${CMAKE_CURRENT_SOURCE_DIR}
  ${CMAKE_CURRENT_SOURCE_DIR}/*)
set(web_assets "")
set(web_asset_paths "")
foreach(name IN LISTS web_files)
  if(NOT name IN_LIST FACEBOX_WEB_NOT_ASSETS AND NOT IS_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/${name})
    list(APPEND web_assets ${name})
    list(APPEND web_asset_paths ${CMAKE_CURRENT_SOURCE_DIR}/${name})
  endif()
endforeach()
list(JOIN web_assets "|" web_assets_arg)

set(generated ${CMAKE_CURRENT_BINARY_DIR}/web_assets_data.cpp)
add_custom_command(OUTPUT ${generated}
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR} "-DFILES=${web_assets_arg}"
          -DOUTPUT=${generated} -P ${CMAKE_CURRENT_SOURCE_DIR}/embed.cmake
  DEPENDS ${web_asset_paths} ${CMAKE_CURRENT_SOURCE_DIR}/embed.cmake
  COMMENT "Embedding web/ (${web_assets})"
  VERBATIM)

add_library(facebox_web STATIC web_assets.cpp ${generated})
target_include_directories(facebox_web PUBLIC ${PROJECT_SOURCE_DIR})
