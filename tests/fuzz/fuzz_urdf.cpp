/// libFuzzer target: URDF text (hyplan::kinematics::parse_serial_chain). The chain asked for is
/// base_link -> tool0 of the shipped arm5.urdf, so mutated seeds reach
/// the chain extraction and not only the XML parser.
#include "fuzz_common.hpp"
#include "hyplan/kinematics/serial_chain.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string xml = hyplan::fuzz::as_text(data, size);
  hyplan::fuzz::expect_input_error_only(
      [&] { hyplan::kinematics::parse_serial_chain(xml, "base_link", "tool0", "<fuzz>"); });
  return 0;
}
