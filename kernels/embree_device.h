// Embree objects as C++ owners, and Embree's errors as a Status: what the exact checkers
// (kernels/ground_truth.h, kernels/depth_ground_truth.h) need to build their scenes and to report
// a failure with Embree's own code and message.
//
// Example:
//   EmbreeDevice device;  // declared before the scenes built on it, so it is released last
//   EmbreeScene scene;
//   if (Status s = CreateEmbreeDevice(&device); !s.ok()) return s;
//   EmbreeErrorScope errors(device.get());
//   scene.reset(rtcNewScene(device.get()));
//   if (Status s = errors.Check("rtcNewScene"); !s.ok()) return s;
//   // ... geometry ...
//   rtcCommitScene(scene.get());
//   return errors.Check("rtcCommitScene");  // e.g. "embree: rtcCommitScene failed: RTC_ERROR_..."
#pragma once

#include <string>

#include <embree3/rtcore.h>

#include "kernels/status.h"

namespace rapidplan {

// "RTC_ERROR_OUT_OF_MEMORY" and so on.
const char* EmbreeErrorName(RTCError code);

// Owns one Embree object (an RTCDevice, an RTCScene): released on destruction or reset.
template <typename Handle, void (*Release)(Handle)>
class EmbreeHandle {
 public:
  EmbreeHandle() = default;
  ~EmbreeHandle() { reset(nullptr); }
  EmbreeHandle(const EmbreeHandle&) = delete;
  EmbreeHandle& operator=(const EmbreeHandle&) = delete;

  // Takes ownership of `handle` (may be null), releasing the one held before.
  void reset(Handle handle) {
    if (handle_ != nullptr) Release(handle_);
    handle_ = handle;
  }
  Handle get() const { return handle_; }

 private:
  Handle handle_ = nullptr;
};

using EmbreeDevice = EmbreeHandle<RTCDevice, rtcReleaseDevice>;
using EmbreeScene = EmbreeHandle<RTCScene, rtcReleaseScene>;

// A device with Embree's default configuration, into *device; Internal
// ("embree: rtcNewDevice failed: RTC_ERROR_...") when Embree refuses.
Status CreateEmbreeDevice(EmbreeDevice* device);

// While alive, the device's error callback records the first error message Embree reports, and
// Check turns the device's error state into a Status naming the failed step. Lives on the stack
// of the function that builds the scenes: the destructor detaches the callback (later errors, none
// expected from queries on committed scenes, stay in the device's error code).
class EmbreeErrorScope {
 public:
  explicit EmbreeErrorScope(RTCDevice device);
  ~EmbreeErrorScope();
  EmbreeErrorScope(const EmbreeErrorScope&) = delete;
  EmbreeErrorScope& operator=(const EmbreeErrorScope&) = delete;

  // Ok, or Internal "embree: <step> failed: <first message, else the device's error code>".
  Status Check(const std::string& step) const;
  RTCDevice device() const { return device_; }

 private:
  static void Record(void* user, RTCError code, const char* message);

  RTCDevice device_;
  std::string first_message_;
};

}  // namespace rapidplan
