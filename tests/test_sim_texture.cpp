// Floor textures: seeded, seamless across tiles, independent of cache order, no repetition over metres.
#include "optix/sim/floor_texture.hpp"

#include <catch2/catch.hpp>
#include <opencv2/imgcodecs.hpp>

#include <cmath>
#include <cstdio>
#include <vector>

using namespace optix::sim;

namespace {

std::vector<float> Patch(const FloorTexture& t, double x0, double y0, int n, double step) {
  std::vector<double> xs, ys;
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      xs.push_back(x0 + i * step);
      ys.push_back(y0 + j * step);
    }
  std::vector<float> values(xs.size());
  t.Sample(xs.data(), ys.data(), static_cast<int>(xs.size()), values.data());
  return values;
}

double Correlation(const std::vector<float>& a, const std::vector<float>& b) {
  double ma = 0, mb = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    ma += a[i];
    mb += b[i];
  }
  ma /= a.size();
  mb /= b.size();
  double sab = 0, saa = 0, sbb = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    sab += (a[i] - ma) * (b[i] - mb);
    saa += (a[i] - ma) * (a[i] - ma);
    sbb += (b[i] - mb) * (b[i] - mb);
  }
  return sab / std::sqrt(saa * sbb);
}

double StdDev(const std::vector<float>& a) {
  double m = 0, s = 0;
  for (float v : a) m += v;
  m /= a.size();
  for (float v : a) s += (v - m) * (v - m);
  return std::sqrt(s / a.size());
}

}  // namespace

TEST_CASE("procedural textures are seeded, in 0..1, and have texture", "[sim][texture]") {
  for (TextureKind kind : {TextureKind::kSpeckle, TextureKind::kTerrazzo, TextureKind::kEpoxyFlake}) {
    INFO(TextureKindName(kind));
    TextureOptions o;
    o.kind = kind;
    o.seed = 11;
    const auto a = MakeFloorTexture(o), b = MakeFloorTexture(o);
    const auto pa = Patch(*a, -3.3, 7.7, 64, 0.13), pb = Patch(*b, -3.3, 7.7, 64, 0.13);
    CHECK(pa == pb);
    for (float v : pa) {
      CHECK(v >= 0.0f);
      CHECK(v <= 1.0f);
    }
    CHECK(StdDev(pa) > 0.01);
    o.seed = 12;
    CHECK(Correlation(pa, Patch(*MakeFloorTexture(o), -3.3, 7.7, 64, 0.13)) < 0.3);
    CHECK(a->mean_reflectance() > 0.2);
    CHECK(a->mean_reflectance() < 0.8);
  }
  // Speckled vinyl is the low-contrast one.
  TextureOptions speckle, terrazzo;
  speckle.kind = TextureKind::kSpeckle;
  terrazzo.kind = TextureKind::kTerrazzo;
  CHECK(StdDev(Patch(*MakeFloorTexture(speckle), 0, 0, 100, 0.2)) <
        StdDev(Patch(*MakeFloorTexture(terrazzo), 0, 0, 100, 0.2)));
}

TEST_CASE("tiles join without seams and do not depend on the cache", "[sim][texture]") {
  TextureOptions o;
  o.kind = TextureKind::kTerrazzo;
  o.max_cached_tiles = 4;  // forces evictions
  const auto t = MakeFloorTexture(o);
  const double tile_mm = o.tile_texels * o.texel_mm;
  // Across a tile edge the texture is as continuous as inside a tile: the step over 1e-6 mm is tiny.
  for (int k = -3; k <= 3; ++k) {
    const double edge = k * tile_mm;
    for (double y : {0.37, 5.1, -7.9}) {
      CHECK(std::abs(t->SampleAt(edge - 1e-6, y) - t->SampleAt(edge + 1e-6, y)) < 1e-3);
      CHECK(std::abs(t->SampleAt(y, edge - 1e-6) - t->SampleAt(y, edge + 1e-6)) < 1e-3);
    }
  }
  const auto first = Patch(*t, 1.0, 1.0, 40, 0.31);
  Patch(*t, 5000.0, -3000.0, 40, 0.5);  // visit far away tiles, evicting the first ones
  CHECK(Patch(*t, 1.0, 1.0, 40, 0.31) == first);
}

TEST_CASE("no repetition over several metres", "[sim][texture]") {
  TextureOptions o;
  o.kind = TextureKind::kSpeckle;
  const auto t = MakeFloorTexture(o);
  const auto here = Patch(*t, 0.0, 0.0, 60, 0.1);
  for (double d : {10.24, 20.48, 102.4, 1000.0, 3500.0}) {
    INFO("offset " << d << " mm");
    CHECK(std::abs(Correlation(here, Patch(*t, d, 0.0, 60, 0.1))) < 0.3);
    CHECK(std::abs(Correlation(here, Patch(*t, 0.0, -d, 60, 0.1))) < 0.3);
  }
}

TEST_CASE("photo texture tiles the image in world units, a bad file names itself", "[sim][texture]") {
  cv::Mat photo(20, 30, CV_8U);
  for (int r = 0; r < photo.rows; ++r)
    for (int c = 0; c < photo.cols; ++c) photo.at<unsigned char>(r, c) = static_cast<unsigned char>((r * 7 + c * 3) % 256);
  const std::string path = "test_sim_texture_photo.png";
  REQUIRE(cv::imwrite(path, photo));
  TextureOptions o;
  o.kind = TextureKind::kPhoto;
  o.photo_path = path;
  o.photo_mm_per_px = 0.5;
  const auto t = MakeFloorTexture(o);
  // Pixel (c, r) centre sits at world (0.5 (c + 1/2), -0.5 (r + 1/2)); the photo repeats every 15 x 10 mm.
  CHECK(t->SampleAt(0.5 * 4.5, -0.5 * 2.5) == Approx((2 * 7 + 4 * 3) / 255.0).margin(1e-6));
  CHECK(t->SampleAt(0.5 * 4.5 + 15.0, -0.5 * 2.5 - 10.0) == Approx((2 * 7 + 4 * 3) / 255.0).margin(1e-6));
  std::remove(path.c_str());
  o.photo_path = "does_not_exist.png";
  try {
    MakeFloorTexture(o);
    FAIL("no exception");
  } catch (const std::runtime_error& e) {
    CHECK(std::string(e.what()).find("does_not_exist.png") != std::string::npos);
  }
  o.photo_path.clear();
  CHECK_THROWS_AS(MakeFloorTexture(o), std::invalid_argument);
}

TEST_CASE("dot and uniform textures are exact", "[sim][texture]") {
  const DotTexture dots({{Eigen::Vector2d(10.0, -5.0), 2.0, 0.9}}, 0.1);
  CHECK(dots.SampleAt(10.0, -5.0) == Approx(0.9));
  CHECK(dots.SampleAt(11.99, -5.0) == Approx(0.9));
  CHECK(dots.SampleAt(12.01, -5.0) == Approx(0.1));
  const UniformTexture grey(0.25);
  CHECK(grey.SampleAt(1e5, -1e5) == Approx(0.25));
  TextureKind kind;
  CHECK(ParseTextureKind("epoxy", &kind));
  CHECK(kind == TextureKind::kEpoxyFlake);
  CHECK_FALSE(ParseTextureKind("marble", &kind));
}
