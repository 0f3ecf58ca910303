// Status and StatusOr: what a caller reads back, and how a Status prints.
#include "kernels/status.h"

#include <memory>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

namespace rapidplan {
namespace {

StatusOr<int> Half(int x) {
  if (x % 2) return Status::InvalidArgument("x is odd, got " + std::to_string(x));
  return x / 2;
}

TEST(StatusTest, PrintsCodeAndMessage) {
  std::ostringstream out;
  out << Status::InvalidArgument("limits.radius must not be negative, got -1") << "|"
      << Status::Ok();
  EXPECT_EQ(out.str(), "INVALID_ARGUMENT: limits.radius must not be negative, got -1|OK");
}

TEST(StatusOrTest, HoldsAValueOrWhyNot) {
  const StatusOr<int> four = Half(8);
  ASSERT_TRUE(four.ok());
  EXPECT_TRUE(four.status().ok());
  EXPECT_EQ(*four, 4);
  const StatusOr<int> odd = Half(3);
  EXPECT_FALSE(odd.ok());
  EXPECT_EQ(odd.status().code(), Status::Code::kInvalidArgument);
  EXPECT_EQ(odd.status().message(), "x is odd, got 3");
}

TEST(StatusOrTest, MovesOutMoveOnlyValues) {
  StatusOr<std::unique_ptr<int>> owned = std::make_unique<int>(7);
  ASSERT_TRUE(owned.ok());
  std::unique_ptr<int> taken = std::move(owned).value();
  EXPECT_EQ(*taken, 7);
}

}  // namespace
}  // namespace rapidplan
