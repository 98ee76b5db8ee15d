// Frame files from outside the daemon: TIFF headers read before any page is
// decoded, and the record CSV (CRLF line ends, bounded dimensions, strict rows).
#include <catch2/catch.hpp>

#include <opencv2/imgcodecs.hpp>

#include <cstring>
#include <fstream>
#include <sstream>

#include "reconstruction/lockin/record.hpp"
#include "reconstruction/lockin/tiff_header.hpp"
#include "tests/support/temp_dir.hpp"

using namespace thermocell;
namespace fs = std::filesystem;

namespace {

// A little-endian TIFF of one directory claiming `width` x `height`, 16-bit, no pixels.
std::string forged_tiff(std::uint32_t width, std::uint32_t height) {
  std::string t = std::string("II*\0", 4) + std::string("\x08\0\0\0", 4);
  const auto u16 = [&](std::uint16_t v) { t.append(reinterpret_cast<const char*>(&v), 2); };
  const auto u32 = [&](std::uint32_t v) { t.append(reinterpret_cast<const char*>(&v), 4); };
  u16(3);
  u16(256), u16(4), u32(1), u32(width);
  u16(257), u16(4), u32(1), u32(height);
  u16(258), u16(3), u32(1), u16(16), u16(0);
  u32(0);
  return t;
}

std::string read_text(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

}  // namespace

TEST_CASE("TIFF header: what OpenCV writes is read back page by page without decoding", "[frames][tiff]") {
  test::TempDir dir;
  const fs::path single = dir.path() / "phase.tiff";
  REQUIRE(cv::imwrite(single.string(), cv::Mat(512, 640, CV_32FC1, cv::Scalar(1.5))));
  const auto pages = read_tiff_pages(single);
  REQUIRE(pages.size() == 1);
  CHECK(pages[0].width == 640);
  CHECK(pages[0].height == 512);
  CHECK(pages[0].bits_per_sample == 32);
  CHECK(pages[0].sample_format == 3);
  CHECK_NOTHROW(require_tiff_pages(single, pages, 640, 512, 32, 3));
  CHECK_THROWS_WITH(require_tiff_pages(single, pages, 320, 256, 32, 3), Catch::Contains("640x512 pixels, expected 320x256"));

  const fs::path multi = dir.path() / "frames.tiff";
  REQUIRE(cv::imwritemulti(multi.string(), std::vector<cv::Mat>(3, cv::Mat(16, 24, CV_16UC1, cv::Scalar(7)))));
  const auto frames = read_tiff_pages(multi);
  REQUIRE(frames.size() == 3);
  CHECK(frames[2].width == 24);
  CHECK(frames[2].bits_per_sample == 16);
  CHECK_THROWS_WITH(read_tiff_pages(multi, 2), Catch::Contains("more than 2 pages"));
}

TEST_CASE("TIFF header: forged and cut headers are refused naming the file and the byte", "[frames][tiff]") {
  const auto pages_of = [](const std::string& bytes) {
    std::istringstream in(bytes);
    return read_tiff_pages(in, bytes.size(), "x.tiff");
  };
  CHECK(pages_of(forged_tiff(100000, 100000))[0].width == 100000);  // read, never decoded
  CHECK_THROWS_WITH(pages_of("PK\3\4zip-file"), Catch::Contains("x.tiff: byte 0: not a TIFF"));
  CHECK_THROWS_WITH(pages_of(std::string("II+\0\x08\0\0\0", 8) + std::string(16, '\0')), Catch::Contains("BigTIFF"));
  const std::string whole = forged_tiff(8, 8);
  CHECK_THROWS_WITH(pages_of(whole.substr(0, whole.size() - 6)), Catch::Contains("past the end of the file"));
  std::string looping = whole;
  looping.replace(looping.size() - 4, 4, std::string("\x08\0\0\0", 4));  // the next directory is the first again
  CHECK_THROWS_WITH(pages_of(looping), Catch::Contains("loops back to byte 8"));
}

TEST_CASE("Record: a CSV with CRLF line ends reads like one with LF", "[frames][record]") {
  test::TempDir dir;
  {
    RecordWriter writer(dir.path() / "r", 4, 2);
    const std::uint16_t frame[8] = {1, 2, 3, 4, 5, 6, 7, 8};
    writer.write(frame, 4, 10, 0.0);
    writer.write(frame, 4, 11, 0.25);
    writer.close();
  }
  std::string crlf;
  for (const char c : read_text(dir.path() / "r.csv")) crlf += c == '\n' ? std::string("\r\n") : std::string(1, c);
  std::ofstream(dir.path() / "r.csv", std::ios::binary | std::ios::trunc) << crlf;
  RecordReader reader(dir.path() / "r.csv");
  REQUIRE(reader.frame_count() == 2);
  RecordedFrame f;
  REQUIRE(reader.next(f));
  REQUIRE(reader.next(f));
  CHECK(f.id == 11);
  CHECK(f.time_s == 0.25);
  CHECK(f.pixels[7] == 8);
}

TEST_CASE("Record: dimensions out of range, rows with trailing bytes and TIFF pages of another size are refused", "[frames][record]") {
  test::TempDir dir;
  const auto refusal = [&](const std::string& csv) {
    std::ofstream(dir.path() / "r.csv", std::ios::binary | std::ios::trunc) << csv;
    try {
      RecordReader reader(dir.path() / "r.csv");
    } catch (const std::runtime_error& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  std::ofstream(dir.path() / "r.raw", std::ios::binary) << std::string(16, '\0');
  CHECK_THAT(refusal("# thermocell-record-v1 width=99999999999 height=2 data=raw\nframe_id,time_s\n"),
             Catch::Contains("r.csv:1: width must be a whole number in [1, 16384], got '99999999999'"));
  CHECK_THAT(refusal("# thermocell-record-v1 width=4 height=2 data=raw\nframe_id,time_s\n1,0.5x\n"), Catch::Contains("r.csv:3: expected"));
  // A page claiming 100000 x 100000 pixels is refused by its header.
  std::ofstream(dir.path() / "r.tiff", std::ios::binary) << forged_tiff(100000, 100000);
  CHECK_THAT(refusal("# thermocell-record-v1 width=4 height=2 data=tiff\nframe_id,time_s\n1,0\n"),
             Catch::Contains("page 0 is 100000x100000 pixels, expected 4x2"));
}
