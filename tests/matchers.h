#pragma once
// Shared gMock matchers with named, unit-carrying tolerances.

#include <cmath>
#include <sstream>

#include <Eigen/Core>
#include <gmock/gmock.h>

namespace handfit {

// Element-wise |actual - expected| <= abs_tol; prints the largest deviation on failure.
MATCHER_P2(EigenNear, expected, abs_tol, "") {
  if (arg.rows() != expected.rows() || arg.cols() != expected.cols()) {
    *result_listener << "size " << arg.rows() << "x" << arg.cols() << " != " << expected.rows() << "x"
                     << expected.cols();
    return false;
  }
  const double deviation = (arg - expected).cwiseAbs().maxCoeff();
  if (!(deviation <= abs_tol)) {
    std::ostringstream s;
    s << "max deviation " << deviation << " > tolerance " << abs_tol << "\nactual:\n"
      << arg << "\nexpected:\n"
      << expected;
    *result_listener << s.str();
    return false;
  }
  return true;
}

}  // namespace handfit
