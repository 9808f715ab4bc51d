#include "hyplan/core/check.hpp"

#include <cstdio>
#include <cstdlib>

namespace hyplan::detail {

void demand_failed(const char* cond, const char* file, int line) {
  std::fprintf(stderr, "hyplan: internal invariant failed: %s at %s:%d\n", cond, file, line);
  std::abort();
}

void throw_input_error(const char* /*cond*/, const std::string& msg) { throw InputError(msg); }

}  // namespace hyplan::detail
