#include <catch2/catch.hpp>

#include <stdexcept>

#include "protocols/projector_dialect.hpp"

using namespace thermocell::projector;

TEST_CASE("Projector dialect: templates are filled, replies classified", "[projector]") {
  CHECK(format_command("CIRCLE {x} {y} {z} {size}", {{"x", 12.3456}, {"y", -4}, {"z", 0.0004}, {"size", 2}}) ==
        "CIRCLE 12.346 -4.000 0.000 2.000");
  CHECK(format_command("POLY {n}", {{"n", 7}}) == "POLY 7");
  CHECK_THROWS_WITH(format_command("BLANK {power}", {{"x", 0}}), "unknown placeholder {power} in 'BLANK {power}'");
  CHECK_THROWS_AS(format_command("CIRCLE {x", {{"x", 0}}), std::invalid_argument);

  const Dialect d;
  const ReplyParser parser(d);
  CHECK(parser.parse("OK").kind == Reply::Kind::Ok);
  const Reply align = parser.parse("OK ALIGN 0.215");
  CHECK(align.kind == Reply::Kind::Alignment);
  CHECK(align.residual_mm == 0.215);
  const Reply err = parser.parse("ERR 3 not aligned");
  CHECK(err.kind == Reply::Kind::Error);
  CHECK(err.code == 3);
  CHECK(err.text == "not aligned");
  CHECK(parser.parse("HELLO").kind == Reply::Kind::Unknown);
  Dialect broken;
  broken.error = "^ERR ([0-9]+";
  CHECK_THROWS_AS(ReplyParser(broken), std::invalid_argument);
}
