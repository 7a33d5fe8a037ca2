// Base64 (RFC 4648, standard alphabet, padded) for binary blobs inside JSON files, and FNV-1a 64-bit hashing
// for checksums and fingerprints. Private to liboptix.
#pragma once

#include <cstdint>
#include <string>

namespace optix::detail {

std::string Base64Encode(const std::string& bytes);
/// Returns false (leaving *bytes unspecified) on a character outside the alphabet or a bad length/padding.
bool Base64Decode(const std::string& text, std::string* bytes);

std::uint64_t Fnv1a64(const std::string& bytes);
/// 16 lowercase hex digits.
std::string Hex64(std::uint64_t value);

}  // namespace optix::detail
