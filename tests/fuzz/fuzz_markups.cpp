/// libFuzzer target: 3D Slicer point lists (hyplan::scene::read_markups), the targets of a clinical
/// scene. The first byte picks the format (.mrk.json / .fcsv), the rest is the file content.
#include "fuzz_common.hpp"
#include "hyplan/scene/markups.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  static const char* const kExt[] = {".mrk.json", ".fcsv"};
  const auto path = hyplan::fuzz::write_temp(hyplan::fuzz::as_text(data + 1, size - 1),
                                             kExt[data[0] % 2]);
  hyplan::fuzz::expect_input_error_only([&] { hyplan::scene::read_markups(path); });
  return 0;
}
