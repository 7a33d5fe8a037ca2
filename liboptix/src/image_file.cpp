// ReadImageFile: container checks before decoding, so that codecs never print (see image_file.hpp).
#include "optix/image_file.hpp"

#include "optix/atomic_file.hpp"

#include <opencv2/imgcodecs.hpp>

#include <array>
#include <climits>
#include <cstdint>
#include <cstring>

namespace optix {
namespace {

// CRC-32 (ISO 3309, the PNG chunk CRC), table-driven.
std::uint32_t Crc32(const unsigned char* data, std::size_t size) {
  static const std::array<std::uint32_t, 256> table = [] {
    std::array<std::uint32_t, 256> t{};
    for (std::uint32_t n = 0; n < 256; ++n) {
      std::uint32_t c = n;
      for (int k = 0; k < 8; ++k) c = (c & 1u) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[n] = c;
    }
    return t;
  }();
  std::uint32_t crc = 0xFFFFFFFFu;
  for (std::size_t i = 0; i < size; ++i) crc = table[(crc ^ data[i]) & 0xFFu] ^ (crc >> 8);
  return crc ^ 0xFFFFFFFFu;
}

std::uint32_t BigEndian32(const unsigned char* p) {
  return (std::uint32_t{p[0]} << 24) | (std::uint32_t{p[1]} << 16) | (std::uint32_t{p[2]} << 8) | std::uint32_t{p[3]};
}

const unsigned char kPngSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};

// Empty when the PNG's chunk structure is whole, else the problem.
std::string CheckPng(const unsigned char* data, std::size_t size) {
  std::size_t at = sizeof(kPngSignature);
  bool first = true;
  while (true) {
    if (size - at < 12) return "truncated PNG (ends at byte " + std::to_string(size) + " before its IEND chunk)";
    const std::uint32_t length = BigEndian32(data + at);
    const unsigned char* type = data + at + 4;
    const std::string name(reinterpret_cast<const char*>(type), 4);
    if (length > size - at - 12) {
      return "truncated PNG (the " + name + " chunk at byte " + std::to_string(at) + " runs past the end)";
    }
    if (first && name != "IHDR") return "corrupt PNG (no IHDR chunk first)";
    first = false;
    if (Crc32(type, 4 + std::size_t{length}) != BigEndian32(type + 4 + length)) {
      return "corrupt PNG (CRC mismatch in the " + name + " chunk at byte " + std::to_string(at) + ")";
    }
    at += 12 + std::size_t{length};
    if (name == "IEND") return std::string();
  }
}

// Empty when the JPEG has its start-of-image marker and an end-of-image marker near its end.
std::string CheckJpeg(const unsigned char* data, std::size_t size) {
  // An EOI (FF D9) cannot occur inside entropy-coded data (FF is stuffed there), so its absence from the last
  // bytes means the file was cut.
  const std::size_t tail = size < 64 ? size : 64;
  for (std::size_t i = size - tail; i + 1 < size; ++i) {
    if (data[i] == 0xFF && data[i + 1] == 0xD9) return std::string();
  }
  return "truncated JPEG (no end-of-image marker)";
}

}  // namespace

cv::Mat ReadImageFile(const std::string& path, int flags, std::string* error) {
  auto fail = [&](const std::string& problem) {
    if (error) *error = path + ": " + problem;
    return cv::Mat();
  };
  std::string bytes;
  try {
    bytes = ReadFileToString(path);
  } catch (const FileError& e) {
    if (error) *error = e.what();
    return cv::Mat();
  }
  if (bytes.empty()) return fail("cannot read image: file is empty");
  if (bytes.size() > static_cast<std::size_t>(INT_MAX)) return fail("cannot read image: file larger than 2 GiB");
  const auto* data = reinterpret_cast<const unsigned char*>(bytes.data());
  const std::size_t size = bytes.size();
  std::string problem;
  if (size >= sizeof(kPngSignature) && std::memcmp(data, kPngSignature, sizeof(kPngSignature)) == 0) {
    problem = CheckPng(data, size);
  } else if (size >= 3 && data[0] == 0xFF && data[1] == 0xD8 && data[2] == 0xFF) {
    problem = CheckJpeg(data, size);
  }
  if (!problem.empty()) return fail("cannot read image: " + problem);
  cv::Mat image;
  try {
    const cv::Mat buffer(1, static_cast<int>(size), CV_8UC1, const_cast<unsigned char*>(data));
    image = cv::imdecode(buffer, flags);
  } catch (const cv::Exception& e) {
    return fail("cannot read image: " + e.err);
  }
  if (image.empty()) return fail("cannot read image");  // not an image format OpenCV decodes, or corrupt
  return image;
}

}  // namespace optix
