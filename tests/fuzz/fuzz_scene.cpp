/// libFuzzer target: scene YAML (hyplan::scene::parse_scene). The text is read as if it lived in
/// data/scenes, so relative robot/mesh paths of mutated shipped scenes still resolve.
#include "fuzz_common.hpp"
#include "hyplan/scene/scene_io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text = hyplan::fuzz::as_text(data, size);
  hyplan::fuzz::expect_input_error_only(
      [&] { hyplan::scene::parse_scene(text, HYPLAN_SOURCE_DIR "/data/scenes/fuzz_input.yaml"); });
  return 0;
}
