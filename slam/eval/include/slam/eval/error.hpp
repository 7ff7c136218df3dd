#pragma once
/// @file
/// The one exception type of the evaluator: bad input or an evaluation that cannot be done.

#include <stdexcept>

namespace slam::eval {

/// An evaluation that cannot give a trustworthy number: too few associated poses, no time
/// overlap, invalid options, degenerate geometry, an unwritable output file. what() says which
/// and, where it helps, what to try.
class EvalError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace slam::eval
