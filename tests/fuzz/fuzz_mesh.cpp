/// libFuzzer target: mesh import (hyplan::read_triangle_mesh, through assimp). The first byte picks
/// the extension (byte % 3: .stl / .obj / .ply) and whether degenerate faces are dropped
/// ((byte / 3) % 2); the rest is the file content. One import per input: assimp's OBJ reader fills
/// a 16 MiB stream buffer per file, which under ASan costs ~8 ms, so reading every input twice
/// would halve the rate (the regression test tests/io/test_fuzz_regressions.cpp reads both ways).
#include "fuzz_common.hpp"
#include "hyplan/io/triangle_mesh.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  static const char* const kExt[] = {".stl", ".obj", ".ply"};
  const auto path = hyplan::fuzz::write_temp(hyplan::fuzz::as_text(data + 1, size - 1),
                                             kExt[data[0] % 3]);
  hyplan::MeshReadOptions options;
  options.drop_degenerate_faces = (data[0] / 3) % 2 == 1;
  hyplan::fuzz::expect_input_error_only([&] { hyplan::read_triangle_mesh(path, options); });
  return 0;
}
