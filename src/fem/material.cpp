#include "hyplan/fem/material.hpp"

#include <cmath>

#include "hyplan/core/check.hpp"

namespace hyplan {

void validate_material(const Material& m, const std::string& where) {
  HYPLAN_THROW_UNLESS(std::isfinite(m.young_modulus) && m.young_modulus > 0,
                      where << ".young_modulus: expected a finite value > 0 Pa, got "
                            << m.young_modulus);
  HYPLAN_THROW_UNLESS(std::isfinite(m.poisson_ratio) && m.poisson_ratio > -1.0 &&
                          m.poisson_ratio < 0.5,
                      where << ".poisson_ratio: expected a value in (-1, 0.5), got "
                            << m.poisson_ratio);
  HYPLAN_THROW_UNLESS(std::isfinite(m.density) && m.density >= 0,
                      where << ".density: expected a finite value >= 0 kg/m^3, got " << m.density);
}

void validate_damping(const RayleighDamping& d, const std::string& where) {
  HYPLAN_THROW_UNLESS(std::isfinite(d.mass) && d.mass >= 0,
                      where << ".mass: expected a finite value >= 0 1/s, got " << d.mass);
  HYPLAN_THROW_UNLESS(std::isfinite(d.stiffness) && d.stiffness >= 0,
                      where << ".stiffness: expected a finite value >= 0 s, got " << d.stiffness);
}

}  // namespace hyplan
