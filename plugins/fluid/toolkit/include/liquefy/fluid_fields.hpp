#pragma once
// What the fluid toolkit's grid models (dpp, drained, and a user's model built on GridFluid)
// offer diagnostics beyond the scheduler's FluidModel: their fields on a FluidGrid and the
// parameters the theory's predictions need. The core knows none of this; a diagnostic asks
// fields_of(context.fluid) and gets null when the scenario's fluid has no grid (hpp, none).
#include <vector>

#include "liquefy/fluid_grid.hpp"
#include "liquefy/roles.hpp"

namespace liquefy {

class FluidFields {
 public:
  virtual ~FluidFields();
  virtual const FluidGrid* grid() const = 0;
  virtual const std::vector<double>& pressure() const = 0;            // P' at cell centres [Pa]
  virtual const std::vector<double>& permeability_field() const = 0;  // kappa at centres [m^2]
  virtual double viscosity() const = 0;                               // eta [Pa s]
  virtual double compressibility() const = 0;                         // fluid beta [1/Pa]
  virtual double kappa0() const = 0;  // reference permeability [m^2]
  // The permeability law at a porosity and mean squared radius [m^2].
  virtual double permeability_at(double phi, double r2) const = 0;
};

// The fields of a fluid model, or null when it has no grid (or there is no fluid).
const FluidFields* fields_of(const FluidModel* fluid);

}  // namespace liquefy
