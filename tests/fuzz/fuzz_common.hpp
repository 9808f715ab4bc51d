#pragma once
/// @file fuzz_common.hpp
/// Shared by the libFuzzer targets: a reader may only reject bad input with hyplan::InputError.
/// Any other exception escapes LLVMFuzzerTestOneInput, reaches std::terminate and is reported by
/// libFuzzer as a crash (as are ASan/UBSan reports, leaks and timeouts).

#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>

#include "hyplan/core/check.hpp"

namespace hyplan::fuzz {

inline std::string as_text(const uint8_t* data, size_t size) {
  return std::string(reinterpret_cast<const char*>(data), size);
}

/// A per-process temporary file holding `bytes`, named NAME.EXT (the readers that take a path).
inline std::filesystem::path write_temp(const std::string& bytes, const std::string& ext) {
  const auto path = std::filesystem::temp_directory_path() /
                    ("hyplan_fuzz_" + std::to_string(::getpid()) + ext);
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  return path;
}

/// Runs `f`; InputError is the one accepted way to reject input.
template <class F>
void expect_input_error_only(F&& f) {
  try {
    f();
  } catch (const hyplan::InputError&) {
  }
}

}  // namespace hyplan::fuzz
