#pragma once
/// @file
/// Closed-form alignment of corresponding point sets (Horn 1987 / Umeyama 1991): find the
/// transform that maps `model` onto `data` with least squared error. With scale fixed to 1 this is
/// exactly the alignment of the TUM benchmark's evaluate_ate.py.

#include <Eigen/Core>

#include "slam/geometry/se3.hpp"

namespace slam::geometry {

enum class AlignmentKind {
  kSE3,   ///< rotation + translation (Horn; TUM's evaluate_ate.py)
  kSim3,  ///< rotation + translation + scale (Umeyama)
};

/// Finds S minimizing sum_i |data_i - S * model_i|^2.
/// Both matrices are 3 x N with N >= 3 columns in correspondence; the points must not all coincide.
/// Throws std::invalid_argument otherwise.
Sim3 align_points(const Eigen::Matrix3Xd& model, const Eigen::Matrix3Xd& data, AlignmentKind kind);

}  // namespace slam::geometry
