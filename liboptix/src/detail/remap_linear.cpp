// Bilinear fixed-point remap (remap_linear.hpp).
#include "detail/remap_linear.hpp"

#include <stdexcept>

namespace optix::detail {

namespace {

constexpr int kTabBits = 5;  // cv::INTER_BITS: 32 fraction steps per axis
constexpr int kTab = 1 << kTabBits;
constexpr int kCoefBits = 15;  // cv::INTER_REMAP_COEF_BITS

// The four weights of fraction index a = fy * 32 + fx (OpenCV's initInterTab2D for INTER_LINEAR: its float
// products (1 - fy)(1 - fx) ... are multiples of 1/1024, so times 2^15 they are these integers exactly).
struct Weights {
  int w[kTab * kTab][4];
  Weights() {
    for (int fy = 0; fy < kTab; ++fy) {
      for (int fx = 0; fx < kTab; ++fx) {
        int* w_a = w[fy * kTab + fx];
        const int scale = (1 << kCoefBits) / (kTab * kTab);
        w_a[0] = (kTab - fy) * (kTab - fx) * scale;
        w_a[1] = (kTab - fy) * fx * scale;
        w_a[2] = fy * (kTab - fx) * scale;
        w_a[3] = fy * fx * scale;
      }
    }
  }
};

const Weights& Table() {
  static const Weights table;
  return table;
}

}  // namespace

void RemapLinear8U(const cv::Mat& src_in, const cv::Mat& map_xy, const cv::Mat& map_a, cv::Mat* dst) {
  if (src_in.type() != CV_8UC1 || src_in.empty() || map_xy.type() != CV_16SC2 || map_a.type() != CV_16UC1 ||
      map_a.size() != map_xy.size() || dst == nullptr)
    throw std::invalid_argument("RemapLinear8U: CV_8UC1 source, CV_16SC2 + CV_16UC1 maps of one size, an output");
  const cv::Mat src = dst->data == src_in.data ? src_in.clone() : src_in;  // in place: as cv::remap, on a copy
  dst->create(map_xy.size(), CV_8UC1);
  const Weights& table = Table();
  const int w = src.cols, h = src.rows;
  const unsigned inner_w = static_cast<unsigned>(w - 1), inner_h = static_cast<unsigned>(h - 1);
  const std::size_t step = src.step[0];
  const unsigned char* const base = src.data;
  constexpr int kRound = 1 << (kCoefBits - 1);
  for (int v = 0; v < map_xy.rows; ++v) {
    const short* xy = map_xy.ptr<short>(v);
    const unsigned short* a = map_a.ptr<unsigned short>(v);
    unsigned char* out = dst->ptr<unsigned char>(v);
    for (int u = 0; u < map_xy.cols; ++u) {
      const int sx = xy[2 * u], sy = xy[2 * u + 1];
      const int* wt = table.w[a[u] & (kTab * kTab - 1)];
      if (static_cast<unsigned>(sx) < inner_w && static_cast<unsigned>(sy) < inner_h) {
        const unsigned char* p = base + static_cast<std::size_t>(sy) * step + sx;
        out[u] = static_cast<unsigned char>(
            (p[0] * wt[0] + p[1] * wt[1] + p[step] * wt[2] + p[step + 1] * wt[3] + kRound) >> kCoefBits);
      } else if (sx >= w || sx + 1 < 0 || sy >= h || sy + 1 < 0) {
        out[u] = 0;  // every neighbour outside: the border value
      } else {
        // Some neighbours inside: those read, the others the border value 0.
        const auto at = [&](int x, int y) {
          return x >= 0 && x < w && y >= 0 && y < h ? static_cast<int>(base[static_cast<std::size_t>(y) * step + x]) : 0;
        };
        out[u] = static_cast<unsigned char>((at(sx, sy) * wt[0] + at(sx + 1, sy) * wt[1] + at(sx, sy + 1) * wt[2] +
                                             at(sx + 1, sy + 1) * wt[3] + kRound) >>
                                            kCoefBits);
      }
    }
  }
}

}  // namespace optix::detail
