#pragma once

#include <chrono>
#include <filesystem>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

// The inspection report for people: report.html in the job's folder,
// one self-contained file (every picture and the 3D view inside it, so it opens
// offline from wherever the folder is copied), and report.pdf printed from it, to
// be signed. It holds what an examiner and an auditor ask: part, plan, job, date,
// the settings, the devices with their identities and calibration files, coverage,
// the defect table with crops of the amplitude and phase around each defect, the
// layers' overview pictures and a 3D view, the pose accuracy, timings, the fields
// measured again and why, and signature lines for the examiner and the approver.
// Everything in it comes from report.json and the job's files.
namespace thermocell::controller {

// The HTML. `three_js`: Debian's libjs-three, whose three.min.js, GLTFLoader and
// OrbitControls are put inline for the 3D view; without it (or for a model of more
// than kMaxEmbeddedModelBytes) the report says there is no 3D view and why. A crop
// that cannot be made (a field's files unreadable) says why in its place.
std::string report_html(const nlohmann::json& report, const std::filesystem::path& job_dir,
                        const std::filesystem::path& three_js);
constexpr std::size_t kMaxEmbeddedModelBytes = 64 * 1024 * 1024;

// report.html written into `job_dir` (atomically); throws StorageError naming it.
std::filesystem::path write_report_html(const nlohmann::json& report, const std::filesystem::path& job_dir,
                                        const std::filesystem::path& three_js);

// report.pdf printed from report.html by Debian's headless Chromium (its print
// styles: A4, the 3D view left out, the overview pictures kept), written under a
// temporary name and renamed. Why it was not, or nothing. Blocks up to `timeout`:
// call it on a worker.
std::optional<std::string> print_report_pdf(const std::filesystem::path& html, const std::filesystem::path& pdf,
                                            std::chrono::seconds timeout = std::chrono::seconds(120));
inline constexpr const char* kChromium = "/usr/bin/chromium";

}  // namespace thermocell::controller
