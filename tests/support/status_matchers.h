// EXPECT_OK / ASSERT_OK for rapidplan::Status and grpc::Status: on failure they print the
// expression, the code and the status's message, which a bare EXPECT_TRUE(s.ok()) leaves out.
//   ASSERT_OK(LoadSceneJson(path, &scene));
//   EXPECT_OK(stub->Plan(&context, request, &response));
#pragma once

#include <string>

#include <gtest/gtest.h>

#include "kernels/status.h"

namespace rapidplan::testing {


inline std::string DescribeStatus(const Status& status) {
  return std::string(ToString(status.code())) + ": " + status.message();
}

// Any status with error_code() and error_message() (grpc::Status), without including gRPC here.
template <typename GrpcStatus>
auto DescribeStatus(const GrpcStatus& status) -> decltype(status.error_message(), std::string()) {
  return "gRPC code " + std::to_string(static_cast<int>(status.error_code())) + ": " +
         status.error_message();
}

template <typename AnyStatus>
::testing::AssertionResult StatusIsOk(const char* expression, const AnyStatus& status) {
  if (status.ok()) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << expression << " is not OK: " << DescribeStatus(status);
}

}  // namespace rapidplan::testing

#define EXPECT_OK(expression) EXPECT_PRED_FORMAT1(::rapidplan::testing::StatusIsOk, expression)
#define ASSERT_OK(expression) ASSERT_PRED_FORMAT1(::rapidplan::testing::StatusIsOk, expression)
