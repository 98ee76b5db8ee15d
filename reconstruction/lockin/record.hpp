#pragma once

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

// A recorded frame sequence, the format the daemon keeps raw lock-in frames in and
// thermocell-recon reads back:
//   NAME.csv   line 1: "# thermocell-record-v1 width=W height=H data=raw|tiff"
//              line 2: "frame_id,time_s"; then one line per frame, in order
//   NAME.raw   the frames back to back, row-major little-endian Mono16 (data=raw), or
//   NAME.tiff  one 16-bit page per frame (data=tiff)
// time_s is on the clock of the lamps' phase reference.
namespace thermocell {

struct RecordedFrame {
  std::uint64_t id = 0;
  double time_s = 0;
  std::vector<std::uint16_t> pixels;
};

class RecordWriter {
 public:
  // Writes NAME.csv and NAME.raw next to `prefix` (NAME without extension).
  RecordWriter(const std::filesystem::path& prefix, int width, int height);
  void write(const std::uint16_t* pixels, std::size_t stride_px, std::uint64_t id, double time_s);
  void close();  // flushes; throws std::runtime_error if the disk refused

 private:
  int width_;
  int height_;
  std::ofstream csv_;
  std::ofstream raw_;
};

class RecordReader {
 public:
  // `csv`: NAME.csv. Throws std::runtime_error naming the file and line on bad input.
  explicit RecordReader(const std::filesystem::path& csv);
  int width() const { return width_; }
  int height() const { return height_; }
  std::size_t frame_count() const { return ids_.size(); }
  // The next frame, or false at the end.
  bool next(RecordedFrame& frame);

 private:
  std::filesystem::path csv_;
  std::filesystem::path data_;
  bool tiff_ = false;
  int width_ = 0;
  int height_ = 0;
  std::vector<std::uint64_t> ids_;
  std::vector<double> times_;
  std::size_t next_ = 0;
  std::ifstream raw_;
};

}  // namespace thermocell
