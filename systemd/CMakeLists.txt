# The unit and the default config. Installed paths are worked out at install time, so
# `cmake --install build --prefix P` (and DESTDIR) get a unit whose ExecStart and
# --config point where the files went. Prefix /usr puts the config in /etc, as
# GNUInstallDirs does.
install(CODE "
  set(_prefix \"\${CMAKE_INSTALL_PREFIX}\")
  set(_sysconf \"${CMAKE_INSTALL_SYSCONFDIR}\")
  if(NOT IS_ABSOLUTE \"\${_sysconf}\")
    if(_prefix STREQUAL \"/usr\")
      set(_sysconf \"/\${_sysconf}\")
    else()
      set(_sysconf \"\${_prefix}/\${_sysconf}\")
    endif()
  endif()
  set(_bindir \"\${_prefix}/${CMAKE_INSTALL_BINDIR}\")
  set(_datadir \"\${_prefix}/${CMAKE_INSTALL_DATADIR}/stipple\")
  set(_stage \"${CMAKE_CURRENT_BINARY_DIR}/install-stage\")
  file(READ \"${CMAKE_CURRENT_SOURCE_DIR}/stippled.service\" _unit)
  string(REPLACE \"/usr/bin/stippled\" \"\${_bindir}/stippled\" _unit \"\${_unit}\")
  string(REPLACE \"/etc/stipple/stippled.json\" \"\${_sysconf}/stipple/stippled.json\" _unit \"\${_unit}\")
  file(WRITE \"\${_stage}/stippled.service\" \"\${_unit}\")
  file(READ \"${STIPPLE_ROOT}/config/default.json\" _config)
  string(REPLACE \"../tests/data/captures/adirondack\" \"\${_datadir}/captures/adirondack\" _config \"\${_config}\")
  file(WRITE \"\${_stage}/stippled.json\" \"\${_config}\")
  file(INSTALL DESTINATION \"\${_prefix}/lib/systemd/system\" TYPE FILE FILES \"\${_stage}/stippled.service\")
  # An operator's edited config survives a reinstall.
  if(EXISTS \"\$ENV{DESTDIR}\${_sysconf}/stipple/stippled.json\")
    message(STATUS \"Keeping: \$ENV{DESTDIR}\${_sysconf}/stipple/stippled.json\")
  else()
    file(INSTALL DESTINATION \"\${_sysconf}/stipple\" TYPE FILE FILES \"\${_stage}/stippled.json\")
  endif()
")
# The capture the default config replays.
install(DIRECTORY ${STIPPLE_ROOT}/tests/data/captures/adirondack DESTINATION ${CMAKE_INSTALL_DATADIR}/stipple/captures)
