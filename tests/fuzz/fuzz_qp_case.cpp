/// libFuzzer target: QP case JSON (hyplan::qp::read_qp_case), the reader of `hyplan verify qp`.
#include "fuzz_common.hpp"
#include "hyplan/qp/qp_problem_io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto path = hyplan::fuzz::write_temp(hyplan::fuzz::as_text(data, size), ".json");
  hyplan::fuzz::expect_input_error_only([&] { hyplan::qp::read_qp_case(path.string()); });
  return 0;
}
