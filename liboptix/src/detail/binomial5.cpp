// Binomial 5-tap smoothing (binomial5.hpp).
#include "detail/binomial5.hpp"

#include <algorithm>
#include <cstdint>

namespace optix::detail {

void Binomial5(const cv::Mat& src, cv::Mat* dst, cv::Mat* tmp) {
  dst->create(src.size(), CV_8UC1);
  tmp->create(src.size(), CV_16UC1);
  const int w = src.cols, h = src.rows;
  const int lo = std::min(2, w), hi = std::max(lo, w - 2);
  for (int v = 0; v < h; ++v) {
    const unsigned char* s = src.ptr<unsigned char>(v);
    std::uint16_t* t = tmp->ptr<std::uint16_t>(v);
    auto at = [&](int u) { return static_cast<int>(s[std::clamp(u, 0, w - 1)]); };
    auto edge = [&](int u) {
      t[u] = static_cast<std::uint16_t>(at(u - 2) + 4 * at(u - 1) + 6 * at(u) + 4 * at(u + 1) + at(u + 2));
    };
    for (int u = 0; u < lo; ++u) edge(u);
    for (int u = lo; u < hi; ++u)
      t[u] = static_cast<std::uint16_t>(s[u - 2] + s[u + 2] + 4 * (s[u - 1] + s[u + 1]) + 6 * s[u]);
    for (int u = hi; u < w; ++u) edge(u);
  }
  for (int v = 0; v < h; ++v) {
    const std::uint16_t* r0 = tmp->ptr<std::uint16_t>(std::max(v - 2, 0));
    const std::uint16_t* r1 = tmp->ptr<std::uint16_t>(std::max(v - 1, 0));
    const std::uint16_t* r2 = tmp->ptr<std::uint16_t>(v);
    const std::uint16_t* r3 = tmp->ptr<std::uint16_t>(std::min(v + 1, h - 1));
    const std::uint16_t* r4 = tmp->ptr<std::uint16_t>(std::min(v + 2, h - 1));
    unsigned char* out = dst->ptr<unsigned char>(v);
    for (int u = 0; u < w; ++u)
      out[u] = static_cast<unsigned char>((r0[u] + 4 * (r1[u] + r3[u]) + 6 * r2[u] + r4[u] + 128) >> 8);
  }
}

}  // namespace optix::detail
