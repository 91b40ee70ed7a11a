# systemd/: the service unit (from a template), sysusers.d and udev rules, installed by
# `cmake --install` and packaged by CPack as a .deb that creates the user and enables the
# service (postinst).
include(GNUInstallDirs)
set(FACEBOX_BINDIR ${CMAKE_INSTALL_FULL_BINDIR})
set(FACEBOX_SYSCONFDIR ${CMAKE_INSTALL_FULL_SYSCONFDIR})
set(FACEBOX_DOCDIR ${CMAKE_INSTALL_FULL_DOCDIR})
configure_file(facebox.service.in ${CMAKE_CURRENT_BINARY_DIR}/facebox.service @ONLY)

set(FACEBOX_SYSTEMD_UNITDIR lib/systemd/system CACHE STRING "unit directory, relative to the prefix")
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/facebox.service DESTINATION ${FACEBOX_SYSTEMD_UNITDIR})
install(FILES facebox.sysusers DESTINATION lib/sysusers.d RENAME facebox.conf)
install(FILES 60-facebox.rules DESTINATION lib/udev/rules.d)
