#pragma once
namespace hyplan {
inline constexpr const char* kVersion = "0.1.0";
}
