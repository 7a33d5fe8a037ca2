// Binomial 5-tap smoothing (binomial5.hpp).
#include "detail/binomial5.hpp"

#include <algorithm>
#include <cstdint>

namespace optix::detail {

namespace {

// Horizontal pass of one row: t[u] = s[u-2] + 4 s[u-1] + 6 s[u] + 4 s[u+1] + s[u+2], border replicated.
void HorizontalRow(const unsigned char* s, int w, std::uint16_t* t) {
  const int lo = std::min(2, w), hi = std::max(lo, w - 2);
  auto at = [&](int u) { return static_cast<int>(s[std::clamp(u, 0, w - 1)]); };
  auto edge = [&](int u) {
    t[u] = static_cast<std::uint16_t>(at(u - 2) + 4 * at(u - 1) + 6 * at(u) + 4 * at(u + 1) + at(u + 2));
  };
  for (int u = 0; u < lo; ++u) edge(u);
  for (int u = lo; u < hi; ++u) {  // at most 16 * 255: 16-bit arithmetic, the same value
    const std::uint16_t a = s[u - 2], b = s[u - 1], c = s[u], d = s[u + 1], e = s[u + 2];
    t[u] = static_cast<std::uint16_t>(a + e + 4 * (b + d) + 6 * c);
  }
  for (int u = hi; u < w; ++u) edge(u);
}

}  // namespace

void Binomial5(const cv::Mat& src, cv::Mat* dst, cv::Mat* tmp) {
  dst->create(src.size(), CV_8UC1);
  tmp->create(src.size(), CV_16UC1);
  const int w = src.cols, h = src.rows;
  // The horizontal sums of the five rows an output row needs, in a ring of tmp's first rows (cache-resident:
  // one pass over the image instead of two); row r of the image lives in ring slot r % ring.
  const int ring = std::min(5, h);
  int next = 0;  // next image row to sum horizontally
  auto sums = [&](int r) { return tmp->ptr<std::uint16_t>(r % ring); };
  for (int v = 0; v < h; ++v) {
    const int need = std::min(v + 2, h - 1);
    for (; next <= need; ++next) HorizontalRow(src.ptr<unsigned char>(next), w, sums(next));
    const std::uint16_t* r0 = sums(std::max(v - 2, 0));
    const std::uint16_t* r1 = sums(std::max(v - 1, 0));
    const std::uint16_t* r2 = sums(v);
    const std::uint16_t* r3 = sums(std::min(v + 1, h - 1));
    const std::uint16_t* r4 = sums(std::min(v + 2, h - 1));
    unsigned char* out = dst->ptr<unsigned char>(v);
    // The weighted sum is at most 256 * 255 + 128 < 2^16: 16-bit arithmetic gives the same value (8 lanes per
    // SSE2 register instead of 4).
    for (int u = 0; u < w; ++u) {
      const std::uint16_t sum = static_cast<std::uint16_t>(r0[u] + 4 * (r1[u] + r3[u]) + 6 * r2[u] + r4[u] + 128);
      out[u] = static_cast<unsigned char>(sum >> 8);
    }
  }
}

}  // namespace optix::detail
