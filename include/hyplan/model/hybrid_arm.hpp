#pragma once
/// @file hybrid_arm.hpp
/// The soft-rigid hybrid arm of the paper's Fig. 1 as one mechanical system in mapped coordinate
/// spaces (paper §II, eq. 1–9; DESIGN.md §2):
///
///   q = [q_r ∈ R^k (joint coordinates), q_m ∈ SE(3) (probe frame P), q_n ∈ R^{3n} (free nodes)]
///   u = [q̇_r (k); ξ_m = [v_P; ω] (6, world twist of P's origin); v_n (3n)]   (velocity vector)
///
/// The FEM of the soft cylinder lives in node space x (all N nodes): x = M(q) gathers the first
/// layer (rigidly attached to the end-effector E through the chain), the last layer (rigidly
/// attached to the probe frame P) and the free nodes (identity). Forces, stiffness, damping and
/// mass are computed in x and projected with the mapping Jacobian J = ∂x/∂q (eq. 4–6):
///   τ = Jᵀ f,  K_q = Jᵀ K⁺ J,  M_q = Jᵀ M J + M_robot + M_probe.
/// Backward Euler with one linearization per frame (eq. 7), K⁺ = −∂f/∂x:
///   A_q = (1 + hα) M_q + (hβ + h²) K_q,
///   b_q = h (τ + τ_ext) − hα M_q u − (hβ + h²) K_q u,
/// with τ_ext the gravity on the links, the cylinder and the probe, and the probe's exact
/// rigid-body velocity-product (gyroscopic) terms.
///
/// Dropped terms, on purpose (DESIGN.md §2): the ∂R/∂x part of the co-rotational tangent and the
/// geometric stiffness ∂Jᵀ/∂q·f of the chain and rigid mappings (both non-symmetric or
/// indefinite: CHOLMOD's LLᵀ needs an SPD A_q), and the robot's Coriolis/centrifugal terms (the
/// planner moves the arm quasi-statically). The probe's gyroscopic terms are kept.
///
/// Frames: W world (z up), B robot base (X_WB), T chain tip link, E end-effector (X_TE: the
/// cylinder's frame, its z axis = cylinder axis, first layer at E's origin), P probe frame (centre
/// of the cylinder's last layer, z along the probe).

#include <string>
#include <vector>

#include "hyplan/core/status.hpp"
#include "hyplan/core/types.hpp"
#include "hyplan/fem/assembler.hpp"
#include "hyplan/fem/fem_model.hpp"
#include "hyplan/fem/hex_mesh.hpp"
#include "hyplan/fem/corotational_elements.hpp"
#include "hyplan/kinematics/serial_chain.hpp"
#include "hyplan/linalg/cholmod_solver.hpp"
#include "hyplan/mapping/chain_mapping.hpp"
#include "hyplan/mapping/rigid_mapping.hpp"

namespace hyplan {

/// The rigid probe: a solid cylinder continuing the soft cylinder's axis (DESIGN.md §2c).
struct ProbeParams {
  double mass = 0.15;    ///< [kg]
  double length = 0.2;   ///< [m], along P's z from P's origin
  double radius = 0.01;  ///< [m]
  /// Tip frame in P (step-1 effector): at (0, 0, length), axes parallel to P.
  SE3 X_PT = SE3(Eigen::Translation3d(0, 0, 0.2));
  Vec3 needle_origin_P = Vec3(0, 0, 0.2);  ///< [m]
  Vec3 needle_dir_P = Vec3(0, 0, 1);       ///< unit
  double needle_max_depth = 0.08;          ///< [m]
};

struct HybridArmParams {
  kinematics::SerialChain chain;
  SE3 X_WB = SE3::Identity();  ///< robot base in world
  SE3 X_TE = SE3::Identity();  ///< cylinder frame E in the chain's tip link frame
  VecX q0;                     ///< initial joint coordinates (k) [rad, m]
  CylinderSpec cylinder;
  Material material{0.8e6, 0.45, 1100.0};
  FemOptions fem;              ///< rotation method, mass lumping, Rayleigh damping (α, β)
  ProbeParams probe;
  Vec3 gravity = Vec3(0, 0, -9.81);
};

/// Positions/velocities of the hybrid arm (the mutable state).
struct ArmState {
  VecX q_r, qd_r;                ///< k joint coordinates and rates
  Vec3 p_WP = Vec3::Zero();      ///< probe frame origin in W [m]
  Quat q_WP = Quat::Identity();  ///< probe orientation (unit)
  Vec6 xi_P = Vec6::Zero();      ///< probe twist [v_P; ω] in W
  VecX x_n, v_n;                 ///< 3n free node positions [m] and velocities [m/s]

  /// The velocity vector u = [q̇_r; ξ_P; v_n].
  VecX velocity() const;
  void velocity(Ref<VecX> u) const;  ///< the same into u (sized k + 6 + 3n), no allocation
  void set_velocity(ConstRef<VecX> u);
  SE3 X_WP() const;
};

class HybridArm;

/// Preallocated per-frame data: kinematics, node positions, mapping Jacobian, projected system,
/// factorization (symbolic analysis done once).
struct ArmWorkspace {
  kinematics::ChainData chain;
  MatX J_chain;      ///< 6×k chain Jacobian at E
  VecX xf, xl;       ///< positions of the first and last layers' nodes (3|F|, 3|L|)
  SE3 X_WE = SE3::Identity();
  MatX3 x;           ///< N×3 all cylinder node positions
  SpMat J;           ///< 3N × ndof mapping Jacobian (fixed pattern, values refilled)
  MatX J_B;          ///< 3(|F|+|L|) × (k+6) dense rows of J for the first and last layers
  FemForces forces;  ///< cylinder elastic forces, element rotations
  VecX d;            ///< node displacements x − X (scratch)
  SpMat K_x, M_x;    ///< node-space K⁺ and M (fixed pattern)
  std::vector<double> blocks;  ///< node-block accumulator of the rotated stiffness (scratch)
  SpMat A;           ///< A_q (ndof × ndof)
  VecX b;            ///< b_q
  SpMat K_q;         ///< Jᵀ K⁺ J (fixed pattern, the same as A and M_q)
  SpMat M_q;         ///< total projected mass
  MatX J_Bt, T_Bt, Q_BB;  ///< J_Bᵀ, (X_BB J_B)ᵀ and J_Bᵀ X_BB J_B of a node-space matrix (scratch)
  VecX u, tau, y_x, z_x;  ///< velocity, generalized force, node-space scratch
  MatX J6, Jv, Jw, IJw;  ///< link point Jacobian scratch (6×k, 3×k, 3×k, 3×k)
  MatX M_robot;      ///< k×k joint-space mass of the links
  VecX tau_robot_g;  ///< k gravity torques of the links
  Mat6 M_probe;      ///< probe spatial inertia about P's origin (world axes)
  Vec6 tau_probe;    ///< gravity wrench minus gyroscopic bias at P's origin
  CholmodSolver chol;
  /// Weight of the inertia and damping terms of every coordinate but the joints' own block
  /// (M_q's joint-joint entries keep theirs): 1 for dynamics; 0 for static frames, where the
  /// cylinder's free nodes and the probe reach their equilibrium for the frame's joints and
  /// forces in one (Newton) step, while the joints keep a mass that regularizes their steps.
  double inertia = 1.0;
  /// z_b = L⁻¹ P b, computed by assemble() with the factorization, valid while z_b_factor ==
  /// chol.factor_id() (forward_ready()).
  VecX z_b;
  long z_b_factor = 0;
  bool forward_ready() const { return chol.holds_factor(z_b_factor); }
  bool analyzed = false;
  double h = 0;      ///< time step the system was assembled with
  double t_factor_ms = 0;  ///< wall time of the last numeric factorization
};

class HybridArm {
 public:
  /// Builds and validates (InputError naming the field) the arm.
  explicit HybridArm(HybridArmParams params);

  const HybridArmParams& params() const { return params_; }
  const FemModel& cylinder() const { return fem_; }
  const mapping::ChainMapping& chain_mapping() const { return chain_map_; }
  int num_joints() const { return k_; }
  int num_free_nodes() const { return static_cast<int>(free_nodes_.size()); }
  /// ndof = k + 6 + 3n
  int num_dofs() const { return k_ + 6 + 3 * num_free_nodes(); }
  /// Column offsets of the blocks in u.
  int probe_offset() const { return k_; }
  int free_offset() const { return k_ + 6; }
  const std::vector<int>& first_layer() const { return first_; }
  const std::vector<int>& last_layer() const { return last_; }
  const std::vector<int>& free_nodes() const { return free_nodes_; }
  /// Spatial inertia of the probe about P's origin in P's axes (6×6, [v; ω] order).
  const Mat6& probe_inertia_P() const { return probe_inertia_P_; }

  /// The rest state at q0: cylinder undeformed, zero velocities.
  ArmState initial_state() const;
  ArmWorkspace make_workspace() const;

  /// Forward kinematics, node positions x and the mapping Jacobian J at s.
  void update_kinematics(const ArmState& s, ArmWorkspace& ws) const;
  /// update_kinematics, then A_q and b_q of eq. 7 for time step h, and the numeric
  /// factorization of A_q. Returns not_spd / not_finite with the cause on failure.
  StatusReport assemble(const ArmState& s, double h, ArmWorkspace& ws) const;

  /// Positions update after the velocities: q_r += h q̇_r, P ← exp(h ξ) P, x_n += h v_n (eq. 9).
  void integrate_positions(ArmState& s, double h) const;

  /// Energies at s [J]: kinetic ½uᵀM_q u (needs an assembled ws at s), elastic (cylinder),
  /// gravitational potential (links, cylinder, probe; zero at z = 0).
  double kinetic_energy(const ArmState& s, const ArmWorkspace& ws) const;
  double elastic_energy(const ArmWorkspace& ws) const;
  double potential_energy(const ArmState& s, const ArmWorkspace& ws) const;

  /// Pose of the probe tip frame in W, and its 6×ndof Jacobian ([v; ω] of the tip origin, W).
  SE3 X_W_tip(const ArmState& s) const;
  /// 3×ndof Jacobian of a point attached to the probe (p_W its current world position).
  MatX probe_point_jacobian(const ArmState& s, const Vec3& p_W) const;

 private:
  HybridArmParams params_;
  int k_ = 0;
  FemModel fem_;
  mapping::ChainMapping chain_map_;
  mapping::ChainRigidMapping first_map_;
  mapping::RigidMapping last_map_;
  std::vector<int> first_, last_, free_nodes_;
  std::vector<int> node_kind_;   // per node: 0 first, 1 last, 2 free
  std::vector<int> node_slot_;   // per node: index within its group
  HexAssembler assembler_;       // node-space assembler (all dofs)
  CorotationalElements elements_;  // the cylinder's rotations, forces and rotated stiffness on assembler_'s pattern
  VecX x_rest_;                   // rest node positions (node-major)
  SpMat M_x_;                    // constant node-space mass
  VecX f_gravity_x_;             // node-space gravity forces on the cylinder
  Mat6 probe_inertia_P_;
  Vec3 probe_com_P_;
  struct LinkMass {
    int body;
    double mass;
    Vec3 com_L;     // in the body frame L_j
    Mat3 inertia_L;  // about the COM, in L_j
  };
  std::vector<LinkMass> link_masses_;

  /// Projection Q = Jᵀ X J of a node-space matrix X (pattern of assembler_) into the fixed
  /// pattern of A_q without sparse products (eq. 6 by blocks): J's rows are dense over the k
  /// joint columns for the first layer F, dense over the 6 probe columns for the last layer L, and
  /// the identity for free nodes, so
  ///   Q_nn = X_nn,  Q_{r|p, n} = J_Bᵀ X_Bn,  Q_{rp, rp} = J_Bᵀ X_BB J_B   (B = F ∪ L dofs),
  /// all written through value-slot maps computed once.
  /// nn_base (optional): Q's values with Q_nn = X_nn already in and zeros elsewhere (mq_nn_ for
  /// the constant M_x), copied instead of clearing Q and adding X_nn — the same values.
  void project(const SpMat& X, ArmWorkspace& ws, SpMat& Q, const std::vector<double>* nn_base = nullptr) const;
  void build_projection();
  std::vector<double> mq_nn_;    // the free-node part of M_q = Jᵀ M_x J on A_q's pattern (constant)
  std::vector<int> b_index_;     // per node-space dof: row in J_B (−1 for free dofs)
  std::vector<int> dof_column_;  // per node-space dof: column in u (free) or the first column of its block
  SpMat q_pattern_;              // pattern of A_q, K_q and M_q (both triangles, ndof × ndof)
  SpMat j_pattern_;              // pattern of J
  std::vector<int> j_slots_;     // J_B(b, c) → value index in J, (k+6) per row of J_B (−1: none)
  std::vector<int> slot_src_;                  // per slot of A_q's pattern: its free-free entry of X, or −1
  std::vector<int> nn_src_, nn_dst_;          // free-free entries of X → slot
  std::vector<int> bn_src_, bn_row_, bn_dst_;  // (B row, free column): first slot of the column run
  std::vector<int> bb_src_, bb_i_, bb_j_;     // (B, B) entries of X: value, B row, B column
  std::vector<int> tl_slots_;                 // (k+6)² column-major slots of the rigid block
  std::vector<int> mirror_src_, mirror_dst_;  // Q(n, rp) = Q(rp, n)
};

}  // namespace hyplan
