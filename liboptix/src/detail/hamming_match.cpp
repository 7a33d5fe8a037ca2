// Nearest descriptors by Hamming distance (hamming_match.hpp).
#include "detail/hamming_match.hpp"

#include <cstdint>
#include <cstring>
#include <vector>

#if (defined(__x86_64__) || defined(__i386__)) && (defined(__GNUC__) || defined(__clang__))
#include <immintrin.h>
#endif

namespace optix::detail {

namespace {

// Hamming distance of 256-bit descriptors. Without the POPCNT instruction enabled, __builtin_popcountll compiles
// to a library call (__popcountdi2) on x86, which dominated matching. The scans are therefore compiled per ISA on
// x86 with GCC / Clang (baseline, target("popcnt"), and AVX-512 VPOPCNTDQ for the all-rows scan), chosen once at
// run time from CPUID; the always-inline distance is expanded inside each, so each clone uses its instructions.
// Other architectures (and compilers) build the portable scans only.
#if (defined(__x86_64__) || defined(__i386__)) && (defined(__GNUC__) || defined(__clang__))
#define OPTIX_POPCNT_DISPATCH 1
#define OPTIX_ALWAYS_INLINE __attribute__((always_inline)) inline
#else
#define OPTIX_ALWAYS_INLINE inline
#endif

OPTIX_ALWAYS_INLINE int Hamming256(const unsigned char* a, const unsigned char* b) {
  int bits = 0;
  for (int k = 0; k < 32; k += 8) {
    std::uint64_t wa, wb;
    std::memcpy(&wa, a + k, 8);
    std::memcpy(&wb, b + k, 8);
    bits += __builtin_popcountll(wa ^ wb);
  }
  return bits;
}

OPTIX_ALWAYS_INLINE void ScanBody(const unsigned char* query, const cv::Mat& train, const int* indices, int count,
                                  BestTwo* out) {
  for (int k = 0; k < count; ++k) {
    const int t = indices ? indices[k] : k;
    const int d = Hamming256(query, train.ptr<unsigned char>(t));
    if (d < out->best_d) {
      out->second_d = out->best_d;
      out->best_d = d;
      out->best = t;
    } else if (d < out->second_d) {
      out->second_d = d;
    }
  }
}

void ScanPortable(const unsigned char* query, const cv::Mat& train, const int* indices, int count, BestTwo* out) {
  ScanBody(query, train, indices, count, out);
}

void ScanAllPortable(const cv::Mat& query, const cv::Mat& train, BestTwo* out) {
  for (int q = 0; q < query.rows; ++q) ScanBody(query.ptr<unsigned char>(q), train, nullptr, train.rows, &out[q]);
}

#ifdef OPTIX_POPCNT_DISPATCH
__attribute__((target("popcnt"))) void ScanPopcnt(const unsigned char* query, const cv::Mat& train,
                                                  const int* indices, int count, BestTwo* out) {
  ScanBody(query, train, indices, count, out);
}

__attribute__((target("popcnt"))) void ScanAllPopcnt(const cv::Mat& query, const cv::Mat& train, BestTwo* out) {
  for (int q = 0; q < query.rows; ++q) ScanBody(query.ptr<unsigned char>(q), train, nullptr, train.rows, &out[q]);
}

// Eight train rows per step: the train descriptors transposed to four arrays of 64-bit words (word k of rows
// 0..n-1), padded to a multiple of 8, so one 512-bit load holds word k of eight rows. Each of the eight lanes keeps
// the best two of its rows (t = lane mod 8) in the sequential scan's order; the lanes are merged at the end. Both
// definitions (best: the lowest index of the smallest distance; second_d: the second smallest distance) do not
// depend on the order the rows are visited in, so the result is ScanBody's.
__attribute__((target("avx512f,avx512vpopcntdq"))) void ScanAllAvx512(const cv::Mat& query, const cv::Mat& train,
                                                                      BestTwo* out) {
  const int n = train.rows, padded = (n + 7) / 8 * 8;
  std::vector<std::uint64_t> words(static_cast<std::size_t>(4) * padded, 0);
  for (int t = 0; t < n; ++t) {
    const unsigned char* row = train.ptr<unsigned char>(t);
    for (int k = 0; k < 4; ++k) std::memcpy(&words[static_cast<std::size_t>(k) * padded + t], row + 8 * k, 8);
  }
  const std::uint64_t* w0 = words.data();
  const std::uint64_t* w1 = w0 + padded;
  const std::uint64_t* w2 = w1 + padded;
  const std::uint64_t* w3 = w2 + padded;
  const __m512i none = _mm512_set1_epi64(1 << 20);
  const __m512i lane = _mm512_set_epi64(7, 6, 5, 4, 3, 2, 1, 0);
  const __m512i eight = _mm512_set1_epi64(8);
  for (int q = 0; q < query.rows; ++q) {
    std::uint64_t qw[4];
    std::memcpy(qw, query.ptr<unsigned char>(q), 32);
    const __m512i q0 = _mm512_set1_epi64(static_cast<long long>(qw[0]));
    const __m512i q1 = _mm512_set1_epi64(static_cast<long long>(qw[1]));
    const __m512i q2 = _mm512_set1_epi64(static_cast<long long>(qw[2]));
    const __m512i q3 = _mm512_set1_epi64(static_cast<long long>(qw[3]));
    __m512i best_d = none, second_d = none, best_i = _mm512_set1_epi64(-1), index = lane;
    for (int t = 0; t < padded; t += 8) {
      __m512i d = _mm512_popcnt_epi64(_mm512_xor_si512(q0, _mm512_loadu_si512(w0 + t)));
      d = _mm512_add_epi64(d, _mm512_popcnt_epi64(_mm512_xor_si512(q1, _mm512_loadu_si512(w1 + t))));
      d = _mm512_add_epi64(d, _mm512_popcnt_epi64(_mm512_xor_si512(q2, _mm512_loadu_si512(w2 + t))));
      d = _mm512_add_epi64(d, _mm512_popcnt_epi64(_mm512_xor_si512(q3, _mm512_loadu_si512(w3 + t))));
      if (t + 8 > n) d = _mm512_mask_mov_epi64(d, _mm512_cmpge_epi64_mask(index, _mm512_set1_epi64(n)), none);
      // Per lane, ScanBody's update: a smaller distance moves the best to second, else it may become the second.
      const __mmask8 better = _mm512_cmplt_epi64_mask(d, best_d);
      const __mmask8 second_better = _mm512_cmplt_epi64_mask(d, second_d);
      second_d = _mm512_mask_mov_epi64(_mm512_mask_mov_epi64(second_d, second_better, d), better, best_d);
      best_d = _mm512_mask_mov_epi64(best_d, better, d);
      best_i = _mm512_mask_mov_epi64(best_i, better, index);
      index = _mm512_add_epi64(index, eight);
    }
    alignas(64) long long bd[8], sd[8], bi[8];
    _mm512_store_si512(bd, best_d);
    _mm512_store_si512(sd, second_d);
    _mm512_store_si512(bi, best_i);
    int l_best = 0;
    for (int l = 1; l < 8; ++l)
      if (bd[l] < bd[l_best] || (bd[l] == bd[l_best] && bi[l] >= 0 && (bi[l_best] < 0 || bi[l] < bi[l_best]))) l_best = l;
    long long second = sd[l_best];
    for (int l = 0; l < 8; ++l) {
      if (l != l_best && bd[l] < second) second = bd[l];
      if (sd[l] < second) second = sd[l];
    }
    out[q].best = static_cast<int>(bi[l_best]);
    out[q].best_d = static_cast<int>(bd[l_best]);
    out[q].second_d = static_cast<int>(second);
  }
}
#endif

using ScanFunction = void (*)(const unsigned char*, const cv::Mat&, const int*, int, BestTwo*);
using ScanAllFunction = void (*)(const cv::Mat&, const cv::Mat&, BestTwo*);

ScanFunction PickScan() {
#ifdef OPTIX_POPCNT_DISPATCH
  __builtin_cpu_init();
  if (__builtin_cpu_supports("popcnt")) return ScanPopcnt;
#endif
  return ScanPortable;
}

ScanAllFunction PickScanAll() {
#ifdef OPTIX_POPCNT_DISPATCH
  __builtin_cpu_init();
  if (__builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vpopcntdq")) return ScanAllAvx512;
  if (__builtin_cpu_supports("popcnt")) return ScanAllPopcnt;
#endif
  return ScanAllPortable;
}

}  // namespace

void ScanCandidates(const unsigned char* query, const cv::Mat& train, const int* indices, int count, BestTwo* out) {
  static const ScanFunction scan = PickScan();
  scan(query, train, indices, count, out);
}

void ScanAll(const cv::Mat& query, const cv::Mat& train, BestTwo* out) {
  static const ScanAllFunction scan = PickScanAll();
  scan(query, train, out);
}

}  // namespace optix::detail
