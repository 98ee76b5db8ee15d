#include "reconstruction/lockin/record.hpp"

#include "reconstruction/lockin/tiff_header.hpp"

#include <bit>
#include <charconv>
#include <cmath>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <stdexcept>

namespace thermocell {
namespace fs = std::filesystem;

namespace {

constexpr const char* kMagic = "# thermocell-record-v1";
// The largest IR sensors are 1280 x 1024; a header beyond this is corrupt.
constexpr int kMaxDimension = 16384;

// Mono16 is little-endian on the wire and in the file; x86 and ARM are too.
static_assert(std::endian::native == std::endian::little, "record I/O assumes a little-endian host");

}  // namespace

RecordWriter::RecordWriter(const fs::path& prefix, int width, int height)
    : width_(width), height_(height),
      // Appended, not replace_extension(): "field3_0.1hz" has a dot of its own.
      csv_(prefix.string() + ".csv"),
      raw_(prefix.string() + ".raw", std::ios::binary) {
  if (!csv_ || !raw_) throw std::runtime_error("cannot create record " + prefix.string() + ".csv/.raw");
  csv_ << kMagic << " width=" << width << " height=" << height << " data=raw\nframe_id,time_s\n";
  csv_.precision(17);
}

void RecordWriter::write(const std::uint16_t* pixels, std::size_t stride_px, std::uint64_t id, double time_s) {
  for (int y = 0; y < height_; ++y) {
    raw_.write(reinterpret_cast<const char*>(pixels + y * stride_px), static_cast<std::streamsize>(width_) * 2);
  }
  csv_ << id << "," << time_s << "\n";
}

void RecordWriter::close() {
  raw_.flush();
  csv_.flush();
  if (!raw_ || !csv_) throw std::runtime_error("writing the record failed (disk full?)");
  raw_.close();
  csv_.close();
}

RecordReader::RecordReader(const fs::path& csv) : csv_(csv) {
  std::ifstream in(csv);
  if (!in) throw std::runtime_error(csv.string() + ": cannot open the record");
  std::string line;
  // Lines end in LF or CRLF (a record copied through a Windows tool).
  const auto next_line = [&in](std::string& out) {
    if (!std::getline(in, out)) return false;
    if (!out.empty() && out.back() == '\r') out.pop_back();
    return true;
  };
  next_line(line);
  if (line.rfind(kMagic, 0) != 0) {
    throw std::runtime_error(csv.string() + ":1: expected '" + std::string(kMagic) + " width=W height=H data=raw|tiff'");
  }
  std::istringstream header(line.substr(std::string(kMagic).size()));
  std::string field, data;
  const auto dimension = [&](const std::string& key, const std::string& value) {
    int v = 0;
    const auto [end, ec] = std::from_chars(value.data(), value.data() + value.size(), v);
    if (ec != std::errc() || end != value.data() + value.size() || v <= 0 || v > kMaxDimension) {
      throw std::runtime_error(csv.string() + ":1: " + key + " must be a whole number in [1, " + std::to_string(kMaxDimension) +
                               "], got '" + value + "'");
    }
    return v;
  };
  while (header >> field) {
    const auto eq = field.find('=');
    const std::string key = field.substr(0, eq), value = eq == std::string::npos ? "" : field.substr(eq + 1);
    if (key == "width") width_ = dimension(key, value);
    else if (key == "height") height_ = dimension(key, value);
    else if (key == "data") data = value;
    else throw std::runtime_error(csv.string() + ":1: unknown header field '" + field + "'");
  }
  if (width_ <= 0 || height_ <= 0) throw std::runtime_error(csv.string() + ":1: width and height must be positive");
  if (data != "raw" && data != "tiff") throw std::runtime_error(csv.string() + ":1: data must be raw or tiff");
  tiff_ = data == "tiff";
  data_ = fs::path(csv).replace_extension(tiff_ ? ".tiff" : ".raw");
  next_line(line);
  if (line != "frame_id,time_s") throw std::runtime_error(csv.string() + ":2: expected the column line 'frame_id,time_s'");
  for (int number = 3; next_line(line); ++number) {
    if (line.empty()) continue;
    std::istringstream row(line);
    std::uint64_t id = 0;
    char comma = 0;
    double t = 0;
    std::string rest;
    if (!(row >> id >> comma >> t) || comma != ',' || !std::isfinite(t) || (row >> rest)) {
      throw std::runtime_error(csv.string() + ":" + std::to_string(number) + ": expected 'frame_id,time_s', got '" + line + "'");
    }
    ids_.push_back(id);
    times_.push_back(t);
  }
  if (!tiff_) {
    raw_.open(data_, std::ios::binary);
    if (!raw_) throw std::runtime_error(data_.string() + ": cannot open the frame data");
    const auto expected = static_cast<std::uintmax_t>(width_) * height_ * 2 * ids_.size();
    if (fs::file_size(data_) != expected) {
      throw std::runtime_error(data_.string() + ": holds " + std::to_string(fs::file_size(data_)) + " bytes, the CSV lists " +
                               std::to_string(ids_.size()) + " frames of " + std::to_string(width_) + "x" +
                               std::to_string(height_) + " (" + std::to_string(expected) + " bytes)");
    }
  } else {
    // Every page's size and kind from the header, before a page is decoded.
    const std::vector<TiffPage> pages = read_tiff_pages(data_, ids_.size() + 1);
    if (pages.size() != ids_.size()) {
      throw std::runtime_error(data_.string() + ": holds " + std::to_string(pages.size()) + " pages, the CSV lists " +
                               std::to_string(ids_.size()) + " frames");
    }
    require_tiff_pages(data_, pages, static_cast<std::uint32_t>(width_), static_cast<std::uint32_t>(height_), 16, 1);
  }
}

bool RecordReader::next(RecordedFrame& frame) {
  if (next_ >= ids_.size()) return false;
  frame.id = ids_[next_];
  frame.time_s = times_[next_];
  frame.pixels.resize(static_cast<std::size_t>(width_) * height_);
  if (tiff_) {
    std::vector<cv::Mat> page;
    if (!cv::imreadmulti(data_.string(), page, static_cast<int>(next_), 1, cv::IMREAD_UNCHANGED) || page.empty() ||
        page[0].type() != CV_16UC1 || page[0].cols != width_ || page[0].rows != height_) {
      throw std::runtime_error(data_.string() + ": page " + std::to_string(next_) + " is not a " + std::to_string(width_) +
                               "x" + std::to_string(height_) + " 16-bit image");
    }
    for (int y = 0; y < height_; ++y) {
      std::copy_n(page[0].ptr<std::uint16_t>(y), width_, frame.pixels.data() + static_cast<std::size_t>(y) * width_);
    }
  } else {
    raw_.read(reinterpret_cast<char*>(frame.pixels.data()), static_cast<std::streamsize>(frame.pixels.size() * 2));
    if (!raw_) throw std::runtime_error(data_.string() + ": frame " + std::to_string(next_) + " is truncated");
  }
  ++next_;
  return true;
}

}  // namespace thermocell
