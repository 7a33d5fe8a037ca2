// Reading one image file with a one-line error instead of a codec's own messages.
//
// cv::imread hands a damaged PNG to libpng, whose default error handler prints "libpng error: ..." on stderr
// before OpenCV returns an empty image, and a truncated JPEG decodes "successfully" into a grey-filled image
// after libjpeg prints a warning. ReadImageFile checks the container first (PNG: every chunk inside the file
// with a matching CRC, up to IEND; JPEG: start and end markers present) and only then decodes the bytes with
// cv::imdecode, so a truncated or corrupt file gives one message and no codec output. Other formats are
// decoded as they are.
#pragma once

#include <opencv2/core.hpp>

#include <string>

namespace optix {

/// Reads and decodes the image at path with cv::imdecode flags (cv::IMREAD_UNCHANGED, cv::IMREAD_GRAYSCALE,
/// ...). Returns the image, or an empty Mat with *error set to "PATH: problem" (one line) when the file is
/// missing, unreadable, empty, truncated, corrupt or not an image. Never prints.
cv::Mat ReadImageFile(const std::string& path, int flags, std::string* error);

}  // namespace optix
