// stipple: the command-line tool (wiring only; each subcommand lives in tools/cmd_*.cpp).
#include <CLI/CLI.hpp>
#include <iostream>

#include "common/log/logging.hpp"
#include "common/log/memory.hpp"
#include "common/types/error.hpp"
#include "common/version.hpp"
#include "tools/commands.hpp"

int main(int argc, char** argv) {
  stipple::keep_freed_memory();
  CLI::App app{"stipple: tools around stippled — subscribe, sample a capture once, and more."};
  app.set_version_flag("--version", std::string("stipple ") + STIPPLE_VERSION);
  app.require_subcommand(1);
  std::string log_level = "warn";
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error")->capture_default_str();
  int exit_code = 0;
  stipple::tools::add_sub_command(app, exit_code);
  stipple::tools::add_sample_command(app, exit_code);
  stipple::tools::add_synth_command(app, exit_code);
  stipple::tools::add_cameras_command(app, exit_code);
  stipple::tools::add_analyze_command(app, exit_code);
  stipple::tools::add_bench_command(app, exit_code);
  stipple::tools::add_record_command(app, exit_code);
  stipple::tools::add_calibrate_command(app, exit_code);
  stipple::tools::add_keygen_command(app, exit_code);
  app.parse_complete_callback([&] { stipple::setup_logging(log_level, "stipple"); });
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::cerr << "stipple: " << e.what() << " (see --help)\n";
    return 2;
  } catch (const stipple::InputError& e) {
    std::cerr << "stipple: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "stipple: " << e.what() << "\n";
    return 1;
  }
  return exit_code;
}
