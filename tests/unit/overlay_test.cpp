#include <catch2/catch.hpp>

#include <string>

#include "reconstruction/mesh/overlay.hpp"
#include "tests/support/temp_dir.hpp"

using namespace thermocell;

namespace {

// What load_overlay says of `text` as a file named `name`, or "" when it loads.
std::string refusal(const test::TempDir& dir, const std::string& name, const std::string& text) {
  try {
    load_overlay(dir.write(name, text));
    return "";
  } catch (const std::runtime_error& e) {
    return e.what();
  }
}

}  // namespace

TEST_CASE("CAD overlays: JSON and CSV give the same lines and points", "[overlay]") {
  test::TempDir dir;
  const Overlay json = load_overlay(dir.write("frames.json", R"({"format": "thermocell-overlay-v1", "name": "frames",
      "polylines": [{"name": "frame 12", "points": [[0, 0, 0], [10, 0, 0], [10, 5.5, -1]]}],
      "points": [{"name": "weld 1", "at": [1, 2, 3]}]})"));
  const Overlay csv = load_overlay(dir.write("frames.csv", "kind,name,x,y,z\n# the frame\nline,frame 12,0,0,0\n"
                                                            "line,frame 12,10,0,0\r\nline,frame 12,10,5.5,-1\n\npoint,weld 1,1,2,3\n"));
  for (const Overlay* o : {&json, &csv}) {
    CHECK(o->name == "frames");
    REQUIRE(o->polylines.size() == 1);
    CHECK(o->polylines[0].name == "frame 12");
    REQUIRE(o->polylines[0].points.size() == 3);
    CHECK(o->polylines[0].points[2] == Eigen::Vector3d(10, 5.5, -1));
    REQUIRE(o->points.size() == 1);
    CHECK(o->points[0].name == "weld 1");
    CHECK(o->points[0].at == Eigen::Vector3d(1, 2, 3));
  }
  // A name used again after another line starts a new polyline.
  const Overlay two = load_overlay(dir.write("two.csv", "line,a,0,0,0\nline,a,1,0,0\nline,b,0,1,0\nline,b,1,1,0\n"));
  CHECK(two.polylines.size() == 2);
}

TEST_CASE("CAD overlays: a bad file is refused naming the file and the row or element", "[overlay]") {
  test::TempDir dir;
  CHECK_THAT(refusal(dir, "a.csv", "line,a,0,0,0\nline,a,1,zero,0\n"), Catch::Contains("a.csv: line 2: column 4"));
  CHECK_THAT(refusal(dir, "b.csv", "line,a,0,0,0\npoint,b,1,1\n"), Catch::Contains("b.csv: line 2: expected kind,name,x,y,z"));
  CHECK_THAT(refusal(dir, "c.csv", "line,a,0,0,0\nline,b,1,0,0\nline,b,2,0,0\n"), Catch::Contains("line 'a': a line needs at least two points"));
  CHECK_THAT(refusal(dir, "d.csv", "edge,a,0,0,0\n"), Catch::Contains("line 1: kind 'edge'"));
  CHECK_THAT(refusal(dir, "e.csv", "point,w\xff\xfe,0,0,0\n"), Catch::Contains("e.csv: line 1: the name is not valid UTF-8"));
  CHECK_THAT(refusal(dir, "f.csv", "point,w,0,0,inf\n"), Catch::Contains("column 5"));
  CHECK_THAT(refusal(dir, "g.csv", "# nothing\n"), Catch::Contains("holds no line and no point"));
  CHECK_THAT(refusal(dir, "h.json", R"({"format": "thermocell-overlay-v1", "polylines": [{"points": [[0, 0, 0], [1, 0]]}]})"),
             Catch::Contains("h.json: polylines[0].points[1]: expected [x, y, z]"));
  CHECK_THAT(refusal(dir, "i.json", R"({"format": "thermocell-overlay-v1", "points": [{"at": [0, 0, "x"]}]})"),
             Catch::Contains("points[0].at: expected finite numbers"));
  CHECK_THAT(refusal(dir, "j.json", "{\"format\": \"thermocell-overlay-v1\", \"name\": \"\xc3\x28\"}"), Catch::Contains("not valid JSON"));
  CHECK_THAT(refusal(dir, "k.json", R"({"polylines": []})"), Catch::Contains("format: expected"));
  CHECK_THAT(refusal(dir, "l.txt", "line,a,0,0,0\n"), Catch::Contains("expected a .json or .csv overlay"));
  CHECK_THAT(refusal(dir, "m.json", "[1, 2"), Catch::Contains("m.json"));
}
