#include <catch2/catch.hpp>

#include <numbers>
#include <random>

#include "reconstruction/camera/pnp.hpp"
#include "reconstruction/spots/spots.hpp"
#include "tests/support/spot_render.hpp"

using namespace thermocell;

TEST_CASE("A spot at a known sub-pixel position is found there", "[spots]") {
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> frac(0, 1);
  for (int trial = 0; trial < 20; ++trial) {
    const double u = 200 + frac(rng), v = 150 + frac(rng);
    cv::Mat background = test::noisy_background(640, 512, 1000, 0, rng);
    cv::Mat frame = background.clone();
    test::add_spot(frame, {u, v, 1.5, 1.5, 0, 500});
    const SpotDetection d = detect_spot(frame, background, {});
    REQUIRE(d.found);
    CHECK(d.spot.gaussian_fit);
    CHECK(std::abs(d.spot.pixel.x() - u) < 0.002);
    CHECK(std::abs(d.spot.pixel.y() - v) < 0.002);
    CHECK(d.spot.sigma_major_px == Approx(1.5).epsilon(0.02));
    CHECK(d.spot.amplitude == Approx(500).epsilon(0.02));
    CHECK(d.spot.ncc > 0.9);
  }
}

TEST_CASE("Elliptical spots: axes and orientation are measured", "[spots]") {
  std::mt19937_64 rng(2);
  cv::Mat background = test::noisy_background(640, 512, 1000, 1.0, rng);
  cv::Mat frame = test::noisy_background(640, 512, 1000, 1.0, rng);
  test::add_spot(frame, {321.3, 257.8, 3.0, 1.5, 0.5, 400});
  SpotOptions options;
  options.template_sigma_px = 2.0;
  const SpotDetection d = detect_spot(frame, background, options);
  REQUIRE(d.found);
  CHECK(std::abs(d.spot.pixel.x() - 321.3) < 0.05);
  CHECK(std::abs(d.spot.pixel.y() - 257.8) < 0.05);
  CHECK(d.spot.sigma_major_px == Approx(3.0).epsilon(0.05));
  CHECK(d.spot.sigma_minor_px == Approx(1.5).epsilon(0.05));
  CHECK(d.spot.angle_rad == Approx(0.5).margin(0.05));
  // The covariance says what the noise allows: sqrt(2) noise over a 400 high spot.
  CHECK(std::sqrt(d.spot.covariance(0, 0)) < 0.05);
  CHECK(std::sqrt(d.spot.covariance(0, 0)) > 0.001);
  CHECK(d.spot.peak_snr == Approx(400 / std::sqrt(2.0)).epsilon(0.15));
}

TEST_CASE("Spots are searched near their prediction, and refused with the reason", "[spots]") {
  std::mt19937_64 rng(3);
  const cv::Mat background = test::noisy_background(640, 512, 1000, 2.0, rng);

  SECTION("nothing there") {
    const cv::Mat frame = test::noisy_background(640, 512, 1000, 2.0, rng);
    const SpotDetection d = detect_spot(frame, background, {});
    CHECK_FALSE(d.found);
    CHECK(d.rejection == SpotRejection::NoSpot);
  }
  SECTION("two competing peaks: a reflection") {
    cv::Mat frame = test::noisy_background(640, 512, 1000, 2.0, rng);
    test::add_spot(frame, {300, 200, 1.5, 1.5, 0, 300});
    test::add_spot(frame, {340, 230, 1.5, 1.5, 0, 240});
    const SpotDetection d = detect_spot(frame, background, {});
    CHECK_FALSE(d.found);
    CHECK(d.rejection == SpotRejection::CompetingPeaks);
    CHECK_THAT(d.reason, Catch::Contains("(300.0, 200.0)") && Catch::Contains("(340.0, 230.0)"));
    // Told where to look, the detector takes the right one.
    SpotOptions near;
    near.predicted_px = Eigen::Vector2d(301, 199);
    near.search_radius_px = 20;
    const SpotDetection found = detect_spot(frame, background, near);
    REQUIRE(found.found);
    CHECK((found.spot.pixel - Eigen::Vector2d(300, 200)).norm() < 0.1);
  }
  SECTION("a saturated spot") {
    cv::Mat frame = test::noisy_background(640, 512, 1000, 2.0, rng);
    test::add_spot(frame, {300, 200, 1.5, 1.5, 0, 5000});
    SpotOptions options;
    options.saturation_level = 4000;
    const SpotDetection d = detect_spot(frame, background, options);
    CHECK(d.rejection == SpotRejection::Saturated);
  }
  SECTION("a spot at the border") {
    cv::Mat frame = test::noisy_background(640, 512, 1000, 2.0, rng);
    test::add_spot(frame, {3.2, 200, 1.5, 1.5, 0, 300});
    const SpotDetection d = detect_spot(frame, background, {});
    CHECK(d.rejection == SpotRejection::AtBorder);
    CHECK_THAT(d.reason, Catch::Contains("of the frame border"));
  }
  SECTION("without a background frame the region's median stands in") {
    cv::Mat frame = test::noisy_background(640, 512, 1000, 2.0, rng);
    test::add_spot(frame, {123.4, 321.6, 1.5, 1.5, 0, 300});
    const SpotDetection d = detect_spot(frame, cv::Mat(), {});
    REQUIRE(d.found);
    CHECK((d.spot.pixel - Eigen::Vector2d(123.4, 321.6)).norm() < 0.1);
  }
}

TEST_CASE("Nine spots in one frame are assigned to their reference points", "[spots]") {
  std::mt19937_64 rng(4);
  const cv::Mat background = test::noisy_background(640, 512, 1000, 2.0, rng);
  cv::Mat frame = background.clone();
  std::vector<ExpectedSpot> expected;
  std::vector<Eigen::Vector2d> truth;
  int id = 1;
  for (double v : {100.3, 250.6, 400.1}) {
    for (double u : {120.7, 320.2, 520.9}) {
      truth.emplace_back(u, v);
      test::add_spot(frame, {u, v, 1.5, 1.5, 0, 300});
      // The robot pose predicts each spot to within a few pixels.
      expected.push_back({id++, Eigen::Vector2d(u + 4, v - 3)});
    }
  }
  const auto spots = detect_spots(frame, background, expected, {}, 40);
  REQUIRE(spots.size() == 9);
  for (std::size_t i = 0; i < spots.size(); ++i) {
    CHECK(spots[i].id == static_cast<int>(i) + 1);
    REQUIRE(spots[i].detection.found);
    CHECK((spots[i].detection.spot.pixel - truth[i]).norm() < 0.1);
  }
}

TEST_CASE("A background frame taken while the part was warmer still serves", "[spots]") {
  // The part cools by 300 counts (several kelvin) between the background frame and
  // the spot frame: more than the spot's 200-count height.
  std::mt19937_64 rng(3);
  const cv::Mat background = test::noisy_background(640, 512, 2300, 2, rng);
  cv::Mat frame = test::noisy_background(640, 512, 2000, 2, rng);
  test::add_spot(frame, {310.3, 240.6, 1.5, 1.5, 0, 200});
  SpotOptions options;
  options.predicted_px = Eigen::Vector2d(305, 245);
  options.search_radius_px = 40;
  const SpotDetection d = detect_spot(frame, background, options);
  INFO(d.reason);
  REQUIRE(d.found);
  CHECK(std::abs(d.spot.pixel.x() - 310.3) < 0.1);
  CHECK(std::abs(d.spot.pixel.y() - 240.6) < 0.1);
  CHECK(d.spot.amplitude == Approx(200).epsilon(0.1));
}

TEST_CASE("Spot and PnP options refuse impossible values, naming the member", "[spots][pnp]") {
  SpotOptions spot;
  spot.template_sigma_px = 0;
  CHECK_THROWS_WITH(spot.check(), Catch::Contains("template_sigma_px"));
  spot = SpotOptions{};
  spot.min_ncc = 2;
  CHECK_THROWS_WITH(spot.check(), Catch::Contains("min_ncc"));
  CHECK_NOTHROW(SpotOptions{}.check());
  PnpOptions pnp;
  pnp.pixel_sigma_px = -1;
  CHECK_THROWS_WITH(pnp.check(), Catch::Contains("pixel_sigma_px"));
  CHECK_NOTHROW(PnpOptions{}.check());
}
