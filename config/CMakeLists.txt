# stipple::config — the config model, loader and validation.
add_library(stipple_config STATIC config.cpp)
add_library(stipple::config ALIAS stipple_config)
target_link_libraries(stipple_config PUBLIC stipple::drivers stipple::pipeline PRIVATE stipple::common)
stipple_set_warnings(stipple_config)

install(FILES examples/replay.json examples/aravis.json DESTINATION ${CMAKE_INSTALL_DATADIR}/stipple/examples)
