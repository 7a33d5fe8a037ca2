// optix::version(): the version compiled into the library (generated version.hpp).
#include "optix/version.hpp"

namespace optix {

const char* version() { return OPTIX_VERSION_STRING; }
int version_major() { return OPTIX_VERSION_MAJOR; }
int version_minor() { return OPTIX_VERSION_MINOR; }
int version_patch() { return OPTIX_VERSION_PATCH; }

}  // namespace optix
