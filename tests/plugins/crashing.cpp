// A diagnostic that brings its run down at a given time, in a chosen way: the matrix runner
// must record the cell with the reason and go on with the others.
#include <csignal>
#include <cstdlib>
#include <stdexcept>

#include "liquefy/output.hpp"
#include "liquefy/plugin.hpp"

namespace {

class Crashing final : public liquefy::Diagnostic {
 public:
  explicit Crashing(const liquefy::Params& p) : at_(p.real("at")), how_(p.string("how")) {}
  void start(const liquefy::DiagnosticContext&, liquefy::TimeSeries& out) override { out.columns({"x"}); }
  void execute(const liquefy::DiagnosticContext& c, liquefy::TimeSeries&) override {
    if (how_ == "none" || c.world.time < at_) return;
    if (how_ == "segv") std::raise(SIGSEGV);
    if (how_ == "abort") std::abort();
    throw std::runtime_error("deliberate failure at t = " + std::to_string(c.world.time));
  }
  void end(const liquefy::DiagnosticContext&, liquefy::Summary&) override {}

 private:
  double at_;
  std::string how_;
};

void declare(liquefy::OptionSet& o) {
  o.real("at", 0.0, "s", "Simulated time of the failure")
      .string("how", "none", "none, throw, segv or abort", {"none", "throw", "segv", "abort"});
}
std::unique_ptr<liquefy::Plugin> create(const liquefy::Params& p, const liquefy::PluginContext&) {
  return std::make_unique<Crashing>(p);
}

}  // namespace

LIQUEFY_PLUGIN("test-crashing", ::liquefy::Role::Diagnostic,
               "test diagnostic that throws, segfaults or aborts at a given time", declare, create)
