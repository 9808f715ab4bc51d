#pragma once
/// @file material.hpp
/// Isotropic linear-elastic material and Rayleigh damping.

#include <string>

namespace hyplan {

struct Material {
  double young_modulus = 0.8e6;  ///< E [Pa], > 0 (the paper's cylinders: 18e6, 0.8e6, 0.08e6)
  double poisson_ratio = 0.45;   ///< ν, in (-1, 0.5)
  double density = 1100.0;       ///< ρ [kg/m³], ≥ 0 (silicone ≈ 1100)
};

/// Throws InputError naming `where` and the field for E ≤ 0, ν ∉ (-1, 0.5), ρ < 0, NaN.
void validate_material(const Material& m, const std::string& where = "material");

/// Rayleigh damping: D = -(mass M + stiffness K⁺) with K⁺ = -∂f/∂x (so D = ∂f/∂v ≤ 0).
struct RayleighDamping {
  double mass = 0.0;       ///< α [1/s]
  double stiffness = 0.0;  ///< β [s]
};

void validate_damping(const RayleighDamping& d, const std::string& where = "damping");

}  // namespace hyplan
