#pragma once
/// @file
/// Summary statistics of a list of errors, with numpy's definitions (as the TUM scripts print).

#include <cstddef>
#include <span>

namespace slam::eval {

/// Statistics of a set of non-negative errors, in the unit of the errors.
struct ErrorStats {
  std::size_t count = 0;
  double rmse = 0.0;  ///< sqrt(mean(e^2))
  double mean = 0.0;
  double median = 0.0;  ///< numpy.median: the mean of the two middle values for an even count
  double stddev = 0.0;  ///< population standard deviation (numpy.std, ddof = 0)
  double min = 0.0;
  double max = 0.0;
};

/// Statistics of `values`. Throws EvalError when `values` is empty.
ErrorStats error_stats(std::span<const double> values);

}  // namespace slam::eval
