/* Compile-only check: optix_c.h is valid ISO C90 (built with -std=c90 -pedantic as part of the test suite). */
#include "optix/optix_c.h"

int optix_c89_header_check(void);

int optix_c89_header_check(void) {
  optix_options options;
  optix_result result;
  optix_options_init(&options);
  result.status = OPTIX_STATUS_OK;
  return result.status + (int)options.struct_size + OPTIX_VERSION_MAJOR + OPTIX_C_API_VERSION;
}
