#include <catch2/catch.hpp>

#include <cmath>
#include <fstream>

#include "reconstruction/mesh/mesh.hpp"
#include "reconstruction/mesh/mesh_io.hpp"
#include "tests/support/temp_dir.hpp"

using namespace thermocell;

TEST_CASE("Parametric parts lie on their surfaces with outward normals and the right area", "[mesh]") {
  const Mesh plate = make_flat_plate(200, 100, 2);
  CHECK(plate.vertex_count() == 101u * 51u);
  CHECK(plate.triangles.size() == 2u * 100u * 50u);
  double area = 0;
  for (float a : vertex_areas(plate)) area += a;
  CHECK(area == Approx(200 * 100).epsilon(1e-5));
  for (const auto& n : plate.normals) CHECK(n.z() == Approx(1).margin(1e-6));

  const Mesh cylinder = make_cylinder_sector(2000, 1000, 500, 5);
  double cylinder_area = 0;
  for (float a : vertex_areas(cylinder)) cylinder_area += a;
  CHECK(cylinder_area == Approx(1000 * 500).epsilon(1e-4));  // chords: 1e-5 short of the arc
  for (std::size_t v = 0; v < cylinder.vertex_count(); v += 97) {
    const Eigen::Vector3f& p = cylinder.vertices[v];
    CHECK(std::hypot(p.x(), p.z() + 2000) == Approx(2000).epsilon(1e-6));
    // Outward: the normal points away from the axis.
    const Eigen::Vector3f radial = Eigen::Vector3f(p.x(), 0, p.z() + 2000).normalized();
    CHECK(cylinder.normals[v].dot(radial) > 0.9999f);
  }

  const Mesh dome = make_dome_sector(1500, 600, 5);
  for (std::size_t v = 0; v < dome.vertex_count(); v += 101) {
    CHECK((dome.vertices[v] - Eigen::Vector3f(0, 0, -1500)).norm() == Approx(1500).epsilon(1e-6));
    CHECK(dome.normals[v].dot((dome.vertices[v] - Eigen::Vector3f(0, 0, -1500)).normalized()) > 0.9999f);
  }
}

TEST_CASE("Adjacency links grid neighbours", "[mesh]") {
  const Mesh plate = make_flat_plate(4, 4, 1);  // 5 x 5 vertices
  const VertexAdjacency a = vertex_adjacency(plate);
  // The centre vertex (index 12) has 6 neighbours in this triangulation.
  CHECK(a.offsets[13] - a.offsets[12] == 6);
  // A corner has 2 or 3.
  CHECK(a.offsets[1] - a.offsets[0] >= 2);
}

namespace {

void write_binary_stl(const std::filesystem::path& file, const Mesh& mesh) {
  std::ofstream out(file, std::ios::binary);
  char header[80] = {};
  out.write(header, 80);
  const auto count = static_cast<std::uint32_t>(mesh.triangles.size());
  out.write(reinterpret_cast<const char*>(&count), 4);
  for (const auto& t : mesh.triangles) {
    const float normal[3] = {0, 0, 1};
    out.write(reinterpret_cast<const char*>(normal), 12);
    for (const auto v : t) out.write(reinterpret_cast<const char*>(mesh.vertices[v].data()), 12);
    const std::uint16_t attribute = 0;
    out.write(reinterpret_cast<const char*>(&attribute), 2);
  }
}

}  // namespace

TEST_CASE("STL binary and ASCII load welded, PLY round-trips with its scalars", "[mesh][io]") {
  test::TempDir dir;
  const Mesh plate = make_flat_plate(30, 20, 2);
  write_binary_stl(dir.path() / "plate.stl", plate);
  const LoadedMesh binary = load_mesh(dir.path() / "plate.stl");
  CHECK(binary.mesh.vertex_count() == plate.vertex_count());
  CHECK(binary.mesh.triangles.size() == plate.triangles.size());

  const auto ascii = dir.write("tri.stl",
                               "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\n"
                               "endloop\nendfacet\nfacet normal 0 0 1\nouter loop\nvertex 1 0 0\nvertex 1 1 0\nvertex 0 1 0\n"
                               "endloop\nendfacet\nendsolid t\n");
  const LoadedMesh square = load_mesh(ascii);
  CHECK(square.mesh.vertex_count() == 4);
  CHECK(square.mesh.triangles.size() == 2);

  std::vector<float> temperature(plate.vertex_count());
  for (std::size_t v = 0; v < temperature.size(); ++v) temperature[v] = 0.5f * static_cast<float>(v);
  write_ply(dir.path() / "plate.ply", plate, plate.vertices, {{"temperature", temperature}}, {}, {"test"});
  const LoadedMesh ply = load_mesh(dir.path() / "plate.ply");
  CHECK(ply.mesh.vertex_count() == plate.vertex_count());
  CHECK(ply.mesh.triangles == plate.triangles);
  CHECK(ply.vertex_properties.at("temperature")[77] == 38.5f);

  const auto quads = dir.write("quad.ply",
                               "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
                               "property float z\nproperty uchar red\nelement face 1\nproperty list uchar int vertex_indices\n"
                               "end_header\n0 0 0 10\n1 0 0 20\n1 1 0 30\n0 1 0 40\n4 0 1 2 3\n");
  const LoadedMesh quad = load_mesh(quads);
  CHECK(quad.mesh.triangles.size() == 2);
  CHECK(quad.vertex_properties.at("red")[2] == 30.0f);
}

TEST_CASE("Bad mesh files say what is wrong", "[mesh][io]") {
  test::TempDir dir;
  CHECK_THROWS_WITH(load_mesh(dir.path() / "missing.stl"), Catch::Contains("no such mesh file"));
  CHECK_THROWS_WITH(load_mesh(dir.write("part.obj", "v 0 0 0\n")), Catch::Contains("unknown mesh format '.obj'"));
  CHECK_THROWS_WITH(load_mesh(dir.write("junk.stl", "not a mesh")), Catch::Contains("neither a binary STL"));
  CHECK_THROWS_WITH(load_mesh(dir.write("bad.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n"
                                                   "property float y\nproperty float z\nelement face 1\n"
                                                   "property list uchar int vertex_indices\nend_header\n0 0 0\n3 0 1 2\n")),
                    Catch::Contains("a face refers to vertex 1 of 1"));
}

TEST_CASE("Hostile PLY and STL files are refused, naming the file and the place, before they allocate", "[mesh][io]") {
  test::TempDir dir;
  const std::string vertex_header = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                                    "property float z\n";
  const std::string face_header = "element face 1\nproperty list uchar int vertex_indices\nend_header\n";
  const std::string vertices = "0 0 0\n1 0 0\n0 1 0\n";
  const auto refused = [&](const std::string& name, const std::string& text) {
    const auto file = dir.write(name, text);
    try {
      load_mesh(file);
    } catch (const std::runtime_error& e) {
      CHECK_THAT(e.what(), Catch::StartsWith(file.string() + ": "));
      return std::string(e.what());
    }
    FAIL("accepted " << name);
    return std::string();
  };
  // The first count filled an array sized from the second.
  CHECK_THAT(refused("twice.ply", vertex_header + "element vertex 1\nproperty float x\n" + face_header + vertices + "3 0 1 2\n"),
             Catch::Contains("element 'vertex' appears twice"));
  CHECK_THAT(refused("huge.ply", "ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\nproperty float x\n"
                                 "property float y\nproperty float z\nend_header\n" + std::string(64, '\0')),
             Catch::Contains("claims 4000000000 items, more than the 64 bytes"));
  CHECK_THAT(refused("negative.ply", "ply\nformat ascii 1.0\nelement vertex -1\nend_header\n"),
             Catch::Contains("header line 3: expected 'element NAME COUNT'"));
  CHECK_THAT(refused("index.ply", vertex_header + face_header + vertices + "3 0 -1 2\n"),
             Catch::Contains("face 0: vertex index -1"));
  CHECK_THAT(refused("fraction.ply", vertex_header + face_header + vertices + "3 0 1.5 2\n"),
             Catch::Contains("face 0: vertex index 1.5"));
  CHECK_THAT(refused("long-list.ply", vertex_header + face_header + vertices + "4000000000 0 1 2\n"),
             Catch::Contains("face 0: list count 4000000000"));
  CHECK_THAT(refused("no-z.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n" + face_header +
                                     "0 0\n1 0\n0 1\n3 0 1 2\n"),
             Catch::Contains("the vertex element has no scalar property 'z'"));
  CHECK_THAT(refused("short.ply", vertex_header + face_header + "0 0 0\n1 0"), Catch::Contains("claims 3 items"));
  CHECK_THAT(refused("word.ply", vertex_header + face_header + "0 0 0\n1 0 0\n0 1 x\n3 0 1 2\n"),
             Catch::Contains("vertex 2: expected a number"));
  // A count that no byte of the file bounds: the loop over it never ended.
  CHECK_THAT(refused("empty-items.ply", "ply\nformat ascii 1.0\nelement junk 999999999999\n" + vertex_header.substr(21) +
                                             face_header + vertices + "3 0 1 2\n"),
             Catch::Contains("element 'junk' has 999999999999 items but no properties"));
  CHECK_THAT(refused("twice-x.ply", vertex_header + "property float x\n" + face_header + vertices),
             Catch::Contains("property 'x' appears twice in 'vertex'"));
  CHECK_THAT(refused("bad.stl", "solid x\nfacet normal 0 0 1\nouter loop\nvertex 1 2\nendloop\nendfacet\nendsolid\n"),
             Catch::Contains("a vertex without three numbers"));
  CHECK_THAT(refused("nan.stl", "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1e39 0\n"
                                "endloop\nendfacet\nendsolid\n"),
             Catch::Contains("facet 0"));
}
