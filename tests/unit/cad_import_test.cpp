// STEP and IGES parts: files this test writes with OpenCASCADE from analytic
// surfaces (a cylinder shell, a spherical dome, a plate with a hole), read back by
// thermocell's importer and compared with the surface they were made from.
#include <catch2/catch.hpp>

#include <BRepAlgoAPI_Cut.hxx>
#include <BRepBuilderAPI_MakeFace.hxx>
#include <BRepBuilderAPI_Sewing.hxx>
#include <BRepPrimAPI_MakeCylinder.hxx>
#include <Geom_CylindricalSurface.hxx>
#include <Geom_SphericalSurface.hxx>
#include <IGESControl_Controller.hxx>
#include <IGESControl_Writer.hxx>
#include <Interface_Static.hxx>
#include <STEPControl_Controller.hxx>
#include <STEPControl_Writer.hxx>
#include <TopoDS.hxx>
#include <TopoDS_Face.hxx>
#include <gp_Ax2.hxx>
#include <gp_Ax3.hxx>
#include <gp_Pln.hxx>

#include <Eigen/Geometry>

#include <cmath>
#include <fstream>
#include <numbers>

#include "reconstruction/mesh/cad_import.hpp"
#include "reconstruction/mesh/mesh.hpp"
#include "tests/support/temp_dir.hpp"

using namespace thermocell;
namespace fs = std::filesystem;

namespace {

constexpr double kRadius = 400;  // mm

void write_step(const TopoDS_Shape& shape, const fs::path& file, const char* unit = "MM") {
  // The writer's parameters exist once its controller is set up: before, setting
  // the unit is silently ignored (a test run alone would write millimetres).
  STEPControl_Controller::Init();
  REQUIRE(Interface_Static::SetCVal("write.step.unit", unit));
  STEPControl_Writer writer;
  REQUIRE(writer.Transfer(shape, STEPControl_AsIs) == IFSelect_RetDone);
  REQUIRE(writer.Write(file.string().c_str()) == IFSelect_RetDone);
  Interface_Static::SetCVal("write.step.unit", "MM");
}

// A cylinder shell of 60 degrees, 300 mm long, axis along y through the origin.
TopoDS_Face cylinder_shell() {
  const Handle(Geom_CylindricalSurface) s = new Geom_CylindricalSurface(gp_Ax3(gp_Pnt(0, 0, 0), gp_Dir(0, 1, 0), gp_Dir(0, 0, 1)), kRadius);
  return BRepBuilderAPI_MakeFace(s, -std::numbers::pi / 6, std::numbers::pi / 6, 0, 300, 1e-7).Face();
}

// A dome: the sphere's cap within 30 degrees of its pole (+z).
TopoDS_Face dome() {
  const Handle(Geom_SphericalSurface) s = new Geom_SphericalSurface(gp_Ax3(gp_Pnt(0, 0, 0), gp_Dir(0, 0, 1)), kRadius);
  return BRepBuilderAPI_MakeFace(s, 0, 2 * std::numbers::pi, std::numbers::pi / 3, std::numbers::pi / 2, 1e-7).Face();
}

// A 200 x 120 mm plate at z = 0 with a hole of 20 mm radius at (30, 10).
TopoDS_Shape plate_with_hole() {
  const TopoDS_Face plate = BRepBuilderAPI_MakeFace(gp_Pln(gp_Pnt(0, 0, 0), gp_Dir(0, 0, 1)), -100, 100, -60, 60).Face();
  const TopoDS_Shape pin = BRepPrimAPI_MakeCylinder(gp_Ax2(gp_Pnt(30, 10, -5), gp_Dir(0, 0, 1)), 20, 10).Shape();
  BRepAlgoAPI_Cut cut(plate, pin);
  REQUIRE(cut.IsDone());
  return cut.Shape();
}

double mesh_area(const Mesh& m) {
  double a = 0;
  for (const auto& t : m.triangles) {
    a += 0.5 * static_cast<double>((m.vertices[t[1]] - m.vertices[t[0]]).cross(m.vertices[t[2]] - m.vertices[t[0]]).norm());
  }
  return a;
}

double longest_edge(const Mesh& m) {
  double l = 0;
  for (const auto& t : m.triangles) {
    for (int e = 0; e < 3; ++e) {
      l = std::max(l, static_cast<double>((m.vertices[t[static_cast<std::size_t>(e)]] - m.vertices[t[static_cast<std::size_t>((e + 1) % 3)]]).norm()));
    }
  }
  return l;
}

// The largest distance of a triangle's centroid from the surface: the chordal
// error where it is largest for a triangle of a convex surface.
template <typename Distance>
double largest_centroid_error(const Mesh& m, Distance distance) {
  double worst = 0;
  for (const auto& t : m.triangles) {
    const Eigen::Vector3d c = ((m.vertices[t[0]] + m.vertices[t[1]] + m.vertices[t[2]]) / 3).cast<double>();
    worst = std::max(worst, std::abs(distance(c)));
  }
  return worst;
}

// The shape through a STEP file of `name` and back, meshed at `spacing_mm`.
Mesh round_trip(const TopoDS_Shape& shape, const test::TempDir& dir, const std::string& name, double spacing_mm) {
  write_step(shape, dir.path() / name);
  CadTessellation t;
  t.vertex_spacing_mm = spacing_mm;
  return load_cad_mesh(dir.path() / name, t);
}

// Every vertex normal on the same side of the cylinder about y (all out, or all in).
bool one_side_of_cylinder(const Mesh& m) {
  std::size_t outward = 0;
  for (std::size_t i = 0; i < m.vertices.size(); ++i) {
    outward += m.normals[i].dot(Eigen::Vector3f(m.vertices[i].x(), 0, m.vertices[i].z()).normalized()) > 0.99f ? 1 : 0;
  }
  return outward == 0 || outward == m.vertices.size();
}

}  // namespace

TEST_CASE("CAD import: a STEP cylinder shell is tessellated onto its surface, to the spacing, one side out", "[cad]") {
  const test::TempDir dir;
  const CadTessellation t{0.05, 0.5, 4};
  const Mesh m = round_trip(cylinder_shell(), dir, "shell.step", t.vertex_spacing_mm);
  REQUIRE(m.triangles.size() > 1000);
  const auto radial = [](const Eigen::Vector3d& p) { return std::hypot(p.x(), p.z()) - kRadius; };
  for (const auto& v : m.vertices) {
    const Eigen::Vector3d p = v.cast<double>();
    REQUIRE(std::abs(radial(p)) < 1e-3);  // vertices lie on the surface (float: 0.05 um at 400 mm)
    REQUIRE(p.y() > -1e-3);
    REQUIRE(p.y() < 300 + 1e-3);
    REQUIRE(std::abs(std::atan2(p.x(), p.z())) < std::numbers::pi / 6 + 1e-6);
  }
  CHECK(largest_centroid_error(m, radial) <= t.chordal_tolerance_mm);
  CHECK(longest_edge(m) <= 2 * t.vertex_spacing_mm * 1.001);
  // The analytic area: R * angle * length.
  CHECK(mesh_area(m) == Approx(kRadius * std::numbers::pi / 3 * 300).epsilon(0.001));
  // One orientation over the sheet: every normal radial, all on the same side.
  for (std::size_t i = 0; i < m.vertices.size(); ++i) {
    REQUIRE(std::abs(m.normals[i].dot(Eigen::Vector3f(m.vertices[i].x(), 0, m.vertices[i].z()).normalized())) > 0.99f);
  }
  CHECK(one_side_of_cylinder(m));
}

TEST_CASE("CAD import: a STEP dome and a plate with a hole match their analytic surfaces", "[cad]") {
  const test::TempDir dir;
  const CadTessellation t{0.05, 0.5, 3};
  const Mesh d = round_trip(dome(), dir, "dome.stp", t.vertex_spacing_mm);
  const auto spherical = [](const Eigen::Vector3d& p) { return p.norm() - kRadius; };
  for (const auto& v : d.vertices) REQUIRE(std::abs(spherical(v.cast<double>())) < 1e-3);
  CHECK(largest_centroid_error(d, spherical) <= t.chordal_tolerance_mm);
  CHECK(longest_edge(d) <= 2 * 3 * 1.001);
  // A cap of polar angle 30 degrees: 2 pi R^2 (1 - cos 30).
  CHECK(mesh_area(d) == Approx(2 * std::numbers::pi * kRadius * kRadius * (1 - std::cos(std::numbers::pi / 6))).epsilon(0.001));
  // The pole's normal: along +z or -z, the same as at the rim's sides (one orientation).
  double up = 0;
  for (std::size_t i = 0; i < d.vertices.size(); ++i) up += d.normals[i].dot(d.vertices[i].normalized()) > 0 ? 1 : -1;
  CHECK(std::abs(up) == static_cast<double>(d.vertices.size()));

  const Mesh p = round_trip(plate_with_hole(), dir, "plate.STEP", t.vertex_spacing_mm);
  for (const auto& v : p.vertices) {
    REQUIRE(std::abs(v.z()) < 1e-4f);
    // Nothing inside the hole; its rim within the chordal tolerance.
    REQUIRE(std::hypot(v.x() - 30.0, v.y() - 10.0) > 20 - 1e-3);
  }
  // The hole's rim is a polygon inscribed in the circle: the area is larger by at
  // most the segments' (under 2/3 of perimeter x tolerance).
  const double exact = 200.0 * 120.0 - std::numbers::pi * 400;
  CHECK(mesh_area(p) >= exact - 1e-3);
  CHECK(mesh_area(p) <= exact + 2.0 / 3 * 2 * std::numbers::pi * 20 * t.chordal_tolerance_mm);
  CHECK(longest_edge(p) <= 2 * 3 * 1.001);
}

TEST_CASE("CAD import: a part written in metres is read in millimetres, and IGES reads as STEP", "[cad]") {
  const test::TempDir dir;
  write_step(cylinder_shell(), dir.path() / "metres.step", "M");
  {
    std::ifstream in(dir.path() / "metres.step");
    const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    REQUIRE(text.find(".METRE.") != std::string::npos);
    REQUIRE(text.find(".MILLI.") == std::string::npos);
  }
  CadTessellation t;
  t.vertex_spacing_mm = 5;
  const Mesh m = load_cad_mesh(dir.path() / "metres.step", t);
  for (const auto& v : m.vertices) REQUIRE(std::abs(std::hypot(v.x(), v.z()) - kRadius) < 1e-3);

  IGESControl_Controller::Init();
  IGESControl_Writer iges("MM", 0);
  REQUIRE(iges.AddShape(cylinder_shell()));
  iges.ComputeModel();
  REQUIRE(iges.Write((dir.path() / "shell.igs").string().c_str()));
  const Mesh i = load_cad_mesh(dir.path() / "shell.igs", t);
  for (const auto& v : i.vertices) REQUIRE(std::abs(std::hypot(v.x(), v.z()) - kRadius) < 1e-3);
  CHECK(mesh_area(i) == Approx(mesh_area(m)).epsilon(0.001));
}

TEST_CASE("CAD import: two faces of one sheet wound against each other come out one way", "[cad]") {
  // Two halves of the cylinder shell, the second reversed, sewn into one shell.
  const Handle(Geom_CylindricalSurface) s = new Geom_CylindricalSurface(gp_Ax3(gp_Pnt(0, 0, 0), gp_Dir(0, 1, 0), gp_Dir(0, 0, 1)), kRadius);
  const TopoDS_Face left = BRepBuilderAPI_MakeFace(s, -std::numbers::pi / 6, 0, 0, 200, 1e-7).Face();
  const TopoDS_Face right = TopoDS::Face(BRepBuilderAPI_MakeFace(s, 0, std::numbers::pi / 6, 0, 200, 1e-7).Face().Reversed());
  BRepBuilderAPI_Sewing sewing(1e-4);
  sewing.Add(left);
  sewing.Add(right);
  sewing.Perform();
  const test::TempDir dir;
  const Mesh m = round_trip(sewing.SewedShape(), dir, "two.step", 5);
  CHECK(one_side_of_cylinder(m));
  CHECK(mesh_area(m) == Approx(kRadius * std::numbers::pi / 3 * 200).epsilon(0.001));
}

TEST_CASE("CAD import: a bad or unsupported file is refused, naming the file and what is wrong", "[cad]") {
  const test::TempDir dir;
  CHECK_THROWS_WITH(load_cad_mesh(dir.path() / "missing.step"), Catch::Contains("missing.step") && Catch::Contains("no such file"));
  const fs::path garbage = dir.write("garbage.step", "this is not ISO 10303-21\n\x01\x02\n");
  CHECK_THROWS_WITH(load_cad_mesh(garbage), Catch::Contains("garbage.step") && Catch::Contains("STEP"));
  CHECK_THROWS_WITH(load_cad_mesh(dir.write("part.sat", "ACIS")), Catch::Contains("'.sat'"));
  // A well-formed file whose only root is a point: nothing to inspect.
  const fs::path points = dir.write("point.step",
      "ISO-10303-21;\nHEADER;\nFILE_DESCRIPTION((''),'2;1');\nFILE_NAME('point','',(''),(''),'','','');\n"
      "FILE_SCHEMA(('AUTOMOTIVE_DESIGN'));\nENDSEC;\nDATA;\n#1=CARTESIAN_POINT('',(0.,0.,0.));\nENDSEC;\nEND-ISO-10303-21;\n");
  CHECK_THROWS_WITH(load_cad_mesh(points), Catch::Contains("point.step"));
  // A face whose surface reference names an entity that is not there.
  write_step(cylinder_shell(), dir.path() / "good.step");
  std::ifstream in(dir.path() / "good.step");
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const auto at = text.find("CYLINDRICAL_SURFACE");
  REQUIRE(at != std::string::npos);
  const auto line = text.rfind('#', at);
  const auto eq = text.find('=', line);
  std::string label = text.substr(line, eq - line);
  while (!label.empty() && label.back() == ' ') label.pop_back();
  // Every reference to the surface now points at a missing entity.
  std::string broken;
  for (std::size_t i = 0; i < text.size();) {
    if (text.compare(i, label.size(), label) == 0 && i != line && !std::isdigit(static_cast<unsigned char>(text[i + label.size()]))) {
      broken += "#999999";
      i += label.size();
    } else {
      broken += text[i++];
    }
  }
  REQUIRE(broken.find("#999999") != std::string::npos);
  CHECK_THROWS_WITH(load_cad_mesh(dir.write("broken.step", broken)),
                    Catch::Contains("broken.step") && Catch::Contains("Unresolved Reference") && Catch::Contains("ADVANCED_FACE"));
}
