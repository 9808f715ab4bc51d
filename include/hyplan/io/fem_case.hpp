#pragma once
/// @file fem_case.hpp
/// The canonical FEM case format `hyplan-fem-case-1` (JSON): nodes (#N×3, m), hexes (#H×8,
/// 0-based, VTK_HEXAHEDRON order), material {young_modulus [Pa], poisson_ratio}, nlgeom (bool),
/// dirichlet [{node, dof, value}], loads [{node, dof, value}]. A reference file holding the case
/// under a "case" key (as ../shared/reference/fem) is accepted too.

#include <string>

#include "hyplan/fem/static_solve.hpp"

namespace hyplan {

/// Reads a case file; InputError names the file and the offending field.
StaticProblem read_fem_case(const std::string& path);
/// Parses case text (`source` names it in errors).
StaticProblem parse_fem_case(const std::string& text, const std::string& source);

}  // namespace hyplan
