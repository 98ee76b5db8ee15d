#include <catch2/catch.hpp>

#include "core/backoff.hpp"
#include "core/error.hpp"

using namespace thermocell;
using std::chrono::milliseconds;

TEST_CASE("Backoff: doubles from the first wait to the longest, and starts over after a success", "[core][backoff]") {
  Backoff b(milliseconds(100), milliseconds(500));
  CHECK(b.peek() == milliseconds(100));
  CHECK(b.next() == milliseconds(100));
  CHECK(b.next() == milliseconds(200));
  CHECK(b.next() == milliseconds(400));
  CHECK(b.next() == milliseconds(500));
  CHECK(b.next() == milliseconds(500));
  b.reset();
  CHECK(b.next() == milliseconds(100));
}

TEST_CASE("Backoff: a first wait of zero, or one longer than the longest, is refused", "[core][backoff]") {
  CHECK_THROWS_AS(Backoff(milliseconds(0), milliseconds(10)), Error);
  CHECK_THROWS_WITH(Backoff(milliseconds(20), milliseconds(10)), Catch::Contains("20 ms") && Catch::Contains("10 ms"));
}
