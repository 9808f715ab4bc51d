#pragma once
/// @file fem_model.hpp
/// A co-rotational hexahedral FEM body: the constant model (mesh, material, shared rest data,
/// mass) and the functions computing forces and tangents at a state. Data/model split after
/// Pinocchio: the model is built once; per-frame results go into a workspace.

#include <vector>

#include "hyplan/core/types.hpp"
#include "hyplan/fem/assembler.hpp"
#include "hyplan/fem/corotational_hex.hpp"
#include "hyplan/fem/hex_mesh.hpp"
#include "hyplan/fem/material.hpp"

namespace hyplan {

struct FemOptions {
  RotationMethod rotation = RotationMethod::polar;
  bool lumped_mass = false;  ///< row-sum lumped instead of consistent mass
  RayleighDamping damping;
};

struct FemModel {
  HexMesh mesh;
  Material material;
  FemOptions options;
  std::vector<HexRestData> rest;  ///< unique rest data (shared between identical elements)
  std::vector<int> rest_index;    ///< per element: index into rest
  std::vector<Matrix83d> X;       ///< per element: rest node positions
  double total_mass = 0.0;        ///< [kg]

  int num_nodes() const { return mesh.num_nodes(); }
  int num_dofs() const { return 3 * mesh.num_nodes(); }
  const HexRestData& element_rest(int e) const { return rest[rest_index[e]]; }
};

/// Builds the model; validates mesh, material and damping (InputError naming `what`).
FemModel build_fem_model(const HexMesh& mesh, const Material& material,
                         const FemOptions& options = {}, const std::string& what = "fem");

/// Positions of element e's nodes taken from x (#N×3).
Matrix83d gather(const FemModel& m, int e, const MatX3& x);

/// Per-frame results of the force computation.
struct FemForces {
  VecX f;                     ///< 3N internal elastic forces [N]
  std::vector<Mat3> R;        ///< per-element rotations
};

/// Internal elastic forces at positions x (#N×3); fills out.R with the element rotations.
void compute_elastic_forces(const FemModel& m, const MatX3& x, FemForces& out);
/// Elastic energy Σ ½ uᵀ K_e u of the co-rotational model [J].
double elastic_energy(const FemModel& m, const MatX3& x);

/// A += sK · K⁺(R) + sM · M over all elements (K⁺ = Σ R K_e Rᵀ), through the assembler.
void assemble_stiffness_mass(const FemModel& m, const std::vector<Mat3>& R,
                             const HexAssembler& assembler, double sK, double sM, SpMat& A);
/// The linear (rest, R = I) stiffness on the assembler's rows.
SpMat rest_stiffness(const FemModel& m, const HexAssembler& assembler);
/// The mass matrix on the assembler's rows (consistent or lumped per options).
SpMat mass_matrix(const FemModel& m, const HexAssembler& assembler);
/// Nodal forces of a uniform body acceleration g (gravity) [N], 3N (consistent: M·g).
VecX gravity_forces(const FemModel& m, const Vec3& g);
/// Kinetic energy ½ vᵀ M v with the model's mass (3N velocity vector) [J].
double kinetic_energy(const FemModel& m, const VecX& v);

}  // namespace hyplan
