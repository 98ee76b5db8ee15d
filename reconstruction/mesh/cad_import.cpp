#include "reconstruction/mesh/cad_import.hpp"

#include <BRepMesh_IncrementalMesh.hxx>
#include <BRep_Tool.hxx>
#include <Geom_Surface.hxx>
#include <IFSelect_ReturnStatus.hxx>
#include <IGESControl_Reader.hxx>
#include <Interface_Check.hxx>
#include <Interface_CheckIterator.hxx>
#include <Interface_InterfaceModel.hxx>
#include <Message.hxx>
#include <Message_Messenger.hxx>
#include <Message_PrinterOStream.hxx>
#include <Poly_Triangulation.hxx>
#include <STEPControl_Reader.hxx>
#include <ShapeAnalysis_Surface.hxx>
#include <Standard_Failure.hxx>
#include <TCollection_HAsciiString.hxx>
#include <TopExp_Explorer.hxx>
#include <TopLoc_Location.hxx>
#include <TopoDS.hxx>
#include <TopoDS_Face.hxx>
#include <XSControl_WorkSession.hxx>

#include <Eigen/Geometry>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <memory>
#include <mutex>
#include <queue>
#include <stdexcept>
#include <string>
#include <unordered_map>

namespace thermocell {
namespace {

std::string lower_extension(const std::filesystem::path& file) {
  std::string ext = file.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext;
}

[[noreturn]] void fail(const std::filesystem::path& file, const std::string& what) {
  throw std::runtime_error(file.string() + ": " + what);
}

// OpenCASCADE's default messenger prints to stdout; the daemon's log is spdlog's.
void silence_occt() {
  static std::once_flag once;
  std::call_once(once, [] { Message::DefaultMessenger()->RemovePrinters(STANDARD_TYPE(Message_PrinterOStream)); });
}

// "#12 (ADVANCED_FACE): <the reader's first fail>" for the first entities that
// failed, as the reader's check list names them.
std::string failed_entities(const Handle(Interface_InterfaceModel)& model, const Interface_CheckIterator& checks) {
  std::string out;
  int listed = 0;
  for (checks.Start(); checks.More() && listed < 3; checks.Next()) {
    const Handle(Interface_Check)& check = checks.Value();
    if (check.IsNull() || check->NbFails() == 0) continue;
    std::string name = "entity " + std::to_string(checks.Number());
    if (!model.IsNull() && checks.Number() > 0 && checks.Number() <= model->NbEntities()) {
      const Handle(Standard_Transient) entity = model->Value(checks.Number());
      const Handle(TCollection_HAsciiString) label = model->StringLabel(entity);
      name = (label.IsNull() ? name : std::string(label->ToCString())) + " (" + model->TypeName(entity, Standard_False) + ")";
    } else if (checks.Number() == 0) {
      name = "the file";
    }
    out += (listed ? "; " : "") + name + ": " + check->CFail(1);
    ++listed;
  }
  return out;
}

TopoDS_Shape read_shape(const std::filesystem::path& file) {
  const std::string ext = lower_extension(file);
  std::unique_ptr<XSControl_Reader> reader;
  std::string format;
  if (ext == ".step" || ext == ".stp") {
    reader = std::make_unique<STEPControl_Reader>();
    format = "STEP";
  } else if (ext == ".iges" || ext == ".igs") {
    reader = std::make_unique<IGESControl_Reader>();
    format = "IGES";
  } else {
    fail(file, "expected a .step, .stp, .iges or .igs file, got '" + ext + "'");
  }
  std::error_code ec;
  if (!std::filesystem::is_regular_file(file, ec)) fail(file, "no such file");
  const IFSelect_ReturnStatus status = reader->ReadFile(file.string().c_str());
  const Handle(Interface_InterfaceModel) model = reader->Model();
  if (status != IFSelect_RetDone) {
    const std::string entities = model.IsNull() ? "" : failed_entities(model, reader->WS()->ModelCheckList());
    fail(file, "not a readable " + format + " file" + (entities.empty() ? "" : ": " + entities));
  }
  // An entity the reader fails (a reference to nothing, a wrong parameter) is a
  // part that may lack a surface: refused, not inspected with a hole in it.
  const std::string load_fails = failed_entities(model, reader->WS()->ModelCheckList());
  if (!load_fails.empty()) fail(file, "a " + format + " entity is malformed: " + load_fails);
  const int roots = reader->NbRootsForTransfer();
  if (roots == 0) fail(file, "holds no shape to transfer");
  std::string refused;
  for (int i = 1; i <= roots; ++i) {
    if (reader->TransferOneRoot(i)) continue;
    const Handle(Standard_Transient) root = reader->RootForTransfer(i);
    const Handle(TCollection_HAsciiString) label = model->StringLabel(root);
    if (refused.empty()) {
      refused = std::string(label.IsNull() ? "root " + std::to_string(i) : label->ToCString()) + " (" +
                model->TypeName(root, Standard_False) + ")";
    }
  }
  if (reader->NbShapes() == 0) {
    fail(file, "no " + format + " entity transfers to a shape" + (refused.empty() ? "" : ": " + refused + " is refused"));
  }
  if (!refused.empty()) {
    // A part with an entity left out would be inspected with a hole the CAD does not have.
    fail(file, refused + " does not transfer to a shape");
  }
  return reader->OneShape();
}

// The key of a triangle's edge e (from corner e to the next).
std::uint64_t side_key(const std::array<std::uint32_t, 3>& tri, std::size_t e) { return edge_key(tri[e], tri[(e + 1) % 3]); }
// Per triangle its face, and per face its surface (placed), for new vertices.
struct Tessellated {
  Mesh mesh;
  std::vector<std::uint32_t> triangle_face;
  std::vector<Handle(ShapeAnalysis_Surface)> surfaces;
};

Tessellated tessellate(const std::filesystem::path& file, const TopoDS_Shape& shape, const CadTessellation& settings) {
  BRepMesh_IncrementalMesh mesher(shape, settings.chordal_tolerance_mm, Standard_False, settings.angular_tolerance_rad,
                                  Standard_False);
  if (!mesher.IsDone()) fail(file, "OpenCASCADE could not tessellate the shape");
  Tessellated out;
  std::vector<Eigen::Vector3f> nodes;
  std::vector<std::array<std::uint32_t, 3>> triangles;
  std::uint32_t face_index = 0;
  for (TopExp_Explorer e(shape, TopAbs_FACE); e.More(); e.Next(), ++face_index) {
    const TopoDS_Face& face = TopoDS::Face(e.Current());
    TopLoc_Location location;
    const Handle(Poly_Triangulation) tri = BRep_Tool::Triangulation(face, location);
    if (tri.IsNull() || tri->NbTriangles() == 0) fail(file, "face " + std::to_string(face_index + 1) + " could not be tessellated");
    out.surfaces.push_back(new ShapeAnalysis_Surface(BRep_Tool::Surface(face)));
    const gp_Trsf placement = location.Transformation();
    const auto first = static_cast<std::uint32_t>(nodes.size());
    for (int i = 1; i <= tri->NbNodes(); ++i) {
      const gp_Pnt p = tri->Node(i).Transformed(placement);
      nodes.emplace_back(static_cast<float>(p.X()), static_cast<float>(p.Y()), static_cast<float>(p.Z()));
    }
    // A reversed face's material side is the other one: its triangles turn round.
    const bool reversed = face.Orientation() == TopAbs_REVERSED;
    for (int i = 1; i <= tri->NbTriangles(); ++i) {
      int a = 0, b = 0, c = 0;
      tri->Triangle(i).Get(a, b, c);
      if (reversed) std::swap(b, c);
      const std::array<std::uint32_t, 3> t{first + static_cast<std::uint32_t>(a - 1), first + static_cast<std::uint32_t>(b - 1),
                                           first + static_cast<std::uint32_t>(c - 1)};
      triangles.push_back(t);
      out.triangle_face.push_back(face_index);
    }
  }
  if (face_index == 0) fail(file, "holds no face (only curves or points): no surface to inspect");
  if (face_index >= (1u << 24)) fail(file, "holds more than 16 million faces");
  // Faces share their edges' nodes, and a face its seam's: welded.
  out.mesh.vertices = std::move(nodes);
  const std::vector<std::uint32_t> remap = weld_vertices(out.mesh, 1e-4f);
  std::vector<std::uint32_t> faces;
  for (std::size_t i = 0; i < triangles.size(); ++i) {
    const std::array<std::uint32_t, 3> w{remap[triangles[i][0]], remap[triangles[i][1]], remap[triangles[i][2]]};
    if (w[0] == w[1] || w[1] == w[2] || w[0] == w[2]) continue;  // collapsed by the weld (a pole, a seam)
    out.mesh.triangles.push_back(w);
    faces.push_back(out.triangle_face[i]);
  }
  out.triangle_face = std::move(faces);
  return out;
}

// Longest-edge bisection (Rivara) to the vertex spacing: each pass marks the
// longest edge of every triangle above the spacing, then, until stable, the
// longest edge of every triangle with a marked edge, so that a triangle is always
// cut through its longest edge and no sliver forms; marked edges are shared, so
// the mesh stays conforming. A midpoint goes onto the face's surface.
void refine(Tessellated& t, double spacing_mm) {
  if (!(spacing_mm > 0)) return;
  Mesh& mesh = t.mesh;
  const auto length2 = [&](std::uint32_t a, std::uint32_t b) { return (mesh.vertices[a] - mesh.vertices[b]).squaredNorm(); };
  const auto longest = [&](const std::array<std::uint32_t, 3>& tri) {
    std::size_t best = 0;
    float best_length = -1;
    for (std::size_t e = 0; e < 3; ++e) {
      const float l = length2(tri[e], tri[(e + 1) % 3]);
      if (l > best_length) {
        best_length = l;
        best = e;
      }
    }
    return std::pair{best, best_length};
  };
  // Bisection leaves edges between half the limit and the limit: a limit of twice
  // the spacing gives the mean edge of a square grid of the spacing with its
  // diagonals (1.14 times it), as dense as the parametric parts' meshes.
  const float limit2 = static_cast<float>(4 * spacing_mm * spacing_mm) * 1.0001f;
  for (int pass = 0; pass < 64; ++pass) {
    std::unordered_map<std::uint64_t, std::uint32_t> marked;  // edge -> midpoint vertex (or UINT32_MAX before it exists)
    marked.reserve(mesh.triangles.size() * 2);
    constexpr std::uint32_t kPending = 0xFFFFFFFFu;
    for (const auto& tri : mesh.triangles) {
      const auto [e, l] = longest(tri);
      if (l > limit2) marked.emplace(side_key(tri, e), kPending);
    }
    if (marked.empty()) return;
    for (bool grew = true; grew;) {
      grew = false;
      for (const auto& tri : mesh.triangles) {
        bool any = false;
        for (std::size_t e = 0; e < 3 && !any; ++e) any = marked.count(side_key(tri, e)) > 0;
        if (!any) continue;
        grew |= marked.emplace(side_key(tri, longest(tri).first), kPending).second;
      }
    }
    // Midpoints: the chord's, projected onto the surface of the first triangle's
    // face that asks for it. A projection, not a mean of (u, v): at a pole or a
    // seam one vertex has many (u, v).
    const auto midpoint = [&](std::uint32_t a, std::uint32_t b, std::uint32_t face) {
      std::uint32_t& m = marked.at(edge_key(a, b));
      if (m == kPending) {
        m = static_cast<std::uint32_t>(mesh.vertices.size());
        const Eigen::Vector3f chord = (mesh.vertices[a] + mesh.vertices[b]) / 2;
        const gp_Pnt p(chord.x(), chord.y(), chord.z());
        const gp_Pnt s = t.surfaces[face]->Value(t.surfaces[face]->ValueOfUV(p, 1e-6));
        mesh.vertices.emplace_back(static_cast<float>(s.X()), static_cast<float>(s.Y()), static_cast<float>(s.Z()));
      }
      return m;
    };
    std::vector<std::array<std::uint32_t, 3>> triangles;
    std::vector<std::uint32_t> faces;
    triangles.reserve(mesh.triangles.size() * 2);
    for (std::size_t i = 0; i < mesh.triangles.size(); ++i) {
      const auto tri = mesh.triangles[i];
      const std::uint32_t face = t.triangle_face[i];
      const auto add = [&](std::uint32_t a, std::uint32_t b, std::uint32_t c) {
        triangles.push_back({a, b, c});
        faces.push_back(face);
      };
      // Rotate so that edge 0 (v0 -> v1) is the longest, which is always marked
      // when any is.
      const std::size_t e = longest(tri).first;
      const std::uint32_t v0 = tri[e], v1 = tri[(e + 1) % 3], v2 = tri[(e + 2) % 3];
      if (!marked.count(edge_key(v0, v1))) {
        add(v0, v1, v2);
        continue;
      }
      const std::uint32_t m = midpoint(v0, v1, face);
      // Bisect through v2, then the halves through their own marked edges. Written
      // out: the corners' order decides which of two equal edges the next pass
      // halves, and so the mesh and every plan made on it.
      if (marked.count(edge_key(v1, v2))) {
        const std::uint32_t r = midpoint(v1, v2, face);
        add(m, v1, r);
        add(m, r, v2);
      } else {
        add(m, v1, v2);
      }
      if (marked.count(edge_key(v2, v0))) {
        const std::uint32_t l = midpoint(v2, v0, face);
        add(v0, m, l);
        add(m, v2, l);
      } else {
        add(v0, m, v2);
      }
    }
    mesh.triangles = std::move(triangles);
    t.triangle_face = std::move(faces);
  }
}

// Over each connected sheet (triangles sharing edges), one winding: neighbours
// must run their shared edge in opposite directions. Where the CAD faces disagree,
// the sheet keeps the winding of the larger part of its area.
void orient_consistently(Mesh& mesh) {
  std::unordered_map<std::uint64_t, std::vector<std::uint32_t>> by_edge;
  for (std::uint32_t i = 0; i < mesh.triangles.size(); ++i) {
    const auto& t = mesh.triangles[i];
    for (std::size_t e = 0; e < 3; ++e) by_edge[side_key(t, e)].push_back(i);
  }
  const auto runs = [&](std::uint32_t tri, std::uint32_t a, std::uint32_t b) {  // +1: a -> b, -1: b -> a
    const auto& t = mesh.triangles[tri];
    for (std::size_t e = 0; e < 3; ++e) {
      if (t[e] == a && t[(e + 1) % 3] == b) return 1;
      if (t[e] == b && t[(e + 1) % 3] == a) return -1;
    }
    return 0;
  };
  const auto area = [&](std::uint32_t tri) {
    const auto& t = mesh.triangles[tri];
    return 0.5 * static_cast<double>((mesh.vertices[t[1]] - mesh.vertices[t[0]]).cross(mesh.vertices[t[2]] - mesh.vertices[t[0]]).norm());
  };
  std::vector<int> flip(mesh.triangles.size(), -1);  // -1 unvisited, 0 keep, 1 turn
  for (std::uint32_t seed = 0; seed < mesh.triangles.size(); ++seed) {
    if (flip[seed] >= 0) continue;
    std::vector<std::uint32_t> sheet{seed};
    flip[seed] = 0;
    std::queue<std::uint32_t> open;
    open.push(seed);
    while (!open.empty()) {
      const std::uint32_t tri = open.front();
      open.pop();
      const auto& t = mesh.triangles[tri];
      for (std::size_t e = 0; e < 3; ++e) {
        const std::uint32_t a = t[e], b = t[(e + 1) % 3];
        const auto& around = by_edge.at(edge_key(a, b));
        if (around.size() != 2) continue;  // a border, or a non-manifold edge: no neighbour to agree with
        const std::uint32_t other = around[0] == tri ? around[1] : around[0];
        if (flip[other] >= 0) continue;
        // As wound now, the two agree when they run the edge in opposite directions.
        const bool agree = runs(tri, a, b) * runs(other, a, b) < 0;
        flip[other] = agree ? flip[tri] : 1 - flip[tri];
        sheet.push_back(other);
        open.push(other);
      }
    }
    double kept = 0, turned = 0;
    for (const std::uint32_t tri : sheet) (flip[tri] ? turned : kept) += area(tri);
    const int turn = turned > kept ? 0 : 1;  // the value of flip[] that is turned round
    for (const std::uint32_t tri : sheet) {
      if (flip[tri] == turn) std::swap(mesh.triangles[tri][1], mesh.triangles[tri][2]);
    }
  }
}

}  // namespace

bool is_cad_file(const std::filesystem::path& file) {
  const std::string ext = lower_extension(file);
  return ext == ".step" || ext == ".stp" || ext == ".iges" || ext == ".igs";
}

Mesh load_cad_mesh(const std::filesystem::path& file, const CadTessellation& tessellation) {
  if (!(tessellation.chordal_tolerance_mm > 0)) fail(file, "the chordal tolerance must be above 0 mm");
  silence_occt();
  try {
    const TopoDS_Shape shape = read_shape(file);
    Tessellated t = tessellate(file, shape, tessellation);
    refine(t, tessellation.vertex_spacing_mm);
    orient_consistently(t.mesh);
    compute_normals(t.mesh);
    return std::move(t.mesh);
  } catch (const Standard_Failure& e) {
    fail(file, std::string("OpenCASCADE failed: ") + e.GetMessageString());
  }
}

}  // namespace thermocell
