/// libFuzzer target: mesh import (hyplan::read_triangle_mesh, through assimp). The first byte picks
/// the extension (.stl / .obj / .ply), the rest is the file content.
#include "fuzz_common.hpp"
#include "hyplan/io/triangle_mesh.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  static const char* const kExt[] = {".stl", ".obj", ".ply"};
  const auto path = hyplan::fuzz::write_temp(hyplan::fuzz::as_text(data + 1, size - 1),
                                             kExt[data[0] % 3]);
  hyplan::fuzz::expect_input_error_only([&] { hyplan::read_triangle_mesh(path); });
  hyplan::MeshReadOptions drop;
  drop.drop_degenerate_faces = true;
  hyplan::fuzz::expect_input_error_only([&] { hyplan::read_triangle_mesh(path, drop); });
  return 0;
}
