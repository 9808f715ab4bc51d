/// libFuzzer target: LCP case JSON (hyplan::constraint::parse_lcp_case), the reader of
/// `hyplan verify lcp`.
#include "fuzz_common.hpp"
#include "hyplan/constraint/lcp_io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  hyplan::fuzz::expect_input_error_only([&] {
    hyplan::constraint::parse_lcp_case(hyplan::fuzz::as_text(data, size), "fuzz_input.json");
  });
  return 0;
}
