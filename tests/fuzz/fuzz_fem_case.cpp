/// libFuzzer target: FEM case JSON (hyplan::parse_fem_case), the reader of `hyplan verify fem`.
#include "fuzz_common.hpp"
#include "hyplan/io/fem_case.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text = hyplan::fuzz::as_text(data, size);
  hyplan::fuzz::expect_input_error_only([&] { hyplan::parse_fem_case(text, "<fuzz>"); });
  return 0;
}
