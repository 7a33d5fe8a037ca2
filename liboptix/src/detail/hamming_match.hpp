// The two nearest 256-bit descriptors (Hamming distance) of a query among train rows: the inner loop of
// MatchFeatures (features.cpp), compiled per instruction set and chosen once at run time.
#pragma once

#include <opencv2/core.hpp>

namespace optix::detail {

/// The nearest train row of a query and the two smallest distances (bits). Ties: best is the lowest row index of
/// the smallest distance, second_d the second smallest of all distances (equal to best_d when it occurs twice);
/// 1 << 20 where there is no such row.
struct BestTwo {
  int best = -1;
  int best_d = 1 << 20;
  int second_d = 1 << 20;
};

/// Best two of the train rows indices[0..count) (train: N x 32 CV_8U) for one query descriptor (32 bytes).
void ScanCandidates(const unsigned char* query, const cv::Mat& train, const int* indices, int count, BestTwo* out);

/// Best two of all train rows for every query row (query, train: N x 32 CV_8U); out[query.rows]. The same results
/// as ScanCandidates over every row, in a fraction of the time where the CPU has 512-bit popcounts (AVX-512
/// VPOPCNTDQ: eight train rows per step).
void ScanAll(const cv::Mat& query, const cv::Mat& train, BestTwo* out);

}  // namespace optix::detail
