#include <cstdint>
#include <stdexcept>
#include <string>

#include "reconstruction/mesh/mesh_io.hpp"

// The first byte picks the format: odd PLY, even STL.
extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::string bytes(reinterpret_cast<const char*>(data) + 1, size - 1);
  try {
    const auto mesh = thermocell::load_mesh_data(bytes, (data[0] & 1) != 0 ? ".ply" : ".stl", "fuzz-input");
    for (const auto& t : mesh.mesh.triangles) {
      for (const auto v : t) {
        if (v >= mesh.mesh.vertices.size()) __builtin_trap();  // the loader promises indices in range
      }
    }
  } catch (const std::runtime_error&) {
  }
  return 0;
}
