/// libFuzzer target: joint trajectories (hyplan::read_joint_trajectory), the input of `hyplan
/// simulate` and of `hyplan sweep` variants. The first byte picks the joint count (1 + byte % 8);
/// the rest is the file (CSV or JSON, told apart by its first character as the reader does).
#include "fuzz_common.hpp"
#include "hyplan/planning/simulate.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const int k = 1 + data[0] % 8;
  const auto path = hyplan::fuzz::write_temp(hyplan::fuzz::as_text(data + 1, size - 1), ".traj");
  hyplan::fuzz::expect_input_error_only([&] { hyplan::read_joint_trajectory(path.string(), k); });
  return 0;
}
