#pragma once
/// @file lcp_io.hpp
/// Reader of the LCP cases of shared/reference/lcp (Siconos-derived JSON: {"M": [[...], ...],
/// "q": [...]}, M dense n×n, q of length n), the input of `hyplan verify lcp`.

#include <string>

#include "hyplan/core/types.hpp"

namespace hyplan::constraint {

struct LcpCase {
  MatX M;
  VecX q;
};

/// Parses the JSON text of an LCP case; `name` (the file) prefixes every error. Throws InputError
/// naming the field on anything else than a square, finite M and a finite q of the same size. The
/// n×n matrix is allocated only after every row has been checked to hold n numbers, so its size is
/// bounded by the input's.
LcpCase parse_lcp_case(const std::string& text, const std::string& name);

/// Reads NAME.json (parse_lcp_case on its content).
LcpCase read_lcp_case(const std::string& path);

}  // namespace hyplan::constraint
