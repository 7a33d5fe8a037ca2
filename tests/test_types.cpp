// Property tests for the SE(2) value type (types.hpp).
#include "optix/types.hpp"

#include <catch2/catch.hpp>

TEST_CASE("WrapAngleRad maps to (-pi, pi]", "[types]") {
  CHECK(optix::WrapAngleRad(optix::kPi) == Approx(optix::kPi));
  CHECK(optix::WrapAngleRad(-optix::kPi) == Approx(optix::kPi));
  CHECK(optix::WrapAngleDeg(-180.0) == Approx(180.0));
  CHECK(optix::WrapAngleDeg(540.0) == Approx(180.0));
  CHECK(optix::WrapAngleDeg(-190.0) == Approx(170.0));
}
