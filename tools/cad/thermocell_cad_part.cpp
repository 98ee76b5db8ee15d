// thermocell-cad-part: writes the STEP part the STEP demo inspects
// (config/parts/fuselage-window.step) with OpenCASCADE, so that the shipped file
// can be made again: the demo panel's cylinder sector (radius 2000 mm, 1000 mm of
// arc along x, 500 mm along the axis, crest at z = 0 with its normal +z) with a
// round cut-out of 120 mm, as a fuselage skin's window.
#include <BRepAlgoAPI_Cut.hxx>
#include <BRepBuilderAPI_MakeFace.hxx>
#include <BRepPrimAPI_MakeCylinder.hxx>
#include <Geom_CylindricalSurface.hxx>
#include <Interface_Static.hxx>
#include <STEPControl_Controller.hxx>
#include <STEPControl_Writer.hxx>
#include <gp_Ax2.hxx>
#include <gp_Ax3.hxx>

#include <CLI/CLI.hpp>
#include <iostream>

int main(int argc, char** argv) {
  CLI::App app{"thermocell-cad-part: write the STEP demo's part (a cylinder sector with a window)"};
  std::string out_file;
  double radius_mm = 2000, arc_mm = 1000, width_mm = 500, window_x = -220, window_y = 120, window_radius = 60;
  app.add_option("-o,--out", out_file, "STEP file to write")->required();
  app.add_option("--radius-mm", radius_mm, "cylinder radius")->check(CLI::PositiveNumber);
  app.add_option("--window-radius-mm", window_radius, "radius of the cut-out")->check(CLI::PositiveNumber);
  CLI11_PARSE(app, argc, argv);

  // Axis along y through (0, 0, -R); u = 0 on the crest, x = R sin u.
  const Handle(Geom_CylindricalSurface) surface =
      new Geom_CylindricalSurface(gp_Ax3(gp_Pnt(0, 0, -radius_mm), gp_Dir(0, 1, 0), gp_Dir(0, 0, 1)), radius_mm);
  const double half_angle = arc_mm / 2 / radius_mm;
  const TopoDS_Face panel = BRepBuilderAPI_MakeFace(surface, -half_angle, half_angle, -width_mm / 2, width_mm / 2, 1e-7).Face();
  const TopoDS_Shape window =
      BRepPrimAPI_MakeCylinder(gp_Ax2(gp_Pnt(window_x, window_y, -200), gp_Dir(0, 0, 1)), window_radius, 400).Shape();
  BRepAlgoAPI_Cut cut(panel, window);
  if (!cut.IsDone()) {
    std::cerr << "thermocell-cad-part: the cut-out failed\n";
    return 1;
  }
  STEPControl_Controller::Init();  // registers the writer's parameters set below
  Interface_Static::SetCVal("write.step.unit", "MM");
  Interface_Static::SetCVal("write.step.schema", "AP214IS");
  STEPControl_Writer writer;
  if (writer.Transfer(cut.Shape(), STEPControl_AsIs) != IFSelect_RetDone ||
      writer.Write(out_file.c_str()) != IFSelect_RetDone) {
    std::cerr << "thermocell-cad-part: could not write " << out_file << "\n";
    return 1;
  }
  return 0;
}
