// liquefy: the command-line host. Loads plugins, reads scenarios, runs them.
#include <boost/program_options.hpp>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <map>

#include "liquefy/error.hpp"
#include "liquefy/files.hpp"
#include "liquefy/law_checks.hpp"
#include "liquefy/matrix_run.hpp"
#include "liquefy/registry.hpp"
#include "liquefy/scenario.hpp"
#include "liquefy/simulation.hpp"
#include "liquefy/version.hpp"

#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

namespace po = boost::program_options;
using namespace liquefy;

static const char* kUsage = R"(usage:
  liquefy run SCENARIO [--set section.key=value]... [--out DIR] [--force] [--quiet]
  liquefy check SCENARIO [--set section.key=value]... [--calibrate SECONDS]
  liquefy resume RUN_DIR [--quiet]   (continue a stopped run from RUN_DIR/checkpoint.bin)
  liquefy matrix FILE [-j N] [--out DIR] [--set section.key=value]... [--threads N] [--retry-failed]
                      [--only PATTERN]...   (only the cells whose NAME or STAGE/NAME matches)
  liquefy matrix FILE --list | --gather | --submit slurm [--sbatch ARG]...  [--out DIR]
  liquefy matrix FILE --cell STAGE/NAME [--out DIR]   (one cell, in this process)
  liquefy plugins
  liquefy describe NAME        (a plugin name, or "run" for the framework's [run] keys)
  liquefy verify NAME [key=value]...   (the contract checks of a contact or permeability law)
  liquefy --version

  --plugin-path DIR (any command, repeatable) searches DIR for plugin libraries before
  $LIQUEFY_PLUGIN_PATH and the built-in plugins; matrix cells inherit it.
)";

// Takes every --plugin-path DIR / --plugin-path=DIR out of argv and puts the folders in front
// of $LIQUEFY_PLUGIN_PATH, which the registry reads and child processes (matrix cells) inherit.
static void take_plugin_path(int& argc, char** argv) {
  std::vector<std::string> dirs;
  int out = 1;
  for (int k = 1; k < argc; ++k) {
    std::string a = argv[k];
    std::string dir;
    if (a == "--plugin-path") {
      if (k + 1 >= argc) throw Error("--plugin-path needs a folder");
      dir = argv[++k];
    } else if (a.rfind("--plugin-path=", 0) == 0) {
      dir = a.substr(14);
    } else {
      argv[out++] = argv[k];
      continue;
    }
    std::error_code ec;
    if (dir.empty() || !std::filesystem::is_directory(dir, ec))
      throw Error("--plugin-path '" + dir + "': not a folder (expected the folder holding liquefy-NAME.so libraries)");
    if (dir.find(':') != std::string::npos)
      throw Error("--plugin-path '" + dir + "': a folder name with ':' cannot go on LIQUEFY_PLUGIN_PATH");
    dirs.push_back(std::filesystem::absolute(dir).string());
  }
  argc = out;
  argv[argc] = nullptr;
  if (dirs.empty()) return;
  std::string path;
  for (const auto& d : dirs) path += (path.empty() ? "" : ":") + d;
  if (const char* env = std::getenv("LIQUEFY_PLUGIN_PATH"); env && *env) path += std::string(":") + env;
  setenv("LIQUEFY_PLUGIN_PATH", path.c_str(), 1);
}

static void describe(const std::string& title, const std::string& description,
                     const OptionSet& opts) {
  std::cout << title << "\n  " << description << "\n\n";
  std::size_t w = 8;
  for (const auto& s : opts.specs()) w = std::max(w, s.name.size());
  for (const auto& s : opts.specs()) {
    if (s.retired) continue;
    std::string def = s.type == OptionType::String && s.default_value.empty() ? "\"\""
                                                                             : s.default_value;
    std::cout << "  " << s.name << std::string(w - s.name.size() + 2, ' ') << "= " << def;
    if (!s.unit.empty()) std::cout << " [" << s.unit << "]";
    std::cout << "  (" << to_string(s.type);
    if (s.range.min || s.range.max) std::cout << ", " << s.range.describe();
    if (!s.choices.empty()) {
      std::cout << ", one of:";
      for (const auto& c : s.choices) std::cout << " " << c;
    }
    if (s.optional) std::cout << "; unset: " << s.unset;
    std::cout << ")\n" << std::string(w + 4, ' ') << s.help << "\n";
  }
  for (const auto& g : opts.groups()) {
    std::cout << "  " << (g.required ? "exactly one of:" : "at most one of:");
    for (const auto& n : g.names) std::cout << " " << n;
    std::cout << "\n";
  }
}

static int cmd_plugins(const PluginRegistry& reg) {
  std::size_t w = 4;
  for (const auto& p : reg.plugins()) w = std::max(w, std::string(p.manifest->name).size());
  for (const auto& info : kRoles) {
    const Role r = info.role;
    for (const auto& p : reg.plugins()) {
      if (p.manifest->role != r) continue;
      std::string name = p.manifest->name;
      std::string role = to_string(r);
      std::cout << name << std::string(w - name.size() + 2, ' ') << role
                << std::string(13 - role.size(), ' ') << p.library.string() << "\n"
                << std::string(w + 15, ' ') << p.manifest->description << "\n";
    }
  }
  for (const auto& r : reg.rejected())
    std::cout << "rejected: " << r.library.string() << ": " << r.reason << "\n";
  if (reg.plugins().empty()) {
    std::cout << "no plugins found; search path:";
    for (const auto& d : reg.search_path()) std::cout << " " << d.string();
    std::cout << "\n";
    return 1;
  }
  return 0;
}

int main(int argc, char** argv) {
  try {
    take_plugin_path(argc, argv);
  } catch (const Error& e) {
    std::cerr << "liquefy: error: " << e.what() << "\n";
    return 2;
  }
  if (argc < 2 || std::string(argv[1]) == "--help" || std::string(argv[1]) == "-h") {
    std::cout << kUsage;
    return argc < 2 ? 2 : 0;
  }
  if (std::string(argv[1]) == "--version") {
    std::cout << "liquefy " << version() << " (commit " << commit() << ", plugin ABI " << kAbiVersion
              << ")\n";
    return 0;
  }
  const std::string cmd = argv[1];
  try {
    PluginRegistry registry;
    for (const auto& r : registry.rejected())
      if (cmd != "plugins") spdlog::warn("ignored library {}: {}", r.library.string(), r.reason);
    if (cmd == "plugins") return cmd_plugins(registry);
    if (cmd == "describe") {
      if (argc != 3) throw Error("describe takes one plugin name\n" + std::string(kUsage));
      std::string name = argv[2];
      if (name == "run") {
        describe("[run] (framework)", "Time stepping, run length and outputs", run_options());
        return 0;
      }
      const PluginEntry& e = registry.find(name);
      describe(std::string(e.manifest->name) + " (" + to_string(e.manifest->role) + " plugin, " +
                   e.library.filename().string() + ")",
               e.manifest->description, e.options);
      return 0;
    }
    if (cmd == "verify") {
      if (argc < 3) throw Error("verify takes a law's name\n" + std::string(kUsage));
      const std::string name = argv[2];
      std::map<std::string, std::string> options;
      for (int k = 3; k < argc; ++k) {
        std::string a = argv[k];
        auto eq = a.find('=');
        if (eq == std::string::npos || eq == 0)
          throw Error("verify " + name + ": '" + a + "': expected key=value (an option of " + name + ")");
        options[a.substr(0, eq)] = a.substr(eq + 1);
      }
      const PluginEntry& e = registry.find(name);
      if (e.manifest->role != Role::Contact && e.manifest->role != Role::Permeability)
        throw Error("verify " + name + ": a " + std::string(to_string(e.manifest->role)) +
                    " plugin; verify checks contact and permeability laws");
      std::vector<LawCheck> checks;
      auto obj = registry.make(name, options, "verify.ini");
      if (e.manifest->role == Role::Contact)
        checks = check_contact_law(*plugin_cast<ContactLaw>(std::move(obj), name));
      else if (e.manifest->role == Role::Permeability)
        checks = check_permeability_law(*plugin_cast<PermeabilityLaw>(std::move(obj), name));
      int failures = 0;
      std::cout << name << " (" << e.library.string() << ")\n";
      for (const auto& c : checks) {
        std::cout << "  " << (c.passed ? "pass  " : "FAIL  ") << c.name;
        if (!c.detail.empty()) std::cout << "  (" << c.detail << ")";
        std::cout << "\n";
        failures += !c.passed;
      }
      std::cout << checks.size() - static_cast<std::size_t>(failures) << " of " << checks.size()
                << " checks passed\n";
      return failures ? 1 : 0;
    }
    if (cmd == "matrix") {
      po::options_description opts("options");
      opts.add_options()("file", po::value<std::string>(), "matrix file")(
          "jobs,j", po::value<int>(), "cells at once")("out", po::value<std::string>(), "matrix folder")(
          "threads", po::value<int>(), "threads per cell")("retry-failed", "rerun failed cells")(
          "quiet", "no progress lines")("list", "list the cells and their state")(
          "gather", "collect results and evaluate expectations; run nothing")(
          "submit", po::value<std::string>(), "submit to a scheduler (slurm)")(
          "sbatch", po::value<std::vector<std::string>>()->composing(), "extra sbatch argument")(
          "progress", po::value<double>(), "seconds between progress lines")(
          "cell", po::value<std::string>(), "run one cell STAGE/NAME")(
          "only", po::value<std::vector<std::string>>()->composing(), "only the cells matching this pattern")(
          "stage", po::value<std::string>(), "stage of --cell-index")(
          "cell-index", po::value<long>(), "run one cell by its index in --stage")(
          "under-runner", "internal: started by the local runner")(
          "set", po::value<std::vector<std::string>>()->composing(), "section.key=value for every cell");
      po::positional_options_description pos;
      pos.add("file", 1);
      po::variables_map vm;
      try {
        po::store(po::command_line_parser(argc - 1, argv + 1).options(opts).positional(pos).run(), vm);
      } catch (const po::error& e) {
        throw Error(std::string(e.what()) + "\n" + kUsage);
      }
      if (!vm.count("file")) throw Error("matrix needs a matrix FILE\n" + std::string(kUsage));
      MatrixRunOptions o;
      o.self = "/proc/self/exe";
      {
        std::error_code ec;
        auto self = std::filesystem::read_symlink("/proc/self/exe", ec);
        if (!ec) o.self = self;
      }
      if (vm.count("out")) {
        o.out = vm["out"].as<std::string>();
        if (o.out.empty()) throw Error("--out needs a folder name");
      }
      if (vm.count("jobs")) {
        o.jobs = vm["jobs"].as<int>();
        if (o.jobs < 1 || o.jobs > 1024) throw Error("-j " + std::to_string(o.jobs) + ": expected 1 to 1024 cells at once");
      }
      if (vm.count("threads")) {
        o.threads = vm["threads"].as<int>();
        if (o.threads < 1 || o.threads > 256) throw Error("--threads " + std::to_string(o.threads) + ": expected 1 to 256");
      }
      if (vm.count("progress")) {
        o.progress_interval = vm["progress"].as<double>();
        if (!(o.progress_interval > 0)) throw Error("--progress: expected seconds > 0");
      }
      if (vm.count("set")) o.sets = vm["set"].as<std::vector<std::string>>();
      for (const auto& s : o.sets)
        if (s.find('\'') != std::string::npos) throw Error("--set " + s + ": quotes are not allowed in matrix overrides");
      for (const auto& s : o.sets)
        for (unsigned char c : s)
          if (c < 0x20 || c == 0x7f)
            throw Error("--set " + escape_value(s) + ": control characters (newline, tab, ...) are not allowed in "
                        "matrix overrides (the matrix folder records them on one line)");
      if (vm.count("only")) o.only = vm["only"].as<std::vector<std::string>>();
      if (!o.only.empty() && (vm.count("cell") || vm.count("cell-index") || vm.count("gather")))
        throw Error("matrix: --only selects cells for a run, --submit or --list, not for --cell or --gather");
      o.retry_failed = vm.count("retry-failed") > 0;
      o.quiet = vm.count("quiet") > 0;
      o.under_runner = vm.count("under-runner") > 0;
      int modes = static_cast<int>(vm.count("list") + vm.count("gather") + vm.count("submit") +
                                   (vm.count("cell") || vm.count("cell-index")));
      if (modes > 1) throw Error("matrix: give at most one of --list, --gather, --submit, --cell");
      if (vm.count("list")) o.mode = MatrixRunOptions::Mode::List;
      if (vm.count("gather")) o.mode = MatrixRunOptions::Mode::Gather;
      if (vm.count("submit")) {
        if (vm["submit"].as<std::string>() != "slurm")
          throw Error("--submit " + vm["submit"].as<std::string>() + ": the scheduler supported is slurm");
        o.mode = MatrixRunOptions::Mode::Submit;
        if (vm.count("sbatch")) o.sbatch_args = vm["sbatch"].as<std::vector<std::string>>();
      }
      if (vm.count("cell") && vm.count("cell-index")) throw Error("give --cell or --cell-index, not both");
      if (vm.count("cell")) {
        o.mode = MatrixRunOptions::Mode::Cell;
        o.cell = vm["cell"].as<std::string>();
      }
      if (vm.count("cell-index")) {
        o.mode = MatrixRunOptions::Mode::Cell;
        o.cell_index = vm["cell-index"].as<long>();
        if (vm.count("stage")) o.stage = vm["stage"].as<std::string>();
      }
      return run_matrix(vm["file"].as<std::string>(), o, registry);
    }
    if (cmd == "resume") {
      bool quiet = false;
      std::string dir;
      for (int k = 2; k < argc; ++k) {
        const std::string a = argv[k];
        if (a == "--quiet") quiet = true;
        else if (!a.empty() && a[0] == '-') throw Error("resume: unknown option " + a + "\n" + kUsage);
        else if (dir.empty()) dir = a;
        else throw Error("resume takes one RUN_DIR\n" + std::string(kUsage));
      }
      if (dir.empty()) throw Error("resume needs a RUN_DIR (a run folder holding checkpoint.bin)\n" + std::string(kUsage));
      resume_run(dir, registry, quiet);
      return 0;
    }
    if (cmd == "run" || cmd == "check") {
      po::options_description opts("options");
      opts.add_options()("scenario", po::value<std::string>(), "scenario file")(
          "set", po::value<std::vector<std::string>>()->composing(), "section.key=value")(
          "out", po::value<std::string>(), "run folder")("force", "replace an existing run folder")(
          "quiet", "no progress lines")(
          "calibrate", po::value<double>(), "check: seconds of real stepping for the wall-time estimate (0: none)");
      po::positional_options_description pos;
      pos.add("scenario", 1);
      po::variables_map vm;
      try {
        po::store(po::command_line_parser(argc - 1, argv + 1).options(opts).positional(pos).run(),
                  vm);
      } catch (const po::error& e) {
        throw Error(std::string(e.what()) + "\n" + kUsage);
      }
      if (!vm.count("scenario")) throw Error(cmd + " needs a SCENARIO file\n" + kUsage);
      RunRequest req;
      req.scenario = vm["scenario"].as<std::string>();
      if (vm.count("set")) req.sets = vm["set"].as<std::vector<std::string>>();
      if (vm.count("out")) {
        req.out = vm["out"].as<std::string>();
        if (req.out.empty()) throw Error("--out needs a folder name (an empty one would mean the default, runs/NAME)");
      }
      req.force = vm.count("force") > 0;
      req.quiet = vm.count("quiet") > 0;
      if (cmd == "check") {
        RawScenario raw = load_scenario(req.scenario);
        apply_overrides(raw, req.sets);
        ResolvedScenario resolved = resolve_scenario(raw, registry);
        auto log = std::make_shared<spdlog::logger>(
            "liquefy", std::make_shared<spdlog::sinks::stderr_color_sink_mt>());
        Simulation sim(resolved, registry, log);
        const double budget = vm.count("calibrate") ? vm["calibrate"].as<double>() : 1.0;
        if (!(budget >= 0) || budget > 3600) throw Error("--calibrate: expected 0 to 3600 seconds");
        sim.calibrate(budget);  // (0: the run's set-up, dry, without stepping)
        std::cout << sim.check_report();
        return 0;
      }
      Summary s = run_scenario(req, registry);
      return 0;
    }
    std::cerr << "liquefy: unknown command '" << cmd << "'\n" << kUsage;
    return 2;
  } catch (const Error& e) {
    std::cerr << "liquefy: error: " << e.what() << "\n";
    return 1;
  } catch (const std::filesystem::filesystem_error& e) {  // a name the system refused (too long, a loop)
    std::cerr << "liquefy: error: " << e.what() << "\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "liquefy: internal error: " << e.what() << "\n";
    return 3;
  }
}
