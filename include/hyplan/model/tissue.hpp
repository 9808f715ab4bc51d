#pragma once
/// @file tissue.hpp
/// The patient model of the paper's §III-A: a coarse cuboid co-rotational hexahedral grid whose
/// node positions p are the tissue coordinates; organ volumes (prostate, bones) are hexahedral
/// FEM bodies embedded in the grid with a constant barycentric map x = B p, so their mass,
/// damping and stiffness are projected as Bᵀ(M − hD − h²K)B (eq. 10); organ surfaces (rectum wall,
/// bladder, ...) and targets are mapped points. Grid nodes on chosen faces are held by stiff
/// springs to their rest positions. Gravity is not applied (the imaged rest shape is already in
/// equilibrium, DESIGN.md §2c).
///
/// Backward Euler with one linearization per frame, K⁺ = −∂f/∂p:
///   A_p = (1 + hα) M_p + (hβ + h²) K_p,   b_p = h f(p) − hα M_p v − (hβ + h²) K_p v,
/// with f the grid and organ elastic forces plus the spring forces. Everything is in the world
/// frame W: the patient frame P is shifted by the bed height along z before building.

#include <cstdint>
#include <string>
#include <vector>

#include "hyplan/core/status.hpp"
#include "hyplan/core/types.hpp"
#include "hyplan/fem/assembler.hpp"
#include "hyplan/fem/fem_model.hpp"
#include "hyplan/fem/corotational_elements.hpp"
#include "hyplan/linalg/cholmod_solver.hpp"
#include "hyplan/mapping/barycentric_mapping.hpp"

namespace hyplan {

/// A volumetric organ embedded in the grid (the prostate at 1 kPa, bones at 1 GPa).
struct EmbeddedVolume {
  std::string name;
  HexMesh mesh;       ///< in the patient frame P [m]
  Material material;  ///< added to the grid's stiffness through the mapping
};

struct TissueParams {
  mapping::RegularGrid grid;  ///< in P (origin, spacing, node counts; default 7×7×4 from the scene)
  Material material{5e3, 0.0, 1000.0};
  FemOptions fem;             ///< rotation, lumping, Rayleigh damping
  std::vector<std::string> fixed_faces{"y_min", "y_max", "z_min", "z_max"};
  double spring_stiffness = 1e5;  ///< [N/m] per held node
  std::vector<EmbeddedVolume> volumes;
  double bed_height = 0.0;        ///< z offset of P in W [m]
  /// [rad], in [0, π). assemble() keeps the factored A_p while no element has turned by more than
  /// this since A_p was factored (and h is the same): modified Newton, see assemble(). 0: only
  /// while the tangent is unchanged bit for bit (every element rotation equal), i.e. exact.
  double tangent_refresh_angle = 0.0;
};

struct TissueState {
  VecX p;  ///< 3G grid node positions in W [m]
  VecX v;  ///< 3G velocities [m/s]
};

struct TissueWorkspace {
  SpMat K_p;                    ///< total projected stiffness incl. springs (fixed pattern)
  SpMat A;
  VecX f;                       ///< total internal force (3G)
  VecX b;
  VecX d;                       ///< p − p_rest (scratch)
  VecX Kd;                      ///< K_p d (scratch of assemble)
  VecX damping;                 ///< K_p (h d + c₂ v) + M_p (hα v) (scratch of assemble)
  std::vector<double> blocks;   ///< node-block accumulator of the rotated stiffness (scratch)
  CholmodSolver chol;
  /// Weight of the inertia and damping terms in A_p and b_p: 1 for dynamics (backward Euler);
  /// 0 for static frames, A_p = h² K_p and b_p = h f(p), so that with v = 0 one frame is a Newton
  /// step to the static equilibrium (h Δv = K_p⁻¹ (f + f_ext)).
  double inertia = 1.0;
  double inertia_factored = 1.0;
  double h = 0;
  double t_factor_ms = 0;       ///< wall time of the last numeric factorization
  // The factored A_p (assemble): the rotations and h it was made with, the Tissue's id and chol's
  // factor_id() right after (another factorization of chol, e.g. by solve_static, replaces it).
  std::vector<Mat3> R;           ///< element rotations of the last force evaluation (scratch)
  std::vector<Mat3> R_factored;  ///< element rotations of the factored A_p
  double h_factored = 0;
  std::uint64_t factored_for = 0;  ///< Tissue::id() of the factored A_p (0: none)
  long factor_id = -1;           ///< chol.factor_id() after A_p was factored
  /// z_b = L⁻¹ P b, computed by assemble() with the factorization (CholmodSolver::compute with a
  /// right-hand side), valid while z_b_factor == chol.factor_id() (forward_ready()): a call that
  /// keeps the factor but makes a new b marks it stale.
  VecX z_b;
  long z_b_factor = 0;
  bool forward_ready() const { return chol.holds_factor(z_b_factor); }
  long factorizations = 0;       ///< numeric factorizations of A_p by assemble()
  /// The last assemble()'s criterion: the largest element rotation between its state and the
  /// factor it found [rad] (0 when it had none to compare with: first call, another h, the
  /// solver factorized something else; a call that returned at once leaves it as it was — the
  /// same state and factor).
  double turn = 0;
  // The state of the last complete assemble() (its f, K_p, b and factor are still in place while
  // assembled_for is set; any other force evaluation clears it).
  VecX p_assembled, v_assembled;
  std::uint64_t assembled_for = 0;  ///< Tissue::id() (0: none)
  long assemblies_skipped = 0;   ///< assemble() calls that found that state again: nothing to do
};

class Tissue {
 public:
  explicit Tissue(TissueParams params);

  const TissueParams& params() const { return params_; }
  /// Unique in the process for every constructed Tissue (copies share it: they are the same
  /// model); a workspace's kept factor and state are tied to it.
  std::uint64_t id() const { return id_; }
  /// The grid in W (origin shifted by the bed height).
  const mapping::RegularGrid& grid_W() const { return grid_W_; }
  const FemModel& grid_fem() const { return grid_fem_; }
  int num_nodes() const { return grid_W_.num_nodes(); }
  int num_dofs() const { return 3 * num_nodes(); }
  const std::vector<int>& held_nodes() const { return held_; }

  TissueState rest_state() const;
  TissueWorkspace make_workspace() const;

  /// Embeds points given in P (#P×3) in the grid: throws InputError naming `what` and the point
  /// for points outside it.
  mapping::BarycentricMapping embed(ConstRef<MatX3> points_P, const std::string& what) const;
  /// Rest positions in W of points given in P (shifted by the bed height).
  MatX3 to_world(ConstRef<MatX3> points_P) const;

  /// Internal forces f(p) (3G) and the projected stiffness K_p (grid + volumes + springs).
  void compute_forces_stiffness(const TissueState& s, TissueWorkspace& ws) const;
  /// b_p (and f, K_p) for time step h, and ws.chol holding a factorization of A_p. A_p is
  /// factorized again unless ws.chol still holds the one assemble() made with this h and no
  /// element has turned since by more than params().tangent_refresh_angle (with 0: unless every
  /// element rotation is what it was, so A_p is the same bit for bit — an untouched tissue, e.g.
  /// before the probe meets the wall, costs no factorization). A kept factor is of the tangent at
  /// its frame (modified Newton): the forces and b_p are always the current ones, so rest states
  /// and equilibria are those of the exact tangent; only the steps towards them differ. ws.A
  /// holds the factored matrix; ws.turn the largest element rotation the criterion found [rad];
  /// ws.t_factor_ms is 0 when the factor was kept. A call with the state (p, v bit for bit) and h
  /// of the last one on this workspace, nothing else having touched it, does nothing: all of it
  /// is already there.
  StatusReport assemble(const TissueState& s, double h, TissueWorkspace& ws) const;
  /// Static equilibrium under external grid-node forces f_ext (3G), Newton with K_p.
  StatusReport solve_static(TissueState& s, const VecX& f_ext, TissueWorkspace& ws,
                            int max_iterations = 50, double tol = 1e-10) const;
  /// Elastic energy of the grid and the embedded volumes plus the springs [J].
  double elastic_energy(const TissueState& s) const;

  const SpMat& mass() const { return M_p_; }

 private:
  /// d = p − p_rest, the accumulated K_p (rotated blocks and springs, in ws.blocks; not yet
  /// written into ws.K_p) and f = the rotation part of the forces (compute_forces_stiffness then
  /// writes K_p and subtracts K_p d; assemble does both in its pass).
  void rotation_part(const TissueState& s, TissueWorkspace& ws) const;
  /// ws.chol holds the factor of A_p that assemble() made with this h for this tissue.
  bool holds_factor(const TissueWorkspace& ws, double h) const;
  /// assemble() completed for s: a call with the same state can return at once.
  void remember_state(const TissueState& s, TissueWorkspace& ws) const;

  TissueParams params_;
  std::uint64_t id_ = 0;
  mapping::RegularGrid grid_W_;
  FemModel grid_fem_;
  HexAssembler grid_assembler_;
  std::vector<FemModel> vol_fem_;
  std::vector<mapping::BarycentricMapping> vol_map_;
  std::vector<HexAssembler> vol_assembler_;
  std::vector<int> held_;
  VecX p_rest_;
  SpMat M_p_;          ///< projected mass (constant), on the pattern of K_p
  SpMat K_springs_;    ///< diagonal spring stiffness (constant)
  SpMat pattern_;      ///< pattern of K_p and A_p: grid elements ∪ embedded elements ∪ springs
  std::vector<int> spring_slots_;  // per held dof
  /// The grid elements (first, in grid order) and the embedded organ elements (then, volume by
  /// volume): rotations, R K Rᵀ into the lower triangle of pattern_ and the rotation part of the
  /// forces. An embedded element is projected once on the grid nodes it touches: with
  /// B_e = W_e ⊗ I₃ (8 element nodes × g grid nodes), B_eᵀ R K_e Rᵀ B_e = R_g (B_eᵀ K_e B_e) R_gᵀ
  /// for the block-diagonal rotation, so the projected rest stiffness is precomputed and only
  /// rotated per frame (no sparse product in the frame loop).
  CorotationalElements elements_;
};

}  // namespace hyplan
