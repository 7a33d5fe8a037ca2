// Atomic file replacement: a reader (or a crash) sees either the old file or the complete new one, never a
// half-written file. Used for calibration files, saved points and maps.
#pragma once

#include <stdexcept>
#include <string>

namespace optix {

/// Thrown when a file cannot be read or written; what() names the file and the system error.
class FileError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Writes bytes to path atomically: a temporary file in the same directory is written, fsync'ed and renamed
/// over path, then the directory is fsync'ed so the rename itself survives a power loss. On failure the
/// temporary file is removed, path is untouched, and FileError is thrown. POSIX only.
void WriteFileAtomically(const std::string& path, const std::string& bytes);

/// Reads a whole file into a string. Throws FileError naming the file when it cannot be read.
std::string ReadFileToString(const std::string& path);

}  // namespace optix
