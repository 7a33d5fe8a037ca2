// detail::ScanAll (the unguided matcher's all-rows scan; AVX-512 VPOPCNTDQ, eight train rows per step, where the
// CPU has it) gives detail::ScanCandidates' best two (the sequential scan) for every query: the nearest row (lowest
// index among equal distances), its distance and the second smallest distance, on seeded random descriptors with
// many ties (sparse bits) and without, for train sizes that fill 0..7 lanes of the last step.
#include "detail/hamming_match.hpp"

#include <catch2/catch.hpp>

#include <numeric>
#include <random>
#include <vector>

namespace {

// rows x 32 descriptors; each bit set with probability p (small p: many equal distances).
cv::Mat RandomDescriptors(int rows, double p, std::mt19937_64* rng) {
  cv::Mat d(rows, 32, CV_8U, cv::Scalar(0));
  std::bernoulli_distribution bit(p);
  for (int r = 0; r < rows; ++r)
    for (int b = 0; b < 256; ++b)
      if (bit(*rng)) d.at<unsigned char>(r, b / 8) |= static_cast<unsigned char>(1u << (b % 8));
  return d;
}

}  // namespace

TEST_CASE("ScanAll equals the sequential scan over every row") {
  std::mt19937_64 rng(20261214);
  int checked = 0;
  for (double p : {0.5, 0.05, 0.01}) {
    for (int nt : {1, 2, 7, 8, 9, 15, 16, 17, 63, 200, 1001}) {
      const cv::Mat train = RandomDescriptors(nt, p, &rng);
      cv::Mat query = RandomDescriptors(40, p, &rng);
      train.row(nt / 2).copyTo(query.row(0));  // an exact match (distance 0)
      if (nt > 3) {
        train.row(1).copyTo(train.row(nt - 1));  // the same row twice: best and second equal
        train.row(1).copyTo(query.row(1));
      }
      std::vector<optix::detail::BestTwo> all(static_cast<std::size_t>(query.rows));
      optix::detail::ScanAll(query, train, all.data());
      for (int q = 0; q < query.rows; ++q) {
        optix::detail::BestTwo one;
        optix::detail::ScanCandidates(query.ptr<unsigned char>(q), train, nullptr, nt, &one);
        INFO("p " << p << " train rows " << nt << " query " << q);
        CHECK(all[q].best == one.best);
        CHECK(all[q].best_d == one.best_d);
        CHECK(all[q].second_d == one.second_d);
        ++checked;
      }
      CHECK(all[0].best_d == 0);
      if (nt > 3) {  // row 1 twice (other rows may equal it too when bits are sparse)
        CHECK(all[1].best_d == 0);
        CHECK(all[1].second_d == 0);
      }
      if (nt == 1) CHECK(all[2].second_d == (1 << 20));
    }
  }
  CHECK(checked == 3 * 11 * 40);
}

TEST_CASE("ScanCandidates over an index list scans only those rows") {
  std::mt19937_64 rng(7);
  const cv::Mat train = RandomDescriptors(50, 0.5, &rng);
  const cv::Mat query = train.row(10).clone();
  std::vector<int> rows = {3, 40, 22};
  optix::detail::BestTwo found;
  optix::detail::ScanCandidates(query.ptr<unsigned char>(0), train, rows.data(), static_cast<int>(rows.size()),
                                &found);
  CHECK(found.best != 10);
  CHECK(found.best_d > 0);
  rows.push_back(10);
  optix::detail::BestTwo with;
  optix::detail::ScanCandidates(query.ptr<unsigned char>(0), train, rows.data(), static_cast<int>(rows.size()), &with);
  CHECK(with.best == 10);
  CHECK(with.best_d == 0);
  CHECK(with.second_d == found.best_d);
}
