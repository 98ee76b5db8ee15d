#pragma once

#include <cstdint>
#include <filesystem>
#include <istream>
#include <string>
#include <vector>

// What a TIFF says it holds, read from its image file directories (TIFF 6.0,
// section 2: header, IFD chain, tags 256-258, 277, 339) before any pixel is decoded,
// so that a file claiming 100 000 x 100 000 pixels is refused by its size instead
// of being handed to the decoder. Classic TIFF only; BigTIFF is refused.
namespace thermocell {

struct TiffPage {
  std::uint32_t width = 0;
  std::uint32_t height = 0;
  std::uint32_t bits_per_sample = 1;  // of the first sample
  std::uint32_t samples_per_pixel = 1;
  std::uint32_t sample_format = 1;    // 1 unsigned integer, 2 signed, 3 IEEE float
};

// The pages of the TIFF in `in` (`size` bytes), at most `max_pages` (more is an
// error). Throws std::runtime_error naming `origin`, the byte offset and the problem.
std::vector<TiffPage> read_tiff_pages(std::istream& in, std::uint64_t size, const std::string& origin,
                                      std::size_t max_pages = 1'000'000);
std::vector<TiffPage> read_tiff_pages(const std::filesystem::path& file, std::size_t max_pages = 1'000'000);

// Throws naming `file` unless every page is width x height, one sample of
// `bits` bits in `sample_format`.
void require_tiff_pages(const std::filesystem::path& file, const std::vector<TiffPage>& pages, std::uint32_t width,
                        std::uint32_t height, std::uint32_t bits, std::uint32_t sample_format);

}  // namespace thermocell
