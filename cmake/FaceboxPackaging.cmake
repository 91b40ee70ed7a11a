# `cmake --install` layout and the .deb (CPack). The presets use the prefix /usr (a box):
#   cmake --preset release && cmake --build --preset release
#   cd build/release && cpack -G DEB
include(GNUInstallDirs)
install(TARGETS facebox RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
# The default config as /etc/facebox/facebox.toml (a dpkg conffile: local edits survive
# upgrades).
install(FILES ${PROJECT_SOURCE_DIR}/config/facebox.toml DESTINATION ${CMAKE_INSTALL_FULL_SYSCONFDIR}/facebox)
install(FILES ${PROJECT_SOURCE_DIR}/README.md ${PROJECT_SOURCE_DIR}/docs/CONFIG.md
              ${PROJECT_SOURCE_DIR}/docs/LAYOUT.md ${PROJECT_SOURCE_DIR}/docs/layout.svg
              ${PROJECT_SOURCE_DIR}/docs/HARDWARE.md
        DESTINATION ${CMAKE_INSTALL_DOCDIR})

set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME facebox)
set(CPACK_PACKAGE_VENDOR "facebox")
set(CPACK_PACKAGE_CONTACT "facebox developers <dev@facebox.local>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "headless facial motion capture appliance daemon")
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION video)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_PACKAGE_DEPENDS "systemd, udev")
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA
    ${PROJECT_SOURCE_DIR}/systemd/debian/postinst ${PROJECT_SOURCE_DIR}/systemd/debian/prerm
    ${PROJECT_SOURCE_DIR}/systemd/debian/conffiles)
include(CPack)
