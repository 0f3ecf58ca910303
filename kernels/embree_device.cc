#include "kernels/embree_device.h"

namespace rapidplan {

const char* EmbreeErrorName(RTCError code) {
  switch (code) {
    case RTC_ERROR_NONE: return "RTC_ERROR_NONE";
    case RTC_ERROR_UNKNOWN: return "RTC_ERROR_UNKNOWN";
    case RTC_ERROR_INVALID_ARGUMENT: return "RTC_ERROR_INVALID_ARGUMENT";
    case RTC_ERROR_INVALID_OPERATION: return "RTC_ERROR_INVALID_OPERATION";
    case RTC_ERROR_OUT_OF_MEMORY: return "RTC_ERROR_OUT_OF_MEMORY";
    case RTC_ERROR_UNSUPPORTED_CPU: return "RTC_ERROR_UNSUPPORTED_CPU";
    case RTC_ERROR_CANCELLED: return "RTC_ERROR_CANCELLED";
  }
  return "unknown RTCError";
}

Status CreateEmbreeDevice(EmbreeDevice* device) {
  device->reset(rtcNewDevice(nullptr));
  if (device->get() == nullptr) {
    return Status::Internal(std::string("embree: rtcNewDevice failed: ") +
                            EmbreeErrorName(rtcGetDeviceError(nullptr)));
  }
  return Status::Ok();
}

EmbreeErrorScope::EmbreeErrorScope(RTCDevice device) : device_(device) {
  rtcSetDeviceErrorFunction(device_, Record, this);
}

EmbreeErrorScope::~EmbreeErrorScope() { rtcSetDeviceErrorFunction(device_, nullptr, nullptr); }

void EmbreeErrorScope::Record(void* user, RTCError code, const char* message) {
  auto* scope = static_cast<EmbreeErrorScope*>(user);
  if (scope->first_message_.empty()) {
    scope->first_message_ = std::string(EmbreeErrorName(code)) + ": " + (message ? message : "");
  }
}

Status EmbreeErrorScope::Check(const std::string& step) const {
  const RTCError code = rtcGetDeviceError(device_);
  if (code == RTC_ERROR_NONE && first_message_.empty()) return Status::Ok();
  return Status::Internal("embree: " + step + " failed: " +
                          (first_message_.empty() ? EmbreeErrorName(code) : first_message_));
}

}  // namespace rapidplan
