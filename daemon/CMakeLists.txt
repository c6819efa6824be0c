# stipple::daemon — stippled's service, publisher, control socket, CURVE/ZAP, sd_notify
# and signal handling (a library, so tests link it); main.cpp is the only code the
# tests do not share.
add_library(stipple_daemon STATIC control.cpp endpoints.cpp notify.cpp publisher.cpp security.cpp service.cpp
  signals.cpp)
add_library(stipple::daemon ALIAS stipple_daemon)
target_link_libraries(stipple_daemon
  PUBLIC stipple::config stipple::drivers stipple::pipeline stipple::wire stipple::common cppzmq
         nlohmann_json::nlohmann_json
  PRIVATE spdlog::spdlog PkgConfig::SYSTEMD Threads::Threads)
stipple_set_warnings(stipple_daemon)

add_executable(stippled main.cpp)
target_link_libraries(stippled PRIVATE stipple::daemon stipple::common CLI11::CLI11 spdlog::spdlog)
stipple_set_warnings(stippled)
install(TARGETS stippled RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
