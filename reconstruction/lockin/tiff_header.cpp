#include "reconstruction/lockin/tiff_header.hpp"

#include <array>
#include <fstream>
#include <set>
#include <stdexcept>

namespace thermocell {
namespace {

// Field types with their sizes (TIFF 6.0, section 2, "IFD Entry").
constexpr std::uint16_t kShort = 3;
constexpr std::uint16_t kLong = 4;

class Reader {
 public:
  Reader(std::istream& in, std::uint64_t size, const std::string& origin) : in_(in), size_(size), origin_(origin) {}

  [[noreturn]] void fail(std::uint64_t at, const std::string& what) const {
    throw std::runtime_error(origin_ + ": byte " + std::to_string(at) + ": " + what);
  }
  std::uint64_t size() const { return size_; }
  void set_big_endian(bool big) { big_ = big; }

  std::uint32_t u(std::uint64_t at, int bytes) {
    if (at + static_cast<std::uint64_t>(bytes) > size_) fail(at, "past the end of the file (" + std::to_string(size_) + " bytes)");
    std::array<unsigned char, 4> b{};
    in_.clear();
    in_.seekg(static_cast<std::streamoff>(at));
    in_.read(reinterpret_cast<char*>(b.data()), bytes);
    if (!in_) fail(at, "cannot be read");
    std::uint32_t v = 0;
    for (int i = 0; i < bytes; ++i) v |= static_cast<std::uint32_t>(b[static_cast<std::size_t>(big_ ? bytes - 1 - i : i)]) << (8 * i);
    return v;
  }

 private:
  std::istream& in_;
  std::uint64_t size_;
  const std::string& origin_;
  bool big_ = false;
};

}  // namespace

std::vector<TiffPage> read_tiff_pages(std::istream& in, std::uint64_t size, const std::string& origin, std::size_t max_pages) {
  Reader r(in, size, origin);
  if (size < 8) r.fail(0, "too short for a TIFF header (8 bytes)");
  const std::uint32_t order = r.u(0, 2);
  if (order == 0x4D4D) {
    r.set_big_endian(true);
  } else if (order != 0x4949) {
    r.fail(0, "not a TIFF (expected II or MM)");
  }
  const std::uint32_t magic = r.u(2, 2);
  if (magic == 43) r.fail(2, "BigTIFF is not supported");
  if (magic != 42) r.fail(2, "not a TIFF (expected 42, got " + std::to_string(magic) + ")");

  std::vector<TiffPage> pages;
  std::set<std::uint32_t> visited;  // a chain that loops back is an error, not an endless read
  std::uint64_t link = 4;
  for (std::uint32_t ifd = r.u(4, 4); ifd != 0; ifd = r.u(link, 4)) {
    if (!visited.insert(ifd).second) r.fail(link, "the directory chain loops back to byte " + std::to_string(ifd));
    if (pages.size() == max_pages) r.fail(ifd, "more than " + std::to_string(max_pages) + " pages");
    const std::uint32_t entries = r.u(ifd, 2);
    if (entries == 0) r.fail(ifd, "an image directory with no entries");
    const std::uint64_t end = ifd + 2 + 12ULL * entries;
    if (end + 4 > size) r.fail(ifd, "an image directory of " + std::to_string(entries) + " entries runs past the end of the file");
    TiffPage page;
    bool width = false, height = false;
    for (std::uint32_t i = 0; i < entries; ++i) {
      const std::uint64_t e = ifd + 2 + 12ULL * i;
      const std::uint32_t tag = r.u(e, 2);
      const std::uint32_t type = r.u(e + 2, 2);
      const std::uint32_t count = r.u(e + 4, 4);
      if (tag != 256 && tag != 257 && tag != 258 && tag != 277 && tag != 339) continue;
      if ((type != kShort && type != kLong) || count == 0) {
        r.fail(e, "tag " + std::to_string(tag) + " is not a SHORT or LONG value");
      }
      const int bytes = type == kShort ? 2 : 4;
      // Values of up to four bytes sit in the entry; longer ones at an offset. Only
      // the first value matters here (the samples of one pixel share their format).
      const std::uint64_t at = static_cast<std::uint64_t>(count) * bytes <= 4 ? e + 8 : r.u(e + 8, 4);
      const std::uint32_t value = r.u(at, bytes);
      switch (tag) {
        case 256: page.width = value; width = true; break;
        case 257: page.height = value; height = true; break;
        case 258: page.bits_per_sample = value; break;
        case 277: page.samples_per_pixel = value; break;
        default: page.sample_format = value; break;
      }
    }
    if (!width || !height) r.fail(ifd, "an image directory without ImageWidth or ImageLength");
    pages.push_back(page);
    link = end;
  }
  if (pages.empty()) r.fail(4, "no image in the file");
  return pages;
}

std::vector<TiffPage> read_tiff_pages(const std::filesystem::path& file, std::size_t max_pages) {
  std::ifstream in(file, std::ios::binary);
  std::error_code ec;
  const std::uintmax_t size = std::filesystem::file_size(file, ec);
  if (!in || ec) throw std::runtime_error(file.string() + ": cannot open the image");
  return read_tiff_pages(in, size, file.string(), max_pages);
}

void require_tiff_pages(const std::filesystem::path& file, const std::vector<TiffPage>& pages, std::uint32_t width,
                        std::uint32_t height, std::uint32_t bits, std::uint32_t sample_format) {
  const std::string kind = std::to_string(bits) + "-bit " + (sample_format == 3 ? "float" : "integer");
  for (std::size_t i = 0; i < pages.size(); ++i) {
    const TiffPage& p = pages[i];
    if (p.width != width || p.height != height) {
      throw std::runtime_error(file.string() + ": page " + std::to_string(i) + " is " + std::to_string(p.width) + "x" +
                               std::to_string(p.height) + " pixels, expected " + std::to_string(width) + "x" + std::to_string(height));
    }
    if (p.samples_per_pixel != 1 || p.bits_per_sample != bits || p.sample_format != sample_format) {
      throw std::runtime_error(file.string() + ": page " + std::to_string(i) + " is not a one-channel " + kind + " image");
    }
  }
}

}  // namespace thermocell
