#pragma once
/// @file check.hpp
/// The three kinds of checks (after Drake's DRAKE_ASSERT / DRAKE_DEMAND / DRAKE_THROW_UNLESS):
///  - HYPLAN_ASSERT(cond): debug-only internal assertion (compiled out with NDEBUG);
///  - HYPLAN_DEMAND(cond): always-on invariant; on failure prints and aborts (a hyplan bug);
///  - HYPLAN_THROW_UNLESS(cond, msg): user-input validation; throws hyplan::InputError with a
///    message that says what was expected and what came.

#include <sstream>
#include <stdexcept>
#include <string>

namespace hyplan {

/// Bad input from a user: a file, a field or a number that is not what hyplan expects.
class InputError : public std::invalid_argument {
 public:
  explicit InputError(const std::string& what) : std::invalid_argument(what) {}
};

namespace detail {
[[noreturn]] void demand_failed(const char* cond, const char* file, int line);
[[noreturn]] void throw_input_error(const char* cond, const std::string& msg);
}  // namespace detail

}  // namespace hyplan

#define HYPLAN_DEMAND(cond)                                                 \
  do {                                                                      \
    if (!(cond)) ::hyplan::detail::demand_failed(#cond, __FILE__, __LINE__); \
  } while (0)

#ifdef NDEBUG
#define HYPLAN_ASSERT(cond) \
  do {                      \
  } while (0)
#else
#define HYPLAN_ASSERT(cond) HYPLAN_DEMAND(cond)
#endif

/// `msg` is a stream expression: HYPLAN_THROW_UNLESS(E > 0, "young_modulus: expected > 0, got " << E)
#define HYPLAN_THROW_UNLESS(cond, msg)                          \
  do {                                                          \
    if (!(cond)) {                                              \
      std::ostringstream hyplan_msg_;                           \
      hyplan_msg_ << msg;                                       \
      ::hyplan::detail::throw_input_error(#cond, hyplan_msg_.str()); \
    }                                                           \
  } while (0)
