// Floor textures (floor_texture.hpp): procedural tiles with a bounded cache, a tiled photo, analytic textures.
#include "optix/sim/floor_texture.hpp"

#include "optix/sim/random.hpp"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <list>
#include <mutex>
#include <stdexcept>
#include <unordered_map>
#include <utility>

namespace optix::sim {

const char* TextureKindName(TextureKind kind) {
  switch (kind) {
    case TextureKind::kSpeckle: return "speckle";
    case TextureKind::kTerrazzo: return "terrazzo";
    case TextureKind::kEpoxyFlake: return "epoxy";
    case TextureKind::kPhoto: return "photo";
    case TextureKind::kUniform: return "uniform";
  }
  return "unknown";
}

bool ParseTextureKind(const std::string& name, TextureKind* kind) {
  for (TextureKind k : {TextureKind::kSpeckle, TextureKind::kTerrazzo, TextureKind::kEpoxyFlake, TextureKind::kPhoto,
                        TextureKind::kUniform}) {
    if (name == TextureKindName(k)) {
      *kind = k;
      return true;
    }
  }
  return false;
}

bool TextureOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& message) {
    if (error) *error = message;
    return false;
  };
  if (!(texel_mm > 0.001 && texel_mm < 10.0)) return fail("texel_mm must be in (0.001, 10) mm");
  if (tile_texels < 16 || tile_texels > 4096) return fail("tile_texels must be in [16, 4096]");
  if (max_cached_tiles < 4) return fail("max_cached_tiles must be at least 4");
  if (!(contrast >= 0.0 && contrast <= 10.0)) return fail("contrast must be in [0, 10]");
  if (!(uniform_reflectance >= 0.0 && uniform_reflectance <= 1.0))
    return fail("uniform_reflectance must be in [0, 1]");
  if (kind == TextureKind::kPhoto) {
    if (photo_path.empty()) return fail("photo_path is required for the photo texture");
    if (!(photo_mm_per_px > 0.0 && std::isfinite(photo_mm_per_px))) return fail("photo_mm_per_px must be positive");
  }
  return true;
}

namespace {

std::int64_t FloorDiv(std::int64_t a, std::int64_t b) {
  std::int64_t q = a / b;
  if ((a % b != 0) && ((a < 0) != (b < 0))) --q;
  return q;
}

// Lattice value in [-1, 1] of a seeded value-noise layer.
inline float LatticeValue(std::uint64_t seed, std::int64_t i, std::int64_t j) {
  return static_cast<float>(HashCombine(seed, i, j) >> 40) * (2.0f / 16777216.0f) - 1.0f;
}

inline float Smooth(float t) { return t * t * (3.0f - 2.0f * t); }

// Adds amplitude * value noise of the given cell size (in texels, integer >= 1) to the tile whose texel (0, 0) has
// global index (gi0, gj0). Depends only on global indices, so it is seamless across tiles.
void AddValueNoise(std::uint64_t seed, int cell_texels, float amplitude, std::int64_t gi0, std::int64_t gj0,
                   cv::Mat* tile) {
  const int n = tile->cols;
  const std::int64_t ci0 = FloorDiv(gi0, cell_texels), cj0 = FloorDiv(gj0, cell_texels);
  const std::int64_t ci1 = FloorDiv(gi0 + n - 1, cell_texels) + 1, cj1 = FloorDiv(gj0 + n - 1, cell_texels) + 1;
  const int lw = static_cast<int>(ci1 - ci0 + 1), lh = static_cast<int>(cj1 - cj0 + 1);
  std::vector<float> lattice(static_cast<std::size_t>(lw) * lh);
  for (int b = 0; b < lh; ++b)
    for (int a = 0; a < lw; ++a) lattice[static_cast<std::size_t>(b) * lw + a] = LatticeValue(seed, ci0 + a, cj0 + b);
  std::vector<int> col_cell(n);
  std::vector<float> col_w(n);
  for (int i = 0; i < n; ++i) {
    const std::int64_t g = gi0 + i;
    const std::int64_t c = FloorDiv(g, cell_texels);
    col_cell[i] = static_cast<int>(c - ci0);
    col_w[i] = Smooth(static_cast<float>(g - c * cell_texels) / static_cast<float>(cell_texels));
  }
  for (int j = 0; j < n; ++j) {
    const std::int64_t g = gj0 + j;
    const std::int64_t c = FloorDiv(g, cell_texels);
    const int b = static_cast<int>(c - cj0);
    const float wy = Smooth(static_cast<float>(g - c * cell_texels) / static_cast<float>(cell_texels));
    const float* r0 = &lattice[static_cast<std::size_t>(b) * lw];
    const float* r1 = r0 + lw;
    float* row = tile->ptr<float>(j);
    for (int i = 0; i < n; ++i) {
      const int a = col_cell[i];
      const float wx = col_w[i];
      const float top = r0[a] + wx * (r0[a + 1] - r0[a]);
      const float bottom = r1[a] + wx * (r1[a + 1] - r1[a]);
      row[i] += amplitude * (top + wy * (bottom - top));
    }
  }
}

// One layer of scattered features (chips, speckles, flakes): a Poisson number per square cell, positions and
// shapes drawn from a generator seeded by the cell index.
struct FeatureLayer {
  std::uint64_t seed = 0;
  double cell_mm = 1.0;
  double mean_per_cell = 1.0;
  double min_radius_mm = 0.1, max_radius_mm = 0.5;  // log-uniform
  int min_vertices = 0, max_vertices = 0;           // 0: discs
  double roundness = 0.6;                           // polygon vertex radius in [roundness, 1] * radius
  // Tone: one of the palette entries plus uniform jitter, or base +- [min_delta, max_delta] when palette is empty.
  std::vector<double> palette;
  double jitter = 0.03;
  double base = 0.5, min_delta = 0.05, max_delta = 0.15, dark_fraction = 0.5;
};

void DrawLayer(const FeatureLayer& layer, double texel_mm, std::int64_t gi0, std::int64_t gj0, cv::Mat* tile) {
  const int n = tile->cols;
  constexpr int kShift = 8;
  constexpr double kScale = 256.0;
  const double x0_mm = static_cast<double>(gi0) * texel_mm, y0_mm = static_cast<double>(gj0) * texel_mm;
  const double x1_mm = static_cast<double>(gi0 + n - 1) * texel_mm, y1_mm = static_cast<double>(gj0 + n - 1) * texel_mm;
  const double margin = layer.max_radius_mm + texel_mm;
  const auto c_lo_x = static_cast<std::int64_t>(std::floor((x0_mm - margin) / layer.cell_mm));
  const auto c_hi_x = static_cast<std::int64_t>(std::floor((x1_mm + margin) / layer.cell_mm));
  const auto c_lo_y = static_cast<std::int64_t>(std::floor((y0_mm - margin) / layer.cell_mm));
  const auto c_hi_y = static_cast<std::int64_t>(std::floor((y1_mm + margin) / layer.cell_mm));
  const double log_min = std::log(layer.min_radius_mm), log_max = std::log(layer.max_radius_mm);
  auto to_fixed = [&](double x_mm, double y_mm) {
    return cv::Point(static_cast<int>(std::lround((x_mm / texel_mm - static_cast<double>(gi0)) * kScale)),
                     static_cast<int>(std::lround((y_mm / texel_mm - static_cast<double>(gj0)) * kScale)));
  };
  std::vector<cv::Point> polygon;
  for (std::int64_t cy = c_lo_y; cy <= c_hi_y; ++cy) {
    for (std::int64_t cx = c_lo_x; cx <= c_hi_x; ++cx) {
      Rng rng(HashCombine(layer.seed, cx, cy));
      const int count = rng.Poisson(layer.mean_per_cell);
      for (int k = 0; k < count; ++k) {
        const double px = (static_cast<double>(cx) + rng.Uniform()) * layer.cell_mm;
        const double py = (static_cast<double>(cy) + rng.Uniform()) * layer.cell_mm;
        const double radius = std::exp(rng.Uniform(log_min, log_max));
        double tone;
        if (!layer.palette.empty()) {
          tone = layer.palette[rng.Below(layer.palette.size())] + rng.Uniform(-layer.jitter, layer.jitter);
        } else {
          const double delta = rng.Uniform(layer.min_delta, layer.max_delta);
          tone = layer.base + (rng.Uniform() < layer.dark_fraction ? -delta : delta);
        }
        tone = std::clamp(tone, 0.0, 1.0);
        int vertices = 0;
        if (layer.max_vertices > 0)
          vertices = layer.min_vertices +
                     static_cast<int>(rng.Below(static_cast<std::uint64_t>(layer.max_vertices - layer.min_vertices + 1)));
        const double rotation = rng.Uniform(0.0, 6.283185307179586);
        // Draw only features that reach the tile (the generator draws are made regardless, keeping streams aligned).
        std::array<double, 16> radii{};
        std::array<double, 16> angles{};
        for (int v = 0; v < vertices; ++v) {
          angles[v] = rotation + 6.283185307179586 * (v + rng.Uniform(-0.3, 0.3)) / vertices;
          radii[v] = radius * rng.Uniform(layer.roundness, 1.0);
        }
        if (px + radius < x0_mm - texel_mm || px - radius > x1_mm + texel_mm || py + radius < y0_mm - texel_mm ||
            py - radius > y1_mm + texel_mm)
          continue;
        const cv::Scalar color(tone);
        if (vertices == 0) {
          cv::circle(*tile, to_fixed(px, py), static_cast<int>(std::lround(radius / texel_mm * kScale)), color,
                     cv::FILLED, cv::LINE_8, kShift);
        } else {
          polygon.clear();
          for (int v = 0; v < vertices; ++v)
            polygon.push_back(to_fixed(px + radii[v] * std::cos(angles[v]), py + radii[v] * std::sin(angles[v])));
          const cv::Point* pts = polygon.data();
          const int npts = static_cast<int>(polygon.size());
          cv::fillPoly(*tile, &pts, &npts, 1, color, cv::LINE_8, kShift);
        }
      }
    }
  }
}

struct TileKey {
  std::int64_t tx, ty;
  bool operator==(const TileKey& o) const { return tx == o.tx && ty == o.ty; }
};
struct TileKeyHash {
  std::size_t operator()(const TileKey& k) const { return static_cast<std::size_t>(HashCombine(0, k.tx, k.ty)); }
};

using TilePtr = std::shared_ptr<const cv::Mat>;

// Base of the procedural textures: tile cache and bilinear sampling. Texel (i, j) (global indices) sits at world
// (i * texel_mm, j * texel_mm); a tile holds tile_texels + 1 texels per side so bilinear lookups never leave it.
class ProceduralTexture : public FloorTexture {
 public:
  explicit ProceduralTexture(const TextureOptions& options) : options_(options) {}

  void Sample(const double* x_mm, const double* y_mm, int n, float* reflectance) const override {
    const double inv = 1.0 / options_.texel_mm;
    const std::int64_t size = options_.tile_texels;
    const double inv_size = 1.0 / static_cast<double>(size);
    // A few tiles remembered locally so a batch takes the cache lock only when it moves to another tile.
    constexpr int kLocal = 4;
    std::array<TileKey, kLocal> keys;
    std::array<TilePtr, kLocal> tiles;
    keys.fill(TileKey{std::numeric_limits<std::int64_t>::min(), 0});
    int next_slot = 0;
    for (int k = 0; k < n; ++k) {
      const double fx = x_mm[k] * inv, fy = y_mm[k] * inv;
      if (!(std::abs(fx) < 4e15 && std::abs(fy) < 4e15)) {  // also false for NaN
        reflectance[k] = 0.0f;
        continue;
      }
      const double fi = std::floor(fx), fj = std::floor(fy);
      const float wx = static_cast<float>(fx - fi), wy = static_cast<float>(fy - fj);
      // Tile index without 64-bit division (the hot path); rounding is corrected below.
      TileKey key{static_cast<std::int64_t>(std::floor(fi * inv_size)),
                  static_cast<std::int64_t>(std::floor(fj * inv_size))};
      std::int64_t li = static_cast<std::int64_t>(fi) - key.tx * size;
      std::int64_t lj = static_cast<std::int64_t>(fj) - key.ty * size;
      if (li < 0) { --key.tx; li += size; }
      if (li >= size) { ++key.tx; li -= size; }
      if (lj < 0) { --key.ty; lj += size; }
      if (lj >= size) { ++key.ty; lj -= size; }
      const cv::Mat* tile = nullptr;
      for (int s = 0; s < kLocal; ++s)
        if (keys[s] == key) tile = tiles[s].get();
      if (tile == nullptr) {
        keys[next_slot] = key;
        tiles[next_slot] = GetTile(key);
        tile = tiles[next_slot].get();
        next_slot = (next_slot + 1) % kLocal;
      }
      const float* p0 = tile->ptr<float>(lj) + li;
      const float* p1 = tile->ptr<float>(lj + 1) + li;
      const float top = p0[0] + wx * (p0[1] - p0[0]);
      const float bottom = p1[0] + wx * (p1[1] - p1[0]);
      reflectance[k] = top + wy * (bottom - top);
    }
  }

  double mean_reflectance() const override {
    std::call_once(mean_once_, [this] {
      const TilePtr tile = GetTile(TileKey{0, 0});
      mean_ = cv::mean(*tile)[0];
    });
    return mean_;
  }

 protected:
  // Fills a square CV_32F canvas (zero-initialized) whose texel (0, 0) has global index (gi0, gj0).
  virtual void RenderTile(std::int64_t gi0, std::int64_t gj0, cv::Mat* tile) const = 0;
  // Reference mean the contrast scales around (the design mean of the kind).
  virtual double design_mean() const = 0;
  const TextureOptions& options() const { return options_; }

 private:
  TilePtr GetTile(const TileKey& key) const {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      auto it = cache_.find(key);
      if (it != cache_.end()) {
        lru_.splice(lru_.begin(), lru_, it->second.second);
        return it->second.first;
      }
    }
    // Generate outside the lock; two threads may build the same tile, which is harmless (identical content).
    // Rendered with a margin and cropped: OpenCV's polygon rasterization differs near a clipping border, so the
    // texels a tile shares with its neighbour must be interior on both canvases to come out identical.
    constexpr int kMargin = 8;
    const int n = options_.tile_texels + 1;
    cv::Mat canvas(n + 2 * kMargin, n + 2 * kMargin, CV_32F, cv::Scalar(0.0));
    RenderTile(key.tx * options_.tile_texels - kMargin, key.ty * options_.tile_texels - kMargin, &canvas);
    auto tile = std::make_shared<cv::Mat>(canvas(cv::Rect(kMargin, kMargin, n, n)).clone());
    if (options_.contrast != 1.0) {
      const double m = design_mean();
      tile->convertTo(*tile, CV_32F, options_.contrast, m * (1.0 - options_.contrast));
    }
    cv::min(*tile, 1.0, *tile);
    cv::max(*tile, 0.0, *tile);
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = cache_.find(key);
    if (it != cache_.end()) return it->second.first;
    lru_.push_front(key);
    cache_.emplace(key, std::make_pair(TilePtr(tile), lru_.begin()));
    while (static_cast<int>(cache_.size()) > options_.max_cached_tiles) {
      cache_.erase(lru_.back());
      lru_.pop_back();
    }
    return tile;
  }

  TextureOptions options_;
  mutable std::mutex mutex_;
  mutable std::list<TileKey> lru_;
  mutable std::unordered_map<TileKey, std::pair<TilePtr, std::list<TileKey>::iterator>, TileKeyHash> cache_;
  mutable std::once_flag mean_once_;
  mutable double mean_ = 0.5;
};

int CellTexels(double cell_mm, double texel_mm) {
  return std::max(1, static_cast<int>(std::lround(cell_mm / texel_mm)));
}

// Speckled sheet vinyl: a mottled base with fine, low-contrast speckles (mostly darker than the base).
class SpeckleTexture : public ProceduralTexture {
 public:
  explicit SpeckleTexture(const TextureOptions& o) : ProceduralTexture(o) {
    speckles_.seed = HashCombine(o.seed, 11);
    speckles_.cell_mm = 0.8;
    speckles_.mean_per_cell = 1.8;
    speckles_.min_radius_mm = 0.06;
    speckles_.max_radius_mm = 0.32;
    speckles_.base = kBase;
    speckles_.min_delta = 0.05;
    speckles_.max_delta = 0.16;
    speckles_.dark_fraction = 0.7;
  }

 protected:
  static constexpr double kBase = 0.58;
  double design_mean() const override { return kBase - 0.01; }
  void RenderTile(std::int64_t gi0, std::int64_t gj0, cv::Mat* tile) const override {
    const double t = options().texel_mm;
    tile->setTo(kBase);
    DrawLayer(speckles_, t, gi0, gj0, tile);
    const std::uint64_t s = options().seed;
    AddValueNoise(HashCombine(s, 1), CellTexels(4.0, t), 0.035f, gi0, gj0, tile);
    AddValueNoise(HashCombine(s, 2), CellTexels(0.9, t), 0.02f, gi0, gj0, tile);
    AddValueNoise(HashCombine(s, 3), CellTexels(0.12, t), 0.015f, gi0, gj0, tile);
  }

 private:
  FeatureLayer speckles_;
};

// Terrazzo: marble and glass chips from ~0.15 mm to ~12 mm across, many tones, in a fine-grained cement matrix.
class TerrazzoTexture : public ProceduralTexture {
 public:
  explicit TerrazzoTexture(const TextureOptions& o) : ProceduralTexture(o) {
    const std::vector<double> palette = {0.08, 0.18, 0.3, 0.42, 0.5, 0.7, 0.82, 0.93};
    FeatureLayer big;
    big.seed = HashCombine(o.seed, 21);
    big.cell_mm = 5.0;
    big.mean_per_cell = 1.0;
    big.min_radius_mm = 1.0;
    big.max_radius_mm = 6.0;
    big.min_vertices = 5;
    big.max_vertices = 9;
    big.palette = palette;
    big.jitter = 0.05;
    FeatureLayer medium = big;
    medium.seed = HashCombine(o.seed, 22);
    medium.cell_mm = 2.0;
    medium.mean_per_cell = 1.4;
    medium.min_radius_mm = 0.3;
    medium.max_radius_mm = 1.2;
    FeatureLayer small = medium;
    small.seed = HashCombine(o.seed, 23);
    small.cell_mm = 0.7;
    small.mean_per_cell = 1.3;
    small.min_radius_mm = 0.08;
    small.max_radius_mm = 0.35;
    small.min_vertices = 4;
    small.max_vertices = 7;
    layers_ = {big, medium, small};
  }

 protected:
  static constexpr double kMatrix = 0.62;
  double design_mean() const override { return 0.56; }
  void RenderTile(std::int64_t gi0, std::int64_t gj0, cv::Mat* tile) const override {
    const double t = options().texel_mm;
    const std::uint64_t s = options().seed;
    tile->setTo(kMatrix);
    AddValueNoise(HashCombine(s, 1), CellTexels(2.5, t), 0.03f, gi0, gj0, tile);
    for (const FeatureLayer& layer : layers_) DrawLayer(layer, t, gi0, gj0, tile);
    // Surface grain over matrix and chips alike (polish marks, pores).
    AddValueNoise(HashCombine(s, 2), CellTexels(0.12, t), 0.03f, gi0, gj0, tile);
  }

 private:
  std::vector<FeatureLayer> layers_;
};

// Epoxy flake: a base coat almost hidden under overlapping flat flakes of a few tones.
class EpoxyFlakeTexture : public ProceduralTexture {
 public:
  explicit EpoxyFlakeTexture(const TextureOptions& o) : ProceduralTexture(o) {
    flakes_.seed = HashCombine(o.seed, 31);
    flakes_.cell_mm = 2.5;
    flakes_.mean_per_cell = 5.0;
    flakes_.min_radius_mm = 0.5;
    flakes_.max_radius_mm = 2.5;
    flakes_.min_vertices = 4;
    flakes_.max_vertices = 7;
    flakes_.roundness = 0.45;
    flakes_.palette = {0.12, 0.4, 0.68, 0.9};
    flakes_.jitter = 0.04;
  }

 protected:
  double design_mean() const override { return 0.52; }
  void RenderTile(std::int64_t gi0, std::int64_t gj0, cv::Mat* tile) const override {
    const double t = options().texel_mm;
    tile->setTo(0.35);
    DrawLayer(flakes_, t, gi0, gj0, tile);
    AddValueNoise(HashCombine(options().seed, 2), CellTexels(0.1, t), 0.015f, gi0, gj0, tile);
  }

 private:
  FeatureLayer flakes_;
};

// A grey photo repeated over the floor; pixel (c, r) of the photo covers world [c, c+1) x [r, r+1) * mm_per_px
// with image rows going toward -Y (as if the photo were laid on the floor, seen from above, top edge forward).
class PhotoTexture : public FloorTexture {
 public:
  explicit PhotoTexture(const TextureOptions& o) : mm_per_px_(o.photo_mm_per_px) {
    cv::Mat image = cv::imread(o.photo_path, cv::IMREAD_GRAYSCALE);
    if (image.empty()) throw std::runtime_error(o.photo_path + ": cannot read the photo texture image");
    if (image.cols < 2 || image.rows < 2) throw std::runtime_error(o.photo_path + ": photo is smaller than 2x2 px");
    image.convertTo(photo_, CV_32F, 1.0 / 255.0);
    const double m = cv::mean(photo_)[0];
    if (o.contrast != 1.0) photo_.convertTo(photo_, CV_32F, o.contrast, m * (1.0 - o.contrast));
    cv::min(photo_, 1.0, photo_);
    cv::max(photo_, 0.0, photo_);
    mean_ = cv::mean(photo_)[0];
  }
  void Sample(const double* x_mm, const double* y_mm, int n, float* reflectance) const override {
    const int w = photo_.cols, h = photo_.rows;
    for (int k = 0; k < n; ++k) {
      const double fx = x_mm[k] / mm_per_px_ - 0.5, fy = -y_mm[k] / mm_per_px_ - 0.5;
      if (!(std::abs(fx) < 1e15 && std::abs(fy) < 1e15)) {
        reflectance[k] = 0.0f;
        continue;
      }
      const double fi = std::floor(fx), fj = std::floor(fy);
      const auto i0 = static_cast<int>(FloorDiv(static_cast<std::int64_t>(fi), w) * -w + static_cast<std::int64_t>(fi));
      const auto j0 = static_cast<int>(FloorDiv(static_cast<std::int64_t>(fj), h) * -h + static_cast<std::int64_t>(fj));
      const int i1 = (i0 + 1) % w, j1 = (j0 + 1) % h;
      const float wx = static_cast<float>(fx - fi), wy = static_cast<float>(fy - fj);
      const float* r0 = photo_.ptr<float>(j0);
      const float* r1 = photo_.ptr<float>(j1);
      const float top = r0[i0] + wx * (r0[i1] - r0[i0]);
      const float bottom = r1[i0] + wx * (r1[i1] - r1[i0]);
      reflectance[k] = top + wy * (bottom - top);
    }
  }
  double mean_reflectance() const override { return mean_; }

 private:
  cv::Mat photo_;
  double mm_per_px_;
  double mean_ = 0.5;
};

bool InsidePolygon(const std::vector<Eigen::Vector2d>& polygon, double x, double y) {
  bool inside = false;
  const std::size_t n = polygon.size();
  for (std::size_t i = 0, j = n - 1; i < n; j = i++) {
    const Eigen::Vector2d& a = polygon[i];
    const Eigen::Vector2d& b = polygon[j];
    if ((a.y() > y) != (b.y() > y)) {
      const double x_cross = a.x() + (y - a.y()) * (b.x() - a.x()) / (b.y() - a.y());
      if (x < x_cross) inside = !inside;
    }
  }
  return inside;
}

}  // namespace

std::unique_ptr<FloorTexture> MakeFloorTexture(const TextureOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument("texture options: " + error);
  switch (options.kind) {
    case TextureKind::kSpeckle: return std::make_unique<SpeckleTexture>(options);
    case TextureKind::kTerrazzo: return std::make_unique<TerrazzoTexture>(options);
    case TextureKind::kEpoxyFlake: return std::make_unique<EpoxyFlakeTexture>(options);
    case TextureKind::kPhoto: return std::make_unique<PhotoTexture>(options);
    case TextureKind::kUniform: return std::make_unique<UniformTexture>(options.uniform_reflectance);
  }
  throw std::invalid_argument("texture options: unknown kind");
}

void UniformTexture::Sample(const double*, const double*, int n, float* reflectance) const {
  std::fill(reflectance, reflectance + n, reflectance_);
}

DotTexture::DotTexture(std::vector<Dot> dots, double background_reflectance)
    : dots_(std::move(dots)), background_(static_cast<float>(background_reflectance)) {}

void DotTexture::Sample(const double* x_mm, const double* y_mm, int n, float* reflectance) const {
  for (int k = 0; k < n; ++k) {
    float value = background_;
    for (const Dot& dot : dots_) {
      const double dx = x_mm[k] - dot.center_world_mm.x(), dy = y_mm[k] - dot.center_world_mm.y();
      if (dx * dx + dy * dy < dot.radius_mm * dot.radius_mm) value = static_cast<float>(dot.reflectance);
    }
    reflectance[k] = value;
  }
}

OverlaidTexture::OverlaidTexture(const FloorTexture& base, std::vector<FloorPatch> patches) : base_(base) {
  for (FloorPatch& patch : patches) {
    if (patch.polygon_world_mm.size() < 3) throw std::invalid_argument("FloorPatch needs at least 3 vertices");
    Prepared prepared;
    prepared.min_mm = prepared.max_mm = patch.polygon_world_mm.front();
    for (const Eigen::Vector2d& p : patch.polygon_world_mm) {
      prepared.min_mm = prepared.min_mm.cwiseMin(p);
      prepared.max_mm = prepared.max_mm.cwiseMax(p);
    }
    prepared.patch = std::move(patch);
    patches_.push_back(std::move(prepared));
  }
}

int OverlaidTexture::PatchAt(double x_mm, double y_mm) const {
  for (int i = static_cast<int>(patches_.size()) - 1; i >= 0; --i) {
    const Prepared& p = patches_[static_cast<std::size_t>(i)];
    if (x_mm < p.min_mm.x() || x_mm > p.max_mm.x() || y_mm < p.min_mm.y() || y_mm > p.max_mm.y()) continue;
    if (InsidePolygon(p.patch.polygon_world_mm, x_mm, y_mm)) return i;
  }
  return -1;
}

void OverlaidTexture::Sample(const double* x_mm, const double* y_mm, int n, float* reflectance) const {
  base_.Sample(x_mm, y_mm, n, reflectance);
  if (patches_.empty()) return;
  for (int k = 0; k < n; ++k) {
    const int index = PatchAt(x_mm[k], y_mm[k]);
    if (index < 0) continue;
    const FloorPatch& patch = patches_[static_cast<std::size_t>(index)].patch;
    double value = patch.reflectance;
    if (patch.grain > 0.0) {
      // Fibre grain: value noise with a 0.3 mm cell, evaluated analytically (no tiles needed for a few patches).
      const double fx = x_mm[k] / 0.3, fy = y_mm[k] / 0.3;
      const double fi = std::floor(fx), fj = std::floor(fy);
      const auto i = static_cast<std::int64_t>(fi), j = static_cast<std::int64_t>(fj);
      const float wx = Smooth(static_cast<float>(fx - fi)), wy = Smooth(static_cast<float>(fy - fj));
      const float a = LatticeValue(patch.seed, i, j), b = LatticeValue(patch.seed, i + 1, j);
      const float c = LatticeValue(patch.seed, i, j + 1), d = LatticeValue(patch.seed, i + 1, j + 1);
      const float top = a + wx * (b - a), bottom = c + wx * (d - c);
      value += patch.grain * (top + wy * (bottom - top));
    }
    reflectance[k] = static_cast<float>(std::clamp(value, 0.0, 1.0));
  }
}

}  // namespace optix::sim
