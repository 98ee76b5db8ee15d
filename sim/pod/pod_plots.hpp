#pragma once

#include <opencv2/core.hpp>

#include <string>
#include <vector>

#include "reconstruction/pod/pod_analysis.hpp"

// The two plots of a POD band an examiner reads (MIL-HDBK-1823A figures 9 and 10
// and 22): the POD curve with its 95 % lower bound, a90 and a90/95 marked, over the
// hits (at 1) and misses (at 0); and â against a on log axes with the fitted line,
// the decision threshold and the censoring limits. 8-bit BGR images.
namespace thermocell::sim {

cv::Mat plot_pod_curve(const pod::PodFit& fit, const std::vector<pod::Observation>& data, const std::string& title);
cv::Mat plot_ahat_vs_a(const pod::PodFit& fit, const std::vector<pod::Observation>& data, const pod::AhatLimits& limits,
                       const std::string& title);

}  // namespace thermocell::sim
