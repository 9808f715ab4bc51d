#pragma once
/// @file types.hpp
/// Eigen typedefs used across hyplan. Units are SI everywhere (m, kg, s, N, Pa, rad).

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <Eigen/SparseCore>

namespace hyplan {

using Vec3 = Eigen::Vector3d;
using Vec6 = Eigen::Matrix<double, 6, 1>;
using VecX = Eigen::VectorXd;
using Mat3 = Eigen::Matrix3d;
using Mat6 = Eigen::Matrix<double, 6, 6>;
using MatX = Eigen::MatrixXd;
using Quat = Eigen::Quaterniond;
/// A rigid transform X_AB: p_A = X_AB * p_B.
using SE3 = Eigen::Isometry3d;
/// #N×3 node positions, one node per row.
using MatX3 = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
/// #H×8 hexahedron connectivity (VTK_HEXAHEDRON order), one element per row.
using MatX8i = Eigen::Matrix<int, Eigen::Dynamic, 8, Eigen::RowMajor>;
using VecXi = Eigen::VectorXi;
/// Column-major sparse matrix with int indices (CHOLMOD's int interface).
using SpMat = Eigen::SparseMatrix<double, Eigen::ColMajor, int>;
using Triplet = Eigen::Triplet<double, int>;

/// A node-major 3N vector (x0 y0 z0 x1 ...) as #N×3 rows, and back (MatX3 is row-major, so both are
/// plain copies of the same memory layout).
inline MatX3 as_rows3(const VecX& v) {
  return Eigen::Map<const MatX3>(v.data(), v.size() / 3, 3);
}
inline VecX flatten_rows3(const MatX3& x) { return Eigen::Map<const VecX>(x.data(), x.size()); }

template <typename T>
using Ref = Eigen::Ref<T>;
template <typename T>
using ConstRef = const Eigen::Ref<const T>&;

}  // namespace hyplan
