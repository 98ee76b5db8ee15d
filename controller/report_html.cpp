#include "controller/report_html.hpp"

#include <opencv2/imgproc.hpp>

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <functional>
#include <fstream>
#include <sstream>
#include <thread>
#include <vector>

#include "core/durable_file.hpp"
#include "core/logging.hpp"
#include "reconstruction/camera/camera.hpp"
#include "reconstruction/pipeline/field_io.hpp"
#include "reconstruction/model/image_png.hpp"

extern char** environ;

namespace thermocell::controller {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

std::string escape(const std::string& text) {
  std::string out;
  out.reserve(text.size());
  for (const char c : text) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

std::string base64(const std::string& bytes) {
  static constexpr char kDigits[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  std::size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    const auto n = (static_cast<unsigned char>(bytes[i]) << 16) | (static_cast<unsigned char>(bytes[i + 1]) << 8) |
                   static_cast<unsigned char>(bytes[i + 2]);
    for (int shift : {18, 12, 6, 0}) out += kDigits[(n >> shift) & 63];
  }
  if (i < bytes.size()) {
    const bool two = i + 1 < bytes.size();
    const auto n = (static_cast<unsigned char>(bytes[i]) << 16) | (two ? static_cast<unsigned char>(bytes[i + 1]) << 8 : 0);
    out += kDigits[(n >> 18) & 63];
    out += kDigits[(n >> 12) & 63];
    out += two ? kDigits[(n >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

std::string read_file(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) return {};
  return {std::istreambuf_iterator<char>(in), {}};
}

std::string png_uri(const std::string& png) { return "data:image/png;base64," + base64(png); }

// A number for the page: fixed digits, or a dash for what is not there.
std::string num(const json& value, int digits) {
  if (!value.is_number()) return "&ndash;";
  std::ostringstream s;
  s.precision(digits);
  s << std::fixed << value.get<double>();
  return s.str();
}

std::string text_of(const json& value) {
  if (value.is_string()) return escape(value.get<std::string>());
  if (value.is_null()) return "&ndash;";
  return escape(value.dump(-1, ' ', false, json::error_handler_t::replace));
}

const json& at(const json& object, const char* key) {
  static const json null;
  return object.is_object() && object.contains(key) ? object[key] : null;
}

// The job's date from its id (YYYYMMDDTHHMMSSZ-plan), in ISO 8601.
std::string job_date(const std::string& id) {
  if (id.size() < 16 || id[8] != 'T' || id[15] != 'Z') return "&ndash;";
  return id.substr(0, 4) + "-" + id.substr(4, 2) + "-" + id.substr(6, 2) + " " + id.substr(9, 2) + ":" + id.substr(11, 2) +
         ":" + id.substr(13, 2) + " UTC";
}

// The amplitude and phase around a defect, from the field it was seen in, at the
// frequency of its depth layer: two PNGs, or why there are none.
struct Crops {
  std::string amplitude, phase, field, problem;
};

Crops defect_crops(const json& defect, const json& layers, const fs::path& job_dir) {
  Crops crops;
  const json& fields = at(defect, "fields");
  if (!fields.is_array() || fields.empty()) return {{}, {}, {}, "no source field"};
  const int field_id = fields[0].get<int>();
  crops.field = std::to_string(field_id);
  try {
    const FieldData field = read_field(job_dir / "fields" / std::to_string(field_id));
    double frequency = 0;
    for (const json& l : layers) {
      if (std::abs(l.value("depth_mm", -1.0) - defect.value("depth_mm", 0.0)) < 1e-6) frequency = l.value("frequency_hz", 0.0);
    }
    const LayerImages* images = nullptr;
    for (const LayerImages& l : field.layers) {
      if (std::abs(l.frequency_hz - frequency) < 1e-9) images = &l;
    }
    if (images == nullptr) return {{}, {}, crops.field, "the field has no images at the defect's frequency"};
    const json& c = at(defect, "centroid_mm");
    const Eigen::Vector3d in_cam = field.camera.cam_from_part * Eigen::Vector3d(c[0].get<double>(), c[1].get<double>(), c[2].get<double>());
    if (in_cam.z() <= 0) return {{}, {}, crops.field, "the defect is behind the field's camera"};
    const Eigen::Vector2d pixel = project(field.camera.intrinsics, in_cam);
    const double px_per_mm = field.camera.intrinsics.fx / in_cam.z();
    const double diameter_px = defect.value("equivalent_diameter_mm", 10.0) * px_per_mm;
    const int half = static_cast<int>(std::clamp(1.5 * diameter_px, 24.0, 200.0));
    const cv::Rect wanted(static_cast<int>(std::lround(pixel.x())) - half, static_cast<int>(std::lround(pixel.y())) - half, 2 * half,
                          2 * half);
    const cv::Rect box = wanted & cv::Rect(0, 0, images->amplitude.cols, images->amplitude.rows);
    if (box.area() == 0) return {{}, {}, crops.field, "the defect lies outside the field's image"};
    const auto picture = [&](const cv::Mat& crop, const ColorMap& map) {
      cv::Mat bgr = color_image(crop, map);
      const double zoom = 240.0 / std::max(bgr.cols, bgr.rows);
      cv::resize(bgr, bgr, {}, zoom, zoom, cv::INTER_NEAREST);
      // The defect's equivalent circle, where the centroid falls in the crop.
      const cv::Point centre(static_cast<int>((pixel.x() - box.x) * zoom), static_cast<int>((pixel.y() - box.y) * zoom));
      cv::circle(bgr, centre, static_cast<int>(diameter_px / 2 * zoom), cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
      return png_bytes(bgr);
    };
    const cv::Mat amplitude = images->amplitude(box).clone();
    crops.amplitude = picture(amplitude, percentile_colors(amplitude));
    cv::Mat phase = images->phase(box).clone();
    const ColorMap phase_map = centred_phase_colors(phase);
    crops.phase = picture(phase, phase_map);
  } catch (const std::exception& e) {
    crops.problem = e.what();
  }
  return crops;
}

constexpr const char* kStyle = R"(
body { font-family: "DejaVu Sans", sans-serif; font-size: 10pt; color: #111; margin: 1.5em; }
h1 { font-size: 16pt; margin: 0 0 0.3em; }
h2 { font-size: 12pt; border-bottom: 1px solid #888; margin: 1.2em 0 0.4em; break-after: avoid; }
table { border-collapse: collapse; margin: 0.3em 0; }
td, th { border: 1px solid #bbb; padding: 0.15em 0.4em; text-align: left; vertical-align: top; }
th { background: #eee; }
td.n { text-align: right; font-variant-numeric: tabular-nums; }
.facts td:first-child { font-weight: bold; background: #f4f4f4; }
figure { display: inline-block; margin: 0.3em 0.6em 0.3em 0; break-inside: avoid; }
figure img { display: block; border: 1px solid #999; }
figcaption { font-size: 8.5pt; }
.overview img { width: 100%; max-width: 900px; }
.defect { break-inside: avoid; margin-bottom: 0.5em; }
.defect img { width: 170px; }  /* two or three defects to a printed page */
.bar { display: inline-block; width: 180px; height: 10px; vertical-align: middle; border: 1px solid #999;
  background: linear-gradient(to right, rgb(33,102,172), rgb(247,247,247), rgb(178,24,43)); }
.note { color: #555; font-size: 8.5pt; }
.pod-curves img.pod { width: 48%; max-width: 400px; margin: 0.2em; border: 1px solid #999; break-inside: avoid; }
#view3d { width: 100%; height: 520px; border: 1px solid #999; background: #dde3e8; }
.signatures td { height: 3.2em; width: 14em; }
@page { size: A4; margin: 16mm 14mm 18mm 14mm;
  @bottom-left { content: "thermocell inspection report " attr(data-job); font-size: 8pt; }
  @bottom-right { content: "page " counter(page) " of " counter(pages); font-size: 8pt; } }
@media print { body { margin: 0; } .screen-only { display: none; } }
)";

void section_facts(std::ostringstream& h, const json& report, const std::string& job_id) {
  const json& plan = at(report, "plan");
  const json& setup = at(report, "setup");
  const json& part = at(plan, "part");
  h << "<table class=\"facts\">\n";
  const auto row = [&](const char* name, const std::string& value) { h << "<tr><td>" << name << "</td><td>" << value << "</td></tr>\n"; };
  const std::string part_file = at(part, "file").is_string() ? part["file"].get<std::string>() : "";
  row("Part", part_file.empty() ? text_of(at(part, "kind")) : escape(part_file) + " (" + text_of(at(part, "kind")) + ")");
  row("Plan", text_of(at(plan, "name")) + ", " + text_of(at(plan, "fields")) + " fields");
  row("Job", escape(job_id));
  row("Date", job_date(job_id));
  row("Cell", text_of(at(setup, "cell")) + " (" + text_of(at(setup, "cell_file")) + ")");
  row("Software", text_of(at(setup, "daemon")));
  const json& coverage = at(report, "coverage");
  row("Coverage", num(coverage.is_object() ? json(100 * coverage.value("seen_fraction", 0.0)) : json(), 1) + " % of the part's area measured");
  row("Defects", std::to_string(at(report, "defects").size()));
  h << "</table>\n";
}

void section_defects(std::ostringstream& h, const json& report, const fs::path& job_dir) {
  const json& defects = at(report, "defects");
  h << "<h2>Defects</h2>\n";
  if (defects.empty()) {
    h << "<p>No defect found above the thresholds of the layers (see Detectability).</p>\n";
    return;
  }
  h << "<table id=\"defect-table\"><tr><th>ID</th><th>x mm</th><th>y mm</th><th>z mm</th><th>&Oslash; mm</th><th>area mm&sup2;</th>"
       "<th>depth mm</th><th>kind</th><th>contrast deg</th><th>fields</th></tr>\n";
  for (const json& d : defects) {
    const json& c = at(d, "centroid_mm");
    const json& estimate = at(d, "depth_estimate");
    std::string depth = "layer " + num(at(d, "depth_mm"), 2) + " (" + text_of(at(d, "depth_class")) + ")";
    std::string kind = "&ndash;";
    if (estimate.is_object() && estimate.contains("depth_mm")) {
      depth = num(estimate["depth_mm"], 2) + " &plusmn; " + num(at(estimate, "uncertainty_mm"), 2);
      if (!estimate.value("wide_enough", true)) {
        depth += " <span class=\"note\">a guess: narrower than " + num(at(at(report, "claims"), "depth_min_diameter_to_depth"), 0) +
                 " depths</span>";
      } else if (!estimate.value("constrained", false)) {
        depth += " <span class=\"note\">a guess: under 5 sigma at two frequencies</span>";
      }
      kind = text_of(at(estimate, "kind"));
    }
    std::string fields;
    for (const json& f : at(d, "fields")) fields += (fields.empty() ? "" : " ") + f.dump();
    h << "<tr><td>D" << d.value("id", 0) << "</td><td class=\"n\">" << num(c[0], 1) << "</td><td class=\"n\">" << num(c[1], 1)
      << "</td><td class=\"n\">" << num(c[2], 1) << "</td><td class=\"n\">" << num(at(d, "equivalent_diameter_mm"), 1)
      << "</td><td class=\"n\">" << num(at(d, "area_mm2"), 0) << "</td><td>" << depth << "</td><td>" << kind
      << "</td><td class=\"n\">" << num(json(at(d, "phase_contrast_rad").is_number() ? d["phase_contrast_rad"].get<double>() * 180 / M_PI : NAN), 2)
      << "</td><td>" << fields << "</td></tr>\n";
  }
  h << "</table>\n<p class=\"note\">Location: the contrast-weighted centroid on the part's surface, in part coordinates. "
       "Depth: inverted from the phase contrast at the plan's frequencies by the layered thermal-wave model with the heat "
       "flow round the defect's edge, with its uncertainty; where it could not be, the depth of the shallowest layer "
       "showing the defect.</p>\n";
  for (const json& d : defects) {
    const Crops crops = defect_crops(d, at(report, "layers"), job_dir);
    h << "<div class=\"defect\"><b>D" << d.value("id", 0) << "</b> ";
    if (!crops.problem.empty()) {
      h << "<span class=\"note\">no crop: " << escape(crops.problem) << "</span></div>\n";
      continue;
    }
    h << "<span class=\"note\">field " << crops.field << ", at its depth layer's frequency; the circle is its equivalent diameter</span><br>"
      << "<figure><img alt=\"amplitude\" src=\"" << png_uri(crops.amplitude) << "\"><figcaption>amplitude</figcaption></figure>"
      << "<figure><img alt=\"phase\" src=\"" << png_uri(crops.phase) << "\"><figcaption>phase against the crop's median</figcaption></figure></div>\n";
  }
}

void section_model(std::ostringstream& h, const json& report, const fs::path& job_dir, const fs::path& three_js) {
  h << "<h2>Model</h2>\n";
  for (const json& l : at(report, "layers")) {
    std::ostringstream depth;
    depth.precision(2);
    depth << std::fixed << l.value("depth_mm", 0.0);
    const std::string png = read_file(job_dir / "model" / ("overview_" + depth.str() + "mm.png"));
    const json& map = at(l, "colour_map");
    h << "<figure class=\"overview\">";
    if (!png.empty()) h << "<img alt=\"layer at " << depth.str() << " mm\" src=\"" << png_uri(png) << "\">";
    h << "<figcaption>Layer at " << depth.str() << " mm depth (" << num(at(l, "frequency_hz"), 2) << " Hz): phase contrast "
      << num(at(map, "min"), 2) << " deg <span class=\"bar\"></span> +" << num(at(map, "max"), 2)
      << " deg; noise " << num(at(map, "noise_deg"), 2) << " deg; step across field borders " << num(at(map, "seam_step_deg"), 2)
      << " deg against " << num(at(map, "neighbour_step_deg"), 2) << " deg between neighbours of one field; grey: not measured"
      << "</figcaption></figure>\n";
  }
  const std::string glb = read_file(job_dir / "model" / "model.glb");
  const std::string three = read_file(three_js / "three.min.js");
  const std::string loader = read_file(three_js / "examples/js/loaders/GLTFLoader.js");
  const std::string controls = read_file(three_js / "examples/js/controls/OrbitControls.js");
  h << "<div class=\"screen-only\">\n";
  if (glb.empty() || glb.size() > kMaxEmbeddedModelBytes || three.empty() || loader.empty() || controls.empty()) {
    h << "<p class=\"note\">No 3D view in this file: "
      << (glb.empty() ? "the job has no model.glb" : glb.size() > kMaxEmbeddedModelBytes ? "the model is too large to embed; open model/model.glb" : "three.js (Debian's libjs-three) was not installed when it was written")
      << ".</p></div>\n";
    return;
  }
  const auto inline_script = [&](const std::string& code) {
    std::string safe = code;
    for (std::size_t at_ = safe.find("</script"); at_ != std::string::npos; at_ = safe.find("</script", at_)) safe.replace(at_, 2, "<\\/");
    h << "<script>" << safe << "</script>\n";
  };
  h << "<p>3D view (drag to turn, scroll to zoom), layer <select id=\"layer3d\"></select></p><div id=\"view3d\"></div>\n";
  inline_script(three);
  inline_script(loader);
  inline_script(controls);
  h << "<script>const modelGlb = \"" << base64(glb) << "\";\n" << R"(
(() => {
  if (location.search.includes("print")) return;  // the PDF keeps the overview pictures
  const bytes = Uint8Array.from(atob(modelGlb), (c) => c.charCodeAt(0));
  const box = document.getElementById("view3d");
  const renderer = new THREE.WebGLRenderer({ antialias: true });
  renderer.setSize(box.clientWidth, box.clientHeight);
  box.appendChild(renderer.domElement);
  const scene = new THREE.Scene();
  scene.background = new THREE.Color(0xdde3e8);
  const camera = new THREE.PerspectiveCamera(35, box.clientWidth / box.clientHeight, 1, 1e6);
  camera.up.set(0, 0, 1);
  const controls = new THREE.OrbitControls(camera, renderer.domElement);
  const render = () => renderer.render(scene, camera);
  controls.addEventListener("change", render);
  new THREE.GLTFLoader().parse(bytes.buffer, "", (gltf) => {
    const layers = [];
    gltf.scene.traverse((o) => {
      if (o.isMesh && o.userData.scalar !== undefined) {
        o.material = new THREE.MeshBasicMaterial({ vertexColors: THREE.VertexColors, side: THREE.DoubleSide });
        layers.push(o);
      }
    });
    layers.sort((a, b) => a.userData.depth_mm - b.userData.depth_mm);
    scene.add(gltf.scene);
    const select = document.getElementById("layer3d");
    layers.forEach((l, i) => { const o = document.createElement("option"); o.value = i; o.textContent = l.userData.depth_mm.toFixed(2) + " mm"; select.appendChild(o); });
    const show = (i) => { layers.forEach((l, k) => { l.visible = k === i; }); render(); };
    select.addEventListener("change", () => show(Number(select.value)));
    const bounds = new THREE.Box3().setFromObject(layers[0]);
    const centre = bounds.getCenter(new THREE.Vector3()), size = bounds.getSize(new THREE.Vector3()).length();
    controls.target.copy(centre);
    camera.position.set(centre.x - 0.2 * size, centre.y - 0.6 * size, centre.z + 1.1 * size);
    camera.near = size / 1000; camera.far = size * 20; camera.updateProjectionMatrix();
    controls.update();
    show(0);
  });
})();
</script>
</div>
)";
}

// The capability the plan's POD study established: a90/95 per kind and depth band,
// and the hit/miss curves an examiner reads (embedded, so the page and its PDF
// stand alone).
void section_capability(std::ostringstream& h, const json& report) {
  const json& c = at(report, "capability");
  h << "<h2>Detection capability</h2>\n";
  if (text_of(at(c, "source")) != "pod_study") {
    h << "<p><b>Not stated.</b> " << text_of(at(c, "statement")) << "</p>\n";
    return;
  }
  h << "<p>From the plan's POD study (" << text_of(at(c, "file")) << ") of " << text_of(at(c, "date")) << ", seed "
    << text_of(at(c, "seed")) << ", " << text_of(at(c, "inserts_per_kind")) << " inserts per kind on the scene "
    << text_of(at(c, "scene")) << ": " << text_of(at(c, "method")) << ". False calls "
    << num(at(c, "false_calls_per_m2"), 3) << " per m&sup2; over " << num(at(c, "sound_area_m2"), 1)
    << " m&sup2; of sound laminate.</p>\n"
    << "<table><tr><th>kind</th><th>depth mm</th><th>n</th><th>a90 mm</th><th>a90/95 mm</th><th>a90/95 mm (a&#770; vs "
       "a)</th><th></th></tr>\n";
  for (const json& b : at(c, "bands")) {
    const json& depth = at(b, "depth_mm");
    h << "<tr><td>" << text_of(at(b, "kind")) << "</td><td>"
      << num(depth.is_array() && depth.size() == 2 ? depth[0] : json(), 1) << "&ndash;"
      << num(depth.is_array() && depth.size() == 2 ? depth[1] : json(), 1) << "</td><td class=\"n\">"
      << text_of(at(b, "n")) << "</td><td class=\"n\">" << num(at(b, "a90_mm"), 2) << "</td><td class=\"n\">"
      << num(at(b, "a90_95_mm"), 2) << "</td><td class=\"n\">" << num(at(b, "ahat_a90_95_mm"), 2)
      << "</td><td class=\"note\">"
      << (at(b, "a90_95_mm").is_number()
              ? (text_of(at(b, "a90_95_method")) == "29_of_29" ? "every flaw found: a bound by 29 of 29 hits" : "")
              : text_of(at(b, "problem")))
      << "</td></tr>\n";
  }
  h << "</table>\n<div class=\"pod-curves\">\n";
  for (const json& b : at(c, "bands")) {
    for (const json& plot : at(b, "plots")) {
      const std::string file = plot.is_string() ? plot.get<std::string>() : "";
      if (file.find("_pod_hitmiss.png") == std::string::npos) continue;
      const std::string png = read_file(file);
      if (png.empty()) continue;
      h << "<img class=\"pod\" alt=\"POD curve " << escape(fs::path(file).filename().string()) << "\" src=\""
        << png_uri(png) << "\">\n";
    }
  }
  h << "</div>\n";
}

void section_detectability(std::ostringstream& h, const json& report) {
  const json& claims = at(report, "claims");
  h << "<h2>Model prediction</h2>\n<p class=\"note\">What the physics model predicts the plan can show; no capability "
       "statement "
       "(no sample, confidence bound or false-call rate).</p>\n<p>"
    << text_of(at(claims, "model")) << ". Deepest detectable depth per reference insert kind "
    << "(a wide insert, at least " << num(at(claims, "detectable_min_diameter_to_depth"), 0)
    << " times as wide as deep), and the depths where it shows:</p>\n"
       "<table><tr><th>kind</th><th>mm</th><th>shows at mm</th></tr>\n";
  const json& ranges = at(claims, "detectable_depth_ranges_mm");
  for (const auto& [kind, depth] : at(claims, "detectable_depth_mm").items()) {
    std::string shown;
    for (const json& r : at(ranges, kind.c_str())) {
      if (r.is_array() && r.size() == 2) shown += (shown.empty() ? "" : ", ") + num(r[0], 2) + "&ndash;" + num(r[1], 2);
    }
    h << "<tr><td>" << escape(kind) << "</td><td class=\"n\">" << num(depth, 2) << "</td><td>" << shown << "</td></tr>\n";
  }
  h << "</table>\n<table><tr><th>frequency Hz</th><th>defect threshold deg (5 sigma of the layer's noise)</th></tr>\n";
  for (const json& t : at(claims, "thresholds")) {
    h << "<tr><td class=\"n\">" << num(at(t, "frequency_hz"), 2) << "</td><td class=\"n\">"
      << num(json(at(t, "threshold_rad").is_number() ? t["threshold_rad"].get<double>() * 180 / M_PI : NAN), 2) << "</td></tr>\n";
  }
  h << "</table>\n";
}

void section_accuracy(std::ostringstream& h, const json& report) {
  const json& poses = at(report, "poses");
  h << "<h2>Accuracy</h2>\n<p>PnP residual " << num(at(at(poses, "pnp_rms_px"), "mean"), 2) << " px mean, "
    << num(at(at(poses, "pnp_rms_px"), "max"), 2) << " px max; predicted pose error on the part "
    << num(at(at(poses, "pnp_est_error_mm"), "mean"), 2) << " mm mean, " << num(at(at(poses, "pnp_est_error_mm"), "max"), 2)
    << " mm max; robot against PnP " << num(at(at(poses, "robot_vs_pnp_mm"), "mean"), 2) << " mm mean.</p>\n"
    << "<table><tr><th>field</th><th>pose</th><th>spots found</th><th>PnP rms px</th><th>est. error mm</th><th>95 % mm</th>"
       "<th>robot vs PnP mm</th><th>measured s</th></tr>\n";
  for (const json& f : at(report, "fields")) {
    const json& pnp = at(f, "pnp");
    h << "<tr><td>" << f.value("field", 0) << "</td><td>" << text_of(at(f, "pose_method")) << "</td><td>" << text_of(at(f, "spots_found"))
      << " / " << text_of(at(f, "spots")) << "</td><td class=\"n\">" << num(at(pnp, "rms_px"), 2) << "</td><td class=\"n\">"
      << num(at(pnp, "est_error_mm"), 2) << "</td><td class=\"n\">" << num(at(f, "predicted_error_95_mm"), 2) << "</td><td class=\"n\">"
      << num(at(at(f, "robot_vs_pnp"), "mean_mm"), 2) << "</td><td class=\"n\">" << num(at(f, "measured_s"), 0) << "</td></tr>\n";
  }
  h << "</table>\n";
}

void section_settings(std::ostringstream& h, const json& report) {
  const json& plan = at(report, "plan");
  h << "<h2>Settings</h2>\n<table class=\"facts\">\n"
    << "<tr><td>Pose method</td><td>" << text_of(at(plan, "pose_method")) << "</td></tr>\n"
    << "<tr><td>Field order</td><td>" << text_of(at(report, "order")) << "</td></tr>\n"
    << "<tr><td>Material</td><td>" << text_of(at(plan, "material")) << ", diffusivity " << num(at(plan, "diffusivity_mm2_s"), 3)
    << " mm&sup2;/s, thickness " << num(at(plan, "thickness_mm"), 2) << " mm (0: taken as thick)</td></tr>\n"
    << "<tr><td>Excitation</td><td>" << num(at(at(plan, "excitation"), "offset_pct"), 1) << " % &plusmn; "
    << num(at(at(plan, "excitation"), "amplitude_pct"), 1) << " % of lamp power</td></tr>\n</table>\n"
    << "<table><tr><th>lock-in Hz</th><th>transient periods</th><th>measured periods</th><th>frames/s</th><th>layer depth mm</th></tr>\n";
  const json& layers = at(report, "layers");
  for (const json& step : at(plan, "lockin")) {
    std::string depth = "&ndash;";
    for (const json& l : layers) {
      if (std::abs(l.value("frequency_hz", -1.0) - step.value("frequency_hz", 0.0)) < 1e-9) depth = num(at(l, "depth_mm"), 2);
    }
    h << "<tr><td class=\"n\">" << num(at(step, "frequency_hz"), 3) << "</td><td class=\"n\">" << text_of(at(step, "transient_periods"))
      << "</td><td class=\"n\">" << text_of(at(step, "measurement_periods")) << "</td><td class=\"n\">" << num(at(step, "frame_rate_hz"), 1)
      << "</td><td class=\"n\">" << depth << "</td></tr>\n";
  }
  h << "</table>\n";
}

void section_devices(std::ostringstream& h, const json& report) {
  const json& setup = at(report, "setup");
  const json& devices = at(setup, "devices");
  const json& stats = at(report, "devices");
  h << "<h2>Devices and calibration</h2>\n<table><tr><th>device</th><th>mode</th><th>address</th><th>identity and files</th></tr>\n";
  const auto row = [&](const std::string& name, const json& d, const std::string& address, const std::string& identity) {
    h << "<tr><td>" << escape(name) << "</td><td>" << text_of(at(d, "mode")) << "</td><td>" << address << "</td><td>" << identity << "</td></tr>\n";
  };
  const json& robot = at(devices, "robot");
  row("robot (KUKA EKI / RSI)", robot, text_of(at(robot, "eki")) + " / " + text_of(at(robot, "rsi")),
      "RSI " + text_of(at(robot, "rsi_cycle_ms")) + " ms, " + text_of(at(robot, "rsi_sensor_type")));
  const json& camera = at(devices, "camera");
  std::string features;
  for (const auto& [k, v] : at(camera, "features").items()) features += escape(k) + " " + text_of(v) + "; ";
  row("IR camera (GigE Vision)", camera, text_of(at(camera, "device")), features);
  const json& lamps = at(devices, "lamps");
  row("lamps (Modbus TCP)", lamps, text_of(at(lamps, "endpoint")), text_of(at(lamps, "profile")) + ", " + text_of(at(lamps, "register_map_file")));
  for (const json& p : at(devices, "projectors")) {
    row("projector " + p.value("name", std::string()), p, text_of(at(p, "endpoint")), text_of(at(p, "dialect_file")));
  }
  row("PLC (Modbus TCP server)", at(devices, "plc"), text_of(at(at(devices, "plc"), "listen")), "");
  h << "</table>\n<table class=\"facts\"><tr><td>Camera intrinsics</td><td>" << text_of(at(at(setup, "calibration"), "intrinsics_file"))
    << "</td></tr><tr><td>Hand-eye</td><td>" << text_of(at(at(setup, "calibration"), "hand_eye_file")) << "</td></tr>"
    << "<tr><td>Projector alignment</td><td>residual " << num(at(at(stats, "projector"), "alignment_residual_mm"), 2) << " mm</td></tr>"
    << "<tr><td>Frames lost</td><td>" << text_of(at(stats, "frames_lost")) << "</td></tr>"
    << "<tr><td>RSI late replies</td><td>" << text_of(at(at(stats, "robot"), "rsi_late_replies")) << "</td></tr></table>\n";
}

void section_history(std::ostringstream& h, const json& report) {
  const json& timings = at(report, "timings");
  h << "<h2>Timings</h2>\n<p>Wall time " << num(at(timings, "wall_s"), 0) << " s; measurement " << num(at(timings, "measurement_s"), 0)
    << " s (job clock); per field " << num(at(at(timings, "field_s"), "median"), 0) << " s median; model build "
    << num(at(timings, "model_build_s"), 1) << " s.</p>\n<h2>Fields measured again</h2>\n";
  const json& again = at(report, "remeasured");
  if (!again.is_array() || again.empty()) {
    h << "<p>None: every field was measured once.</p>\n";
    return;
  }
  h << "<table><tr><th>field</th><th>why the measurement did not count</th></tr>\n";
  for (const json& r : again) h << "<tr><td>" << text_of(at(r, "field")) << "</td><td>" << text_of(at(r, "reason")) << "</td></tr>\n";
  h << "</table>\n";
}

void section_truth(std::ostringstream& h, const json& report) {
  const json& truth = at(report, "truth");
  if (!truth.is_object()) return;
  h << "<h2>Dry run: against the simulator's truth</h2>\n<p>This job ran against simulated devices (scene "
    << text_of(at(truth, "scene")) << "). Planted defects found " << text_of(at(truth, "planted_found")) << " of "
    << text_of(at(truth, "planted_expected")) << " within their detectable depth; false positives "
    << at(truth, "false_positives").size() << "; localisation error " << num(at(at(truth, "localisation_error_mm"), "mean"), 2)
    << " mm mean, " << num(at(at(truth, "localisation_error_mm"), "max"), 2) << " mm max.</p>\n";
}

}  // namespace

std::string report_html(const json& report, const fs::path& job_dir, const fs::path& three_js) {
  const std::string job_id = job_dir.filename().string();
  std::ostringstream h;
  h << "<!doctype html>\n<html lang=\"en\" data-job=\"" << escape(job_id) << "\">\n<head><meta charset=\"utf-8\">\n<title>Inspection report "
    << escape(job_id) << "</title>\n<style>" << kStyle << "</style></head>\n<body>\n"
    << "<h1>Thermographic inspection report</h1>\n<p class=\"note\">Active lock-in thermography, field by field, mapped onto the "
       "part's 3D model (thermocell).</p>\n";
  section_facts(h, report, job_id);
  section_defects(h, report, job_dir);
  section_model(h, report, job_dir, three_js);
  h << "<h2>Coverage</h2>\n<p>" << num(json(100 * at(report, "coverage").value("seen_fraction", 0.0)), 1) << " % of "
    << num(at(at(report, "coverage"), "area_mm2"), 0) << " mm&sup2; measured; " << text_of(at(at(report, "coverage"), "unseen_vertices"))
    << " of " << text_of(at(at(report, "coverage"), "vertices")) << " mesh vertices seen by no field (grey in the pictures).</p>\n";
  section_capability(h, report);
  section_detectability(h, report);
  section_accuracy(h, report);
  section_settings(h, report);
  section_devices(h, report);
  section_history(h, report);
  section_truth(h, report);
  h << "<h2>Signatures</h2>\n<table class=\"signatures\"><tr><th></th><th>name</th><th>date</th><th>signature</th></tr>\n"
       "<tr><td>Examiner</td><td></td><td></td><td></td></tr>\n<tr><td>Approver</td><td></td><td></td><td></td></tr></table>\n"
       "</body>\n</html>\n";
  return h.str();
}

fs::path write_report_html(const json& report, const fs::path& job_dir, const fs::path& three_js) {
  const fs::path file = job_dir / "report.html";
  write_atomically(file, report_html(report, job_dir, three_js));
  return file;
}

std::optional<std::string> print_report_pdf(const fs::path& html, const fs::path& pdf, std::chrono::seconds timeout) {
  if (::access(kChromium, X_OK) != 0) return std::string("no ") + kChromium + " (Debian package chromium)";
  std::error_code ec;
  const fs::path profile = fs::temp_directory_path(ec) / ("thermocell-pdf-" + std::to_string(::getpid()) + "-" +
                                                          std::to_string(std::hash<std::string>{}(html.string())));
  fs::create_directories(profile, ec);
  const fs::path partial = pdf.string() + ".partial";
  const std::string out_arg = "--print-to-pdf=" + partial.string();
  const std::string profile_arg = "--user-data-dir=" + profile.string();
  const std::string url = "file://" + fs::absolute(html).string() + "?print";
  // --no-sandbox: the page is the daemon's own file, read offline; a service's
  // hardening (no new privileges) commonly denies the namespaces the sandbox needs.
  std::vector<const char*> argv = {kChromium, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
                                   "--disable-background-networking", "--disable-extensions", "--no-pdf-header-footer",
                                   profile_arg.c_str(), out_arg.c_str(), url.c_str(), nullptr};
  posix_spawn_file_actions_t files;
  posix_spawn_file_actions_init(&files);
  const std::string log = (profile / "chromium.log").string();
  posix_spawn_file_actions_addopen(&files, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&files, 1, 2);
  pid_t pid = 0;
  const int spawned = ::posix_spawn(&pid, kChromium, &files, nullptr, const_cast<char* const*>(argv.data()), environ);
  posix_spawn_file_actions_destroy(&files);
  if (spawned != 0) return std::string("cannot start ") + kChromium + ": " + std::strerror(spawned);
  const auto until = std::chrono::steady_clock::now() + timeout;
  int status = 0;
  bool exited = false;
  while (std::chrono::steady_clock::now() < until) {
    if (::waitpid(pid, &status, WNOHANG) == pid) {
      exited = true;
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  std::optional<std::string> problem;
  if (!exited) {
    ::kill(pid, SIGKILL);
    ::waitpid(pid, &status, 0);
    problem = "Chromium did not print within " + std::to_string(timeout.count()) + " s";
  } else if (!WIFEXITED(status) || WEXITSTATUS(status) != 0 || !fs::exists(partial, ec) || fs::file_size(partial, ec) == 0) {
    std::string tail = read_file(log);
    if (tail.size() > 400) tail = tail.substr(tail.size() - 400);
    problem = "Chromium printed no PDF (exit " + std::to_string(WIFEXITED(status) ? WEXITSTATUS(status) : -1) + "): " + tail;
  } else {
    sync_path(partial);
    fs::rename(partial, pdf, ec);
    if (ec) problem = pdf.string() + ": " + ec.message();
    else sync_path(pdf.parent_path());
  }
  fs::remove(partial, ec);
  fs::remove_all(profile, ec);
  return problem;
}

}  // namespace thermocell::controller
