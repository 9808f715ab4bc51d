#pragma once
/// @file calculix.hpp
/// CalculiX (ccx) interchange: write a static C3D8 deck for a StaticProblem and read the nodal
/// displacements that `*NODE PRINT` wrote to the .dat file. Used to check hyplan's element
/// against CalculiX on meshes the tests generate.

#include <string>

#include "hyplan/fem/static_solve.hpp"

namespace hyplan {

/// Writes `path` (.inp): nodes, C3D8 elements, material, *BOUNDARY, *CLOAD, a *STATIC step
/// (with NLGEOM and `increments` fixed increments if p.nlgeom) and *NODE PRINT U for all nodes.
void write_calculix_deck(const std::string& path, const StaticProblem& p, int increments = 20);

/// Reads the last "displacements (vx,vy,vz) for set NALL" block of a ccx .dat file (#N×3).
MatX3 read_calculix_displacements(const std::string& dat_path, int num_nodes);

}  // namespace hyplan
