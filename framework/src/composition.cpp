// Composition: the plugin instances a resolved scenario asks for, each with its own logger.
#include "liquefy/error.hpp"
#include "simulation_impl.hpp"

namespace liquefy {

Simulation::Impl::Impl(const ResolvedScenario& s, const PluginRegistry& r,
                       std::shared_ptr<spdlog::logger> l)
    : scenario(s), registry(r), log(std::move(l)), run(s.find("run")->params) {
  sinks = std::make_shared<spdlog::sinks::dist_sink_mt>();
  for (auto& sink : log->sinks()) sinks->add_sink(sink);
}

void compose(Simulation::Impl& I) {
  const ResolvedScenario& s = I.scenario;
  I.law = I.make<ContactLaw>(*s.find("contact"));
  I.solid = I.make<SolidModel>(*s.find("solid"));
  I.init = I.make<Initializer>(*s.find("initializer"));
  if (auto* pm = s.find("permeability")) I.permeability = I.make<PermeabilityLaw>(*pm);
  if (auto* f = s.find("fluid")) {
    I.fluid = I.make<FluidModel>(*f);
    I.fluid_every = f->params.integer("every");
    if (I.fluid->needs_permeability() && !I.permeability) {
      std::string valid;
      for (const auto& n : I.registry.names(Role::Permeability)) valid += " " + n;
      throw Error(s.file.string() + ": fluid plugin '" + f->plugin->manifest->name +
                  "' needs a [permeability] section (plugin =" + valid + ")");
    }
  }
  if (auto* d = s.find("driver")) I.driver = I.make<Driver>(*d);
  for (const auto* d : s.with_prefix("diagnostic")) {
    DiagnosticSchedule::Entry e;
    e.name = d->name.substr(std::string("diagnostic.").size());
    e.obj = I.make<Diagnostic>(*d);
    e.interval = d->params.real("interval");
    e.every = d->params.integer("every");
    e.params = &d->params;
    I.diags.entries.push_back(std::move(e));
  }
}

}  // namespace liquefy
