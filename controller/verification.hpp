#pragma once

#include <nlohmann/json.hpp>

#include <optional>
#include <string>
#include <vector>

#include "config/standard.hpp"

// A verification's verdict: a job on a certified reference standard
// (config/standard.hpp) held to its certificate. Every certified insert must be
// found, its centroid within the position tolerance of its certified centre, its
// depth within the depth tolerance; nothing else may be reported; the certificate
// must be valid on the day. The verdict names each failing insert and why.
namespace thermocell::controller {

struct InsertVerdict {
  std::string id;
  bool found = false;
  int defect = 0;  // the report's defect that matches it
  double position_error_mm = 0;
  std::optional<double> depth_mm;  // as the report estimated it
  bool pass = false;
  std::string problem;  // why it fails; empty when it passes
};

struct Verdict {
  bool pass = false;
  std::string standard;  // the certificate's id
  std::string date;      // YYYY-MM-DD the job ran
  std::vector<InsertVerdict> inserts;
  std::vector<int> false_calls;       // report defect ids that match no insert
  std::vector<std::string> problems;  // every reason it fails, in words
};

// A report's defect is an insert's when its centroid lies within the insert's
// radius plus the position tolerance, nearest first; `date` is the job's day
// (YYYY-MM-DD). Throws Error naming the member of a report that is malformed.
Verdict verify(const config::StandardCertificate& standard, const nlohmann::json& report, const std::string& date);
nlohmann::json to_json(const Verdict& verdict);

}  // namespace thermocell::controller
