#pragma once
// Layer measurements shared by diagnostics, initializers and tests.
//
// Mean 3D monolayer porosity of the layer (docs/model.md sections 1, 5): the layer is the slab from the
// base (the wall grains' centre line, y = 0) to its surface height H, the mean over columns of
// width `column_width` of the highest free-grain top; the grains are spheres in a cell one mean
// diameter d thick:   phi = 1 - V_solid / (L H d),
// V_solid = volume of every grain (free, and the upper halves of the wall grains) inside the slab.
#include "liquefy/world.hpp"

namespace liquefy {

struct LayerMeasure {
  double height = 0;         // H - base [m]
  double porosity = 0;       // [1]
  double mean_diameter = 0;  // of the free grains [m]
  double solid_volume = 0;   // [m^3]
  // The same porosity in the bulk window [base + d, base + H - 2 d]: without the rough surface
  // and the wall's first row (the figure the paper's phi0 = 0.434 compares with; docs).
  double bulk_porosity = 0;
};

LayerMeasure measure_layer(const World& w, double column_width, double base = 0.0);

// Volume of a sphere (centre yc, radius r) between the planes y = a and y = b.
double sphere_slab_volume(double yc, double r, double a, double b);

}  // namespace liquefy
