// Floor textures for the simulator: reflectance as a function of a point on the floor, in world millimetres.
//
// Procedural textures (speckled vinyl, terrazzo, epoxy flake) are generated in square tiles on demand and kept in
// a bounded cache. Every texel is a function of the seed and its global texel index only, so tiles join without
// seams, the order of generation does not matter (threads, cache evictions), and a path of many metres never
// repeats. A user photo is tiled in world units (it repeats with its own period, which is the user's choice).
// Analytic textures (dots, uniform) give exact ground truth for geometry tests.
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace optix::sim {

/// Floor reflectance field in the world frame (X right, Y forward, mm). Implementations are thread-safe.
class FloorTexture {
 public:
  virtual ~FloorTexture() = default;
  /// Reflectance in [0, 1] at n world points (x_mm[i], y_mm[i]); written to reflectance[i].
  virtual void Sample(const double* x_mm, const double* y_mm, int n, float* reflectance) const = 0;
  /// Mean reflectance over a large area (what a textureless patch of the same floor would look like).
  virtual double mean_reflectance() const = 0;
  /// Reflectance at one world point (convenience; Sample is the fast path).
  double SampleAt(double x_mm, double y_mm) const {
    float value = 0.0f;
    Sample(&x_mm, &y_mm, 1, &value);
    return value;
  }
};

enum class TextureKind {
  kSpeckle,     ///< speckled sheet vinyl: fine, low-contrast speckles on a mottled base
  kTerrazzo,    ///< chips of many sizes and tones in a fine-grained matrix
  kEpoxyFlake,  ///< overlapping flat flakes of a few tones on a base coat
  kPhoto,       ///< a user photo tiled in world units
  kUniform,     ///< constant reflectance (no texture at all)
};

/// "speckle", "terrazzo", "epoxy", "photo", "uniform".
const char* TextureKindName(TextureKind kind);
/// Parses the names above; false for anything else.
bool ParseTextureKind(const std::string& name, TextureKind* kind);

struct TextureOptions {
  TextureKind kind = TextureKind::kTerrazzo;
  /// Seed of the procedural pattern; the same seed gives the same floor.
  std::uint64_t seed = 1;
  /// Texel pitch of procedural tiles, mm. Keep it below about a third of a camera pixel's footprint.
  double texel_mm = 0.04;
  /// Tile edge in texels (procedural kinds).
  int tile_texels = 256;
  /// Tiles kept in the cache; the least recently used is dropped beyond this (each is ~tile_texels^2 floats,
  /// 264 KB at 256). Keep it above the tiles one frame touches, or every frame regenerates all of them (LRU over a
  /// scan larger than the cache always misses): the thesis camera at 170 mm with the default texel touches about
  /// 1,200 tiles (0.2 s a frame once cached, 3 s a frame regenerating); the default holds 1,536 (at most ~400 MB).
  int max_cached_tiles = 1536;
  /// Contrast around the texture's mean: 1 = as designed, 0 = uniform, >1 = stronger.
  double contrast = 1.0;
  /// Reflectance of kUniform, and the mean that contrast scales around is the texture's own.
  double uniform_reflectance = 0.5;
  /// kPhoto: the image file (any format OpenCV reads; converted to grey) and its scale on the floor.
  std::string photo_path;
  double photo_mm_per_px = 0.1;

  /// True when usable; otherwise a one-line reason naming the field.
  bool IsValid(std::string* error) const;
};

/// Builds the texture. Throws std::invalid_argument for invalid options and std::runtime_error (naming the file)
/// when the photo cannot be read.
std::unique_ptr<FloorTexture> MakeFloorTexture(const TextureOptions& options);

/// Constant reflectance.
class UniformTexture : public FloorTexture {
 public:
  explicit UniformTexture(double reflectance) : reflectance_(static_cast<float>(reflectance)) {}
  void Sample(const double* x_mm, const double* y_mm, int n, float* reflectance) const override;
  double mean_reflectance() const override { return reflectance_; }

 private:
  float reflectance_;
};

/// Discs with hard edges on a uniform background: exact, analytic ground truth for geometry tests.
class DotTexture : public FloorTexture {
 public:
  struct Dot {
    Eigen::Vector2d center_world_mm = Eigen::Vector2d::Zero();
    double radius_mm = 1.0;
    double reflectance = 1.0;
  };
  DotTexture(std::vector<Dot> dots, double background_reflectance);
  void Sample(const double* x_mm, const double* y_mm, int n, float* reflectance) const override;
  double mean_reflectance() const override { return background_; }
  const std::vector<Dot>& dots() const { return dots_; }

 private:
  std::vector<Dot> dots_;
  float background_;
};

/// A flat object lying on (or painted on) the floor: it moves with the floor in the image.
struct FloorPatch {
  /// Outline in world mm (any simple polygon, either orientation).
  std::vector<Eigen::Vector2d> polygon_world_mm;
  /// Reflectance inside.
  double reflectance = 0.9;
  /// Amplitude of a faint fibre grain inside (paper), reflectance units; 0 = perfectly uniform.
  double grain = 0.0;
  /// Seed of the grain.
  std::uint64_t seed = 0;
};

/// A base texture with patches drawn over it in order (paper sheets, blood-like spots, textureless patches).
/// Holds a reference to the base texture, which must outlive it.
class OverlaidTexture : public FloorTexture {
 public:
  OverlaidTexture(const FloorTexture& base, std::vector<FloorPatch> patches);
  void Sample(const double* x_mm, const double* y_mm, int n, float* reflectance) const override;
  double mean_reflectance() const override { return base_.mean_reflectance(); }
  /// Index of the topmost patch covering a world point, or -1.
  int PatchAt(double x_mm, double y_mm) const;

 private:
  struct Prepared {
    FloorPatch patch;
    Eigen::Vector2d min_mm, max_mm;
  };
  const FloorTexture& base_;
  std::vector<Prepared> patches_;
};

}  // namespace optix::sim
