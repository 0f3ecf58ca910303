#include "client/rpc.h"

#include <arpa/inet.h>
#include <netdb.h>
#include <netinet/in.h>
#include <sys/socket.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>

#include <grpcpp/create_channel.h>
#include <grpcpp/security/credentials.h>
#include <grpcpp/support/channel_arguments.h>

#include "kernels/text.h"

namespace rapidplan {

std::string ChannelTarget(const std::string& target, bool* balanced) {
  *balanced = false;
  if (target.rfind("dns:", 0) == 0) {
    *balanced = true;  // every resolved address, round robin
    return target;
  }
  if (target.find(',') == std::string::npos) return target;
  *balanced = true;
  if (target.rfind("ipv4:", 0) == 0 || target.rfind("ipv6:", 0) == 0) return target;
  return (target[0] == '[' ? "ipv6:" : "ipv4:") + target;
}

namespace {

ClientSecurity& Security() {
  static ClientSecurity security;
  return security;
}

}  // namespace

std::string LoadClientSecurity(const std::string& ca_file, const std::string& cert_file,
                               const std::string& key_file, const std::string& token_file,
                               ClientSecurity* out) {
  *out = ClientSecurity{};
  if (cert_file.empty() != key_file.empty()) {
    return cert_file.empty() ? "--tls-key needs --tls-cert" : "--tls-cert needs --tls-key";
  }
  const std::pair<const char*, std::pair<const std::string*, std::string*>> files[] = {
      {"--tls-ca", {&ca_file, &out->ca_pem}},
      {"--tls-cert", {&cert_file, &out->cert_pem}},
      {"--tls-key", {&key_file, &out->key_pem}}};
  for (const auto& [flag, io] : files) {
    if (io.first->empty()) continue;
    if (!ReadFile(*io.first, io.second).ok()) {
      return std::string(flag) + ": cannot read " + *io.first;
    }
    if (io.second->find("-----BEGIN") == std::string::npos) {
      return std::string(flag) + ": " + *io.first + " is not a PEM file";
    }
  }
  if (!token_file.empty()) {
    std::string text;
    if (!ReadFile(token_file, &text).ok()) return "--token-file: cannot read " + token_file;
    out->token = Trim(text);
    if (out->token.empty()) return "--token-file: " + token_file + " is empty";
  } else if (const char* env = std::getenv("RAPIDPLAN_TOKEN")) {
    out->token = Trim(env);
  }
  if (out->token.find_first_of("\r\n") != std::string::npos) {
    return "the token must be one line";
  }
  return "";
}

void SetClientSecurity(const ClientSecurity& security) { Security() = security; }
const ClientSecurity& GetClientSecurity() { return Security(); }

void PrepareCall(grpc::ClientContext* context, double deadline_ms) {
  SetDeadlineFromNow(context, deadline_ms);
  const std::string& token = Security().token;
  if (!token.empty()) context->AddMetadata("authorization", "Bearer " + token);
}

std::shared_ptr<grpc::Channel> MakeChannel(const std::string& target, bool own_connection,
                                           const std::string& authority) {
  grpc::ChannelArguments args;
  if (own_connection) args.SetInt(GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1);
  if (!authority.empty()) {
    args.SetString(GRPC_ARG_DEFAULT_AUTHORITY, authority);
    if (Security().tls()) {
      const size_t colon = authority.rfind(':');
      args.SetSslTargetNameOverride(authority.substr(0, colon));
    }
  }
  bool balanced = false;
  const std::string channel_target = ChannelTarget(target, &balanced);
  if (balanced) args.SetServiceConfigJSON(R"({"loadBalancingConfig":[{"round_robin":{}}]})");
  const ClientSecurity& security = Security();
  if (security.tls()) {
    grpc::SslCredentialsOptions ssl;
    ssl.pem_root_certs = security.ca_pem;
    ssl.pem_cert_chain = security.cert_pem;
    ssl.pem_private_key = security.key_pem;
    return grpc::CreateCustomChannel(channel_target, grpc::SslCredentials(ssl), args);
  }
  return grpc::CreateCustomChannel(channel_target, grpc::InsecureChannelCredentials(), args);
}

std::vector<std::string> ServerTargets(const std::string& target, std::string* authority,
                                       std::string* error) {
  authority->clear();
  error->clear();
  auto split = [](const std::string& list, const std::string& prefix) {
    std::vector<std::string> out;
    size_t begin = 0;
    for (;;) {
      const size_t end = list.find(',', begin);
      const std::string item = Trim(list.substr(begin, end - begin));
      if (!item.empty()) out.push_back(prefix + item);
      if (end == std::string::npos) return out;
      begin = end + 1;
    }
  };
  for (const char* scheme : {"ipv4:", "ipv6:"}) {
    if (target.rfind(scheme, 0) == 0) return split(target.substr(5), scheme);
  }
  if (target.rfind("dns:", 0) == 0) {
    std::string name = target.substr(4);
    if (name.rfind("//", 0) == 0) {
      const size_t slash = name.find('/', 2);
      if (slash != 2 || slash == std::string::npos) return {};  // its own DNS server: gRPC's
      name = name.substr(3);
    }
    const size_t colon = name.rfind(':');
    if (colon == std::string::npos || name.find(']') != std::string::npos) return {};
    const std::string host = name.substr(0, colon), port = name.substr(colon + 1);
    addrinfo hints{};
    hints.ai_family = AF_UNSPEC;
    hints.ai_socktype = SOCK_STREAM;
    addrinfo* found = nullptr;
    if (const int rc = getaddrinfo(host.c_str(), port.c_str(), &hints, &found); rc != 0) {
      *error = target + ": " + gai_strerror(rc);
      return {};
    }
    std::vector<std::string> out;
    for (const addrinfo* a = found; a; a = a->ai_next) {
      char ip[INET6_ADDRSTRLEN] = "";
      const void* where = a->ai_family == AF_INET
                              ? static_cast<const void*>(
                                    &reinterpret_cast<const sockaddr_in*>(a->ai_addr)->sin_addr)
                              : static_cast<const void*>(
                                    &reinterpret_cast<const sockaddr_in6*>(a->ai_addr)->sin6_addr);
      if (!inet_ntop(a->ai_family, where, ip, sizeof ip)) continue;
      const std::string address = a->ai_family == AF_INET ? "ipv4:" + std::string(ip) + ":" + port
                                                          : "ipv6:[" + std::string(ip) + "]:" + port;
      if (std::find(out.begin(), out.end(), address) == out.end()) out.push_back(address);
    }
    freeaddrinfo(found);
    if (out.empty()) *error = target + ": no addresses";
    else *authority = name;
    return out;
  }
  if (target.find("://") != std::string::npos || target.rfind("unix:", 0) == 0) return {};
  return split(target, "");
}

void SetDeadlineFromNow(grpc::ClientContext* context, double deadline_ms) {
  context->set_deadline(std::chrono::system_clock::now() +
                        std::chrono::duration_cast<std::chrono::system_clock::duration>(
                            std::chrono::duration<double, std::milli>(deadline_ms)));
}

std::string StatusCodeName(grpc::StatusCode code) {
  switch (code) {
    case grpc::StatusCode::OK: return "OK";
    case grpc::StatusCode::CANCELLED: return "CANCELLED";
    case grpc::StatusCode::UNKNOWN: return "UNKNOWN";
    case grpc::StatusCode::INVALID_ARGUMENT: return "INVALID_ARGUMENT";
    case grpc::StatusCode::DEADLINE_EXCEEDED: return "DEADLINE_EXCEEDED";
    case grpc::StatusCode::NOT_FOUND: return "NOT_FOUND";
    case grpc::StatusCode::ALREADY_EXISTS: return "ALREADY_EXISTS";
    case grpc::StatusCode::PERMISSION_DENIED: return "PERMISSION_DENIED";
    case grpc::StatusCode::RESOURCE_EXHAUSTED: return "RESOURCE_EXHAUSTED";
    case grpc::StatusCode::FAILED_PRECONDITION: return "FAILED_PRECONDITION";
    case grpc::StatusCode::ABORTED: return "ABORTED";
    case grpc::StatusCode::OUT_OF_RANGE: return "OUT_OF_RANGE";
    case grpc::StatusCode::UNIMPLEMENTED: return "UNIMPLEMENTED";
    case grpc::StatusCode::INTERNAL: return "INTERNAL";
    case grpc::StatusCode::UNAVAILABLE: return "UNAVAILABLE";
    case grpc::StatusCode::DATA_LOSS: return "DATA_LOSS";
    case grpc::StatusCode::UNAUTHENTICATED: return "UNAUTHENTICATED";
    default: break;
  }
  return "CODE_" + std::to_string(static_cast<int>(code));
}

std::string FormatRpcError(const grpc::Status& status) {
  return StatusCodeName(status.error_code()) + ": " + status.error_message();
}

}  // namespace rapidplan
