#pragma once
// The subcommands of the `stipple` tool. Each adds itself to the app and sets
// `exit_code` when it runs. Errors: InputError (exit 2) propagates to main.
#include <CLI/CLI.hpp>

namespace stipple::tools {

void add_sub_command(CLI::App& app, int& exit_code);     // stipple sub
void add_sample_command(CLI::App& app, int& exit_code);  // stipple sample
void add_synth_command(CLI::App& app, int& exit_code);   // stipple synth

// stipple cameras
void add_cameras_command(CLI::App& app, int& exit_code);
void add_analyze_command(CLI::App& app, int& exit_code);    // stipple analyze
void add_bench_command(CLI::App& app, int& exit_code);      // stipple bench
void add_record_command(CLI::App& app, int& exit_code);     // stipple record
void add_calibrate_command(CLI::App& app, int& exit_code);  // stipple calibrate
void add_keygen_command(CLI::App& app, int& exit_code);     // stipple keygen

}  // namespace stipple::tools
