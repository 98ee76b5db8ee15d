#include "reconstruction/mesh/mesh_io.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>

#include "core/durable_file.hpp"

namespace thermocell {
namespace fs = std::filesystem;

static_assert(std::endian::native == std::endian::little, "mesh I/O assumes a little-endian host");

namespace {

[[noreturn]] void fail(const fs::path& file, const std::string& what) { throw std::runtime_error(file.string() + ": " + what); }

// 4 GiB: a part of tens of millions of triangles; a larger file is a mistake.
constexpr std::uintmax_t kMaxMeshFileBytes = 4ull << 30;

std::string read_all(const fs::path& file) {
  std::error_code ec;
  const auto size = fs::file_size(file, ec);
  if (!ec && size > kMaxMeshFileBytes) {
    fail(file, "the mesh file has " + std::to_string(size) + " bytes, more than the 4 GiB a part mesh may have");
  }
  std::ifstream in(file, std::ios::binary);
  if (!in) fail(file, "cannot open the mesh file");
  std::string data((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  return data;
}

// 10 km: no part is larger, and welding divides by 1e-4 mm cells, which must fit a long.
constexpr float kMaxCoordinateMm = 1e7f;

void check_coordinates(const Mesh& mesh, const fs::path& file) {
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
    const Eigen::Vector3f& v = mesh.vertices[i];
    if (!v.allFinite()) fail(file, "vertex " + std::to_string(i) + ": a coordinate is not a finite number");
    if (v.cwiseAbs().maxCoeff() > kMaxCoordinateMm) {
      fail(file, "vertex " + std::to_string(i) + ": a coordinate is beyond +-1e7 mm (10 km)");
    }
  }
}

LoadedMesh load_stl(const std::string& data, const fs::path& file) {
  LoadedMesh out;
  Mesh& mesh = out.mesh;
  std::uint32_t count = 0;
  if (data.size() >= 84) std::memcpy(&count, data.data() + 80, 4);
  const bool binary = data.size() >= 84 && data.size() == 84 + 50ull * count;
  if (binary) {
    mesh.vertices.reserve(3ull * count);
    for (std::uint32_t t = 0; t < count; ++t) {
      const char* facet = data.data() + 84 + 50ull * t;
      float corners[9];
      std::memcpy(corners, facet + 12, sizeof(corners));
      const auto base = static_cast<std::uint32_t>(mesh.vertices.size());
      for (int c = 0; c < 3; ++c) mesh.vertices.emplace_back(corners[3 * c], corners[3 * c + 1], corners[3 * c + 2]);
      mesh.triangles.push_back({base, base + 1, base + 2});
    }
  } else {
    if (data.rfind("solid", 0) != 0) {
      fail(file, "neither a binary STL (size " + std::to_string(data.size()) + " bytes does not match " +
                     std::to_string(count) + " triangles) nor an ASCII STL (no 'solid' at the start)");
    }
    std::istringstream in(data);
    std::string word;
    std::vector<Eigen::Vector3f> corners;
    int line_facets = 0;
    while (in >> word) {
      if (word == "vertex") {
        Eigen::Vector3f v;
        if (!(in >> v.x() >> v.y() >> v.z())) fail(file, "facet " + std::to_string(line_facets) + ": a vertex without three numbers");
        corners.push_back(v);
      } else if (word == "endfacet") {
        if (corners.size() != 3) fail(file, "facet " + std::to_string(line_facets) + " has " + std::to_string(corners.size()) + " vertices, expected 3");
        const auto base = static_cast<std::uint32_t>(mesh.vertices.size());
        mesh.vertices.insert(mesh.vertices.end(), corners.begin(), corners.end());
        mesh.triangles.push_back({base, base + 1, base + 2});
        corners.clear();
        ++line_facets;
      }
    }
  }
  if (mesh.triangles.empty()) fail(file, "no triangles");
  check_coordinates(mesh, file);
  weld_vertices(mesh, 1e-4f);
  return out;
}

enum class PlyType { Int8, Uint8, Int16, Uint16, Int32, Uint32, Float32, Float64 };

PlyType ply_type(const std::string& t, const fs::path& file) {
  if (t == "char" || t == "int8") return PlyType::Int8;
  if (t == "uchar" || t == "uint8") return PlyType::Uint8;
  if (t == "short" || t == "int16") return PlyType::Int16;
  if (t == "ushort" || t == "uint16") return PlyType::Uint16;
  if (t == "int" || t == "int32") return PlyType::Int32;
  if (t == "uint" || t == "uint32") return PlyType::Uint32;
  if (t == "float" || t == "float32") return PlyType::Float32;
  if (t == "double" || t == "float64") return PlyType::Float64;
  fail(file, "unknown PLY property type '" + t + "'");
}

std::size_t type_size(PlyType t) {
  switch (t) {
    case PlyType::Int8: case PlyType::Uint8: return 1;
    case PlyType::Int16: case PlyType::Uint16: return 2;
    case PlyType::Int32: case PlyType::Uint32: case PlyType::Float32: return 4;
    case PlyType::Float64: return 8;
  }
  return 0;
}

template <class T>
double take(const char*& p) {
  T sample;
  std::memcpy(&sample, p, sizeof(T));
  p += sizeof(T);
  return static_cast<double>(sample);
}

double read_binary(const char*& p, PlyType t) {
  switch (t) {
    case PlyType::Int8: return take<std::int8_t>(p);
    case PlyType::Uint8: return take<std::uint8_t>(p);
    case PlyType::Int16: return take<std::int16_t>(p);
    case PlyType::Uint16: return take<std::uint16_t>(p);
    case PlyType::Int32: return take<std::int32_t>(p);
    case PlyType::Uint32: return take<std::uint32_t>(p);
    case PlyType::Float32: return take<float>(p);
    case PlyType::Float64: return take<double>(p);
  }
  return 0;
}

struct PlyProperty {
  std::string name;
  std::string type;       // scalar type, or the item type of a list
  std::string list_count;  // non-empty for a list
  // Resolved once from the header, so the per-value loop compares no strings.
  PlyType value_type = PlyType::Float32;
  PlyType count_type = PlyType::Uint8;
  int slot = -1;  // 0-2 x y z, 3-5 nx ny nz, 6 other vertex property, 7 face indices, -1 skipped
  std::vector<float>* extra = nullptr;
};

struct PlyElement {
  std::string name;
  std::size_t count = 0;
  std::vector<PlyProperty> properties;
};

struct PlyHeader {
  std::string format;
  std::vector<PlyElement> elements;
  std::size_t body_offset = 0;
};

// The header, checked before anything is allocated from it: one element of each
// name, counts that the body can hold, x y z on the vertices.
PlyHeader read_ply_header(const std::string& data, const fs::path& file) {
  const auto header_end = data.find("end_header\n");
  if (data.rfind("ply", 0) != 0 || header_end == std::string::npos) fail(file, "not a PLY file (no 'ply' ... 'end_header')");
  PlyHeader h;
  h.body_offset = header_end + std::string("end_header\n").size();
  std::istringstream header(data.substr(0, header_end));
  std::string line;
  int number = 0;
  const auto at = [&](const std::string& what) { return "header line " + std::to_string(number) + ": " + what; };
  while (std::getline(header, line)) {
    ++number;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::istringstream words(line);
    std::string word;
    words >> word;
    if (word == "format") {
      words >> h.format;
      if (h.format != "ascii" && h.format != "binary_little_endian") {
        fail(file, at("format '" + h.format + "' is not supported (ascii, binary_little_endian)"));
      }
    } else if (word == "element") {
      PlyElement e;
      std::string count;
      words >> e.name >> count;
      if (e.name.empty() || count.empty() || count.find_first_not_of("0123456789") != std::string::npos ||
          count.size() > 12) {
        fail(file, at("expected 'element NAME COUNT' with a whole count below 10^12"));
      }
      e.count = std::stoull(count);
      for (const auto& other : h.elements) {
        if (other.name == e.name) fail(file, at("element '" + e.name + "' appears twice"));
      }
      h.elements.push_back(e);
    } else if (word == "property") {
      if (h.elements.empty()) fail(file, at("property before any element"));
      PlyProperty p;
      words >> p.type;
      if (p.type == "list") {
        words >> p.list_count >> p.type;
        p.count_type = ply_type(p.list_count, file);
      }
      words >> p.name;
      if (p.name.empty()) fail(file, at("a property without a name"));
      p.value_type = ply_type(p.type, file);
      for (const auto& other : h.elements.back().properties) {
        if (other.name == p.name) fail(file, at("property '" + p.name + "' appears twice in '" + h.elements.back().name + "'"));
      }
      h.elements.back().properties.push_back(p);
    }
  }
  if (h.format.empty()) fail(file, "no format line in the header");
  // Every value takes at least one byte in binary, two characters in ASCII (a
  // digit and a separator): counts the body cannot hold are refused before any
  // array is sized from them.
  const std::size_t body = data.size() - h.body_offset;
  const std::size_t per_value = h.format == "ascii" ? 2 : 1;
  std::size_t needed = 0;
  for (const PlyElement& e : h.elements) {
    std::size_t bytes_per_item = 0;
    for (const PlyProperty& prop : e.properties) {
      bytes_per_item += h.format == "ascii" ? per_value : type_size(prop.list_count.empty() ? prop.value_type : prop.count_type);
    }
    // Items without properties take no bytes: their count would bound nothing.
    if (bytes_per_item == 0 && e.count > 0) {
      fail(file, "element '" + e.name + "' has " + std::to_string(e.count) + " items but no properties");
    }
    if (bytes_per_item > 0 && e.count > (body - std::min(body, needed)) / bytes_per_item) {
      fail(file, "element '" + e.name + "' claims " + std::to_string(e.count) + " items, more than the " +
                     std::to_string(body) + " bytes after the header can hold");
    }
    needed += e.count * bytes_per_item;
  }
  for (const PlyElement& e : h.elements) {
    if (e.name != "vertex") continue;
    for (const char* axis : {"x", "y", "z"}) {
      const bool present = std::any_of(e.properties.begin(), e.properties.end(),
                                       [&](const PlyProperty& prop) { return prop.name == axis && prop.list_count.empty(); });
      if (!present) fail(file, std::string("the vertex element has no scalar property '") + axis + "'");
    }
  }
  return h;
}

// A list count or a vertex index: a whole number in [0, limit].
std::uint32_t whole_number(double v, double limit, const fs::path& file, const std::string& where, const char* what) {
  if (!std::isfinite(v) || v < 0 || v > limit || v != std::floor(v)) {
    fail(file, where + ": " + what + " " + std::to_string(v) + " is not a whole number in [0, " + std::to_string(limit) + "]");
  }
  return static_cast<std::uint32_t>(v);
}

LoadedMesh load_ply(const std::string& data, const fs::path& file) {
  PlyHeader header = read_ply_header(data, file);
  std::vector<PlyElement>& elements = header.elements;
  LoadedMesh out;
  Mesh& mesh = out.mesh;
  bool have_normals = false;
  static const char* kSlots[6] = {"x", "y", "z", "nx", "ny", "nz"};
  for (PlyElement& e : elements) {
    for (PlyProperty& prop : e.properties) {
      if (!prop.list_count.empty()) {
        if (e.name == "face" && prop.name.find("vertex_ind") == 0) prop.slot = 7;
        continue;
      }
      if (e.name != "vertex") continue;
      for (int k = 0; k < 6; ++k) {
        if (prop.name == kSlots[k]) prop.slot = k;
      }
      if (prop.slot >= 3) have_normals = true;
      if (prop.slot < 0) {
        prop.slot = 6;
        out.vertex_properties[prop.name].resize(e.count);
      }
    }
  }
  for (PlyElement& e : elements) {
    for (PlyProperty& prop : e.properties) {
      if (prop.slot == 6) prop.extra = &out.vertex_properties[prop.name];
    }
    if (e.name == "vertex") {
      mesh.vertices.resize(e.count);
      if (have_normals) mesh.normals.resize(e.count);
    }
  }
  const char* p = data.data() + header.body_offset;
  const char* end = data.data() + data.size();
  const bool ascii = header.format == "ascii";
  std::istringstream text(ascii ? std::string(p, end) : std::string());
  const auto next_value = [&](PlyType type, const PlyElement& e, std::size_t i) {
    if (ascii) {
      double v = 0;
      if (!(text >> v)) fail(file, e.name + " " + std::to_string(i) + ": expected a number");
      return v;
    }
    if (type_size(type) > static_cast<std::size_t>(end - p)) fail(file, e.name + " " + std::to_string(i) + ": the file ends early");
    return read_binary(p, type);
  };
  std::vector<std::uint32_t> items;
  for (const PlyElement& e : elements) {
    for (std::size_t i = 0; i < e.count; ++i) {
      for (const auto& prop : e.properties) {
        if (!prop.list_count.empty()) {
          const std::string where = e.name + " " + std::to_string(i);
          // A list cannot be longer than what is left of the file.
          const auto bytes_left = static_cast<std::size_t>(end - p);
          const double left = static_cast<double>(ascii ? bytes_left : bytes_left / type_size(prop.value_type));
          const std::size_t n = whole_number(next_value(prop.count_type, e, i), left, file, where, "list count");
          items.resize(n);
          for (auto& item : items) item = whole_number(next_value(prop.value_type, e, i), 4294967295.0, file, where, "vertex index");
          if (prop.slot == 7) {
            if (n < 3) fail(file, where + ": a face with " + std::to_string(n) + " vertices");
            for (std::size_t k = 1; k + 1 < n; ++k) mesh.triangles.push_back({items[0], items[k], items[k + 1]});
          }
          continue;
        }
        const auto v = static_cast<float>(next_value(prop.value_type, e, i));
        if (prop.slot < 0) continue;
        if (prop.slot < 3) mesh.vertices[i](prop.slot) = v;
        else if (prop.slot < 6) mesh.normals[i](prop.slot - 3) = v;
        else (*prop.extra)[i] = v;
      }
    }
  }
  if (mesh.vertices.empty() || mesh.triangles.empty()) fail(file, "no vertices or no faces");
  for (const auto& t : mesh.triangles) {
    for (const auto v : t) {
      if (v >= mesh.vertices.size()) fail(file, "a face refers to vertex " + std::to_string(v) + " of " + std::to_string(mesh.vertices.size()));
    }
  }
  check_coordinates(mesh, file);
  if (!have_normals) compute_normals(mesh);
  return out;
}

}  // namespace

LoadedMesh load_mesh(const fs::path& file) {
  std::string ext = file.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (!fs::is_regular_file(file)) fail(file, "no such mesh file");
  if (ext != ".stl" && ext != ".ply") fail(file, "unknown mesh format '" + ext + "' (expected .stl or .ply)");
  return load_mesh_data(read_all(file), ext, file);
}

LoadedMesh load_mesh_data(const std::string& data, std::string_view extension, const fs::path& file) {
  if (extension == ".stl") return load_stl(data, file);
  if (extension == ".ply") return load_ply(data, file);
  fail(file, "unknown mesh format '" + std::string(extension) + "' (expected .stl or .ply)");
}

Rgb ColorMap::operator()(float value) const {
  if (!std::isfinite(value)) return {128, 128, 128};
  const float t = std::clamp((value - min) / (max > min ? max - min : 1.0f), 0.0f, 1.0f);
  if (kind == Kind::Diverging) {
    // ColorBrewer's RdBu ends and its white middle (Brewer, "Color use guidelines
    // for mapping and visualization", 1994): equal steps of lightness each side.
    static constexpr float kBlue[3] = {33, 102, 172}, kWhite[3] = {247, 247, 247}, kRed[3] = {178, 24, 43};
    const float* from = t < 0.5f ? kBlue : kWhite;
    const float* to = t < 0.5f ? kWhite : kRed;
    const float f = t < 0.5f ? t * 2 : t * 2 - 1;
    Rgb c{};
    for (int k = 0; k < 3; ++k) c[k] = static_cast<std::uint8_t>(std::lround(from[k] + f * (to[k] - from[k])));
    return c;
  }
  // Five stops of a perceptually ordered dark-blue -> teal -> green -> yellow ramp.
  static constexpr float kStops[5][3] = {{68, 1, 84}, {59, 82, 139}, {33, 145, 140}, {94, 201, 98}, {253, 231, 37}};
  const float x = t * 4;
  const int i = std::min(3, static_cast<int>(x));
  const float f = x - static_cast<float>(i);
  Rgb c{};
  for (int k = 0; k < 3; ++k) c[k] = static_cast<std::uint8_t>(std::lround(kStops[i][k] + f * (kStops[i + 1][k] - kStops[i][k])));
  return c;
}

namespace {

// Composed in memory, then through the job directory's write_atomically: a crash
// never leaves half a model, and a full disk is a StorageError naming the file and
// the system's reason.
template <class Body>
void write_model_file(const fs::path& file, Body&& body) {
  std::ostringstream out(std::ios::binary);
  body(out);
  thermocell::write_atomically(file, std::move(out).str());
}

}  // namespace

void write_ply(const fs::path& file, const Mesh& mesh, const std::vector<Eigen::Vector3f>& positions,
               const std::map<std::string, std::vector<float>>& scalars, const std::vector<Rgb>& colors,
               const std::vector<std::string>& comments) {
  write_model_file(file, [&](std::ostream& out) {
    out << "ply\nformat binary_little_endian 1.0\n";
    for (const auto& c : comments) out << "comment " << c << "\n";
    out << "element vertex " << positions.size() << "\n";
    out << "property float x\nproperty float y\nproperty float z\n";
    out << "property float nx\nproperty float ny\nproperty float nz\n";
    for (const auto& [name, values] : scalars) out << "property float " << name << "\n";
    if (!colors.empty()) out << "property uchar red\nproperty uchar green\nproperty uchar blue\n";
    out << "element face " << mesh.triangles.size() << "\nproperty list uchar int vertex_indices\nend_header\n";
    for (std::size_t i = 0; i < positions.size(); ++i) {
      out.write(reinterpret_cast<const char*>(positions[i].data()), 12);
      out.write(reinterpret_cast<const char*>(mesh.normals[i].data()), 12);
      for (const auto& [name, values] : scalars) out.write(reinterpret_cast<const char*>(&values[i]), 4);
      if (!colors.empty()) out.write(reinterpret_cast<const char*>(colors[i].data()), 3);
    }
    for (const auto& t : mesh.triangles) {
      const std::uint8_t three = 3;
      out.write(reinterpret_cast<const char*>(&three), 1);
      const std::int32_t idx[3] = {static_cast<std::int32_t>(t[0]), static_cast<std::int32_t>(t[1]), static_cast<std::int32_t>(t[2])};
      out.write(reinterpret_cast<const char*>(idx), 12);
    }
  });
}

void write_vrml(const fs::path& file, const Mesh& mesh, const std::vector<ExportLayer>& layers) {
  write_model_file(file, [&](std::ostream& out) {
    out << "#VRML V2.0 utf8\n";
    out.setf(std::ios::fixed);
    out.precision(4);
    for (const auto& layer : layers) {
      out << "# layer " << layer.name << ": " << layer.scalar_name << " colour range [" << layer.colors.min << ", "
          << layer.colors.max << "] " << layer.colors.unit << " (" << layer.colors.name << "; grey: no data)\n";
      out << "WorldInfo { title \"" << layer.name << "\" info [ \"" << layer.scalar_name << " " << layer.colors.min << " "
          << layer.colors.max << "\" ] }\n";
      out << "DEF " << layer.name << " Shape {\n  appearance Appearance { material Material { } }\n";
      out << "  geometry IndexedFaceSet {\n    solid FALSE\n    colorPerVertex TRUE\n    coord Coordinate { point [\n";
      for (const auto& p : layer.positions) out << "      " << p.x() << " " << p.y() << " " << p.z() << ",\n";
      out << "    ] }\n    color Color { color [\n";
      out.precision(3);
      for (float v : layer.scalar) {
        const Rgb c = layer.colors(v);
        out << "      " << c[0] / 255.0 << " " << c[1] / 255.0 << " " << c[2] / 255.0 << ",\n";
      }
      out.precision(4);
      out << "    ] }\n    coordIndex [\n";
      for (const auto& t : mesh.triangles) out << "      " << t[0] << ", " << t[1] << ", " << t[2] << ", -1,\n";
      out << "    ]\n  }\n}\n";
    }
  });
}

namespace {

// glTF 2.0 specification, "GLB File Format Specification": a 12-byte header, a JSON
// chunk padded with spaces and a BIN chunk padded with zeros, each to 4 bytes.
struct GlbBuilder {
  std::string bin;
  nlohmann::json gltf;

  std::size_t append(const void* data, std::size_t bytes) {
    const std::size_t offset = bin.size();
    bin.append(static_cast<const char*>(data), bytes);
    while (bin.size() % 4 != 0) bin.push_back('\0');
    return offset;
  }

  // Positions as floats with their bounds (glTF requires them for POSITION); the accessor.
  std::size_t positions(const std::vector<Eigen::Vector3f>& points) {
    Eigen::Vector3f lo = Eigen::Vector3f::Constant(INFINITY), hi = Eigen::Vector3f::Constant(-INFINITY);
    for (const auto& p : points) {
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
    const std::size_t offset = append(points.data(), points.size() * 12);
    gltf["bufferViews"].push_back({{"buffer", 0}, {"byteOffset", offset}, {"byteLength", points.size() * 12}, {"target", 34962}});
    gltf["accessors"].push_back({{"bufferView", gltf["bufferViews"].size() - 1}, {"componentType", 5126}, {"count", points.size()},
                                 {"type", "VEC3"}, {"min", {lo.x(), lo.y(), lo.z()}}, {"max", {hi.x(), hi.y(), hi.z()}}});
    return gltf["accessors"].size() - 1;
  }

  // One layer: its positions and colours over the shared indices (accessor 0).
  void add_layer(std::size_t l, const ExportLayer& layer) {
    std::vector<std::uint8_t> rgba;
    rgba.reserve(layer.scalar.size() * 4);
    for (float v : layer.scalar) {
      const Rgb c = layer.colors(v);
      rgba.insert(rgba.end(), {c[0], c[1], c[2], 255});
    }
    const std::size_t accessor = positions(layer.positions);
    const std::size_t color_offset = append(rgba.data(), rgba.size());
    gltf["bufferViews"].push_back({{"buffer", 0}, {"byteOffset", color_offset}, {"byteLength", rgba.size()}, {"target", 34962}});
    gltf["accessors"].push_back({{"bufferView", gltf["bufferViews"].size() - 1}, {"componentType", 5121}, {"normalized", true},
                                 {"count", layer.scalar.size()}, {"type", "VEC4"}});
    gltf["meshes"].push_back({{"name", layer.name},
                              {"primitives", {{{"attributes", {{"POSITION", accessor}, {"COLOR_0", accessor + 1}}},
                                               {"indices", 0}, {"mode", 4}}}}});
    gltf["nodes"].push_back({{"name", layer.name}, {"mesh", l},
                             {"extras", {{"scalar", layer.scalar_name}, {"legend_min", layer.colors.min},
                                         {"legend_max", layer.colors.max}, {"legend_unit", layer.colors.unit},
                                         {"colormap", layer.colors.name},
                                         {"depth_mm", std::isfinite(layer.depth_mm) ? nlohmann::json(layer.depth_mm) : nlohmann::json()}}}});
    gltf["scenes"][0]["nodes"].push_back(l);
  }

  // One overlay, its lines and points in the magenta material 0, which no phase
  // colour map uses.
  void add_overlay(const Overlay& o) {
    nlohmann::json primitives = nlohmann::json::array();
    nlohmann::json line_names = nlohmann::json::array(), point_names = nlohmann::json::array();
    std::vector<Eigen::Vector3f> segments;  // LINES: each segment's two ends
    for (const OverlayPolyline& l : o.polylines) {
      for (std::size_t i = 1; i < l.points.size(); ++i) {
        segments.push_back(l.points[i - 1].cast<float>());
        segments.push_back(l.points[i].cast<float>());
      }
      line_names.push_back(l.name);
    }
    if (!segments.empty()) primitives.push_back({{"attributes", {{"POSITION", positions(segments)}}}, {"material", 0}, {"mode", 1}});
    std::vector<Eigen::Vector3f> points;
    for (const OverlayPoint& p : o.points) {
      points.push_back(p.at.cast<float>());
      point_names.push_back(p.name);
    }
    if (!points.empty()) primitives.push_back({{"attributes", {{"POSITION", positions(points)}}}, {"material", 0}, {"mode", 0}});
    const std::size_t node = gltf["nodes"].size();
    gltf["meshes"].push_back({{"name", "overlay: " + o.name}, {"primitives", std::move(primitives)}});
    gltf["nodes"].push_back({{"name", "overlay: " + o.name}, {"mesh", gltf["meshes"].size() - 1},
                             {"extras", {{"overlay", o.file.filename().string()}, {"polylines", line_names}, {"points", point_names}}}});
    gltf["scenes"][0]["nodes"].push_back(node);
  }
};

}  // namespace

void write_glb(const fs::path& file, const Mesh& mesh, const std::vector<ExportLayer>& layers, const std::vector<Overlay>& overlays) {
  GlbBuilder glb;
  nlohmann::json& gltf = glb.gltf;
  gltf["asset"] = {{"version", "2.0"}, {"generator", "thermocell"}};
  gltf["scene"] = 0;
  gltf["scenes"] = {{{"nodes", nlohmann::json::array()}}};
  std::vector<std::uint32_t> indices;
  indices.reserve(mesh.triangles.size() * 3);
  for (const auto& t : mesh.triangles) indices.insert(indices.end(), t.begin(), t.end());
  const std::size_t index_offset = glb.append(indices.data(), indices.size() * 4);
  gltf["bufferViews"].push_back({{"buffer", 0}, {"byteOffset", index_offset}, {"byteLength", indices.size() * 4}, {"target", 34963}});
  gltf["accessors"].push_back({{"bufferView", 0}, {"componentType", 5125}, {"count", indices.size()}, {"type", "SCALAR"}});
  for (std::size_t l = 0; l < layers.size(); ++l) glb.add_layer(l, layers[l]);
  if (!overlays.empty()) {
    gltf["materials"].push_back({{"name", "cad overlay"}, {"pbrMetallicRoughness", {{"baseColorFactor", {1.0, 0.0, 1.0, 1.0}}}}});
  }
  for (const Overlay& o : overlays) glb.add_overlay(o);
  const std::string& bin = glb.bin;
  gltf["buffers"] = {{{"byteLength", bin.size()}}};
  std::string json = gltf.dump();
  while (json.size() % 4 != 0) json.push_back(' ');
  write_model_file(file, [&](std::ostream& out) {
    const auto u32 = [&out](std::uint32_t v) { out.write(reinterpret_cast<const char*>(&v), 4); };
    u32(0x46546C67);  // "glTF"
    u32(2);
    u32(static_cast<std::uint32_t>(12 + 8 + json.size() + 8 + bin.size()));
    u32(static_cast<std::uint32_t>(json.size()));
    u32(0x4E4F534A);  // "JSON"
    out.write(json.data(), static_cast<std::streamsize>(json.size()));
    u32(static_cast<std::uint32_t>(bin.size()));
    u32(0x004E4942);  // "BIN\0"
    out.write(bin.data(), static_cast<std::streamsize>(bin.size()));
  });
}

}  // namespace thermocell
