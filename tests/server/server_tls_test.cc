// TLS, mutual TLS and the bearer token, end to end: certificates are made at test time with the
// openssl binary (a CA, a server certificate for localhost / 127.0.0.1, a client certificate), the
// real server is started with them, and real clients connect over loopback.
#include <stdlib.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>

#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/grpcpp.h>
#include <grpcpp/security/credentials.h>
#include <gtest/gtest.h>

#include "tests/support/http.h"
#include "tests/support/server_calls.h"
#include "tests/support/server_process.h"
#include "tests/support/temp_files.h"
#include "tests/support/status_matchers.h"

namespace rapidplan {
namespace {

using namespace std::chrono_literals;
using testing::ServerProcess;

int Run(const std::string& command) {
  const int status = std::system((command + " >/dev/null 2>&1").c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

// A CA, and server and client certificates it signs (P-256 keys, one day), in a fresh directory.
class Certificates {
 public:
  Certificates() {
    const std::string d = dir_.path() + "/";
    const std::string key = "-newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes";
    ok_ = Run("openssl req -x509 " + key + " -keyout " + d + "ca.key -out " + d +
              "ca.pem -days 1 -subj /CN=rapidplan-test-ca") == 0;
    ok_ = ok_ && Sign("server", "localhost",
                      "subjectAltName=DNS:localhost,IP:127.0.0.1\nextendedKeyUsage=serverAuth\n");
    ok_ = ok_ && Sign("client", "rapidplan-test-client", "extendedKeyUsage=clientAuth\n");
    // A second CA whose client certificate the server must refuse.
    ok_ = ok_ && Run("openssl req -x509 " + key + " -keyout " + d + "other.key -out " + d +
                     "other.pem -days 1 -subj /CN=someone-else") == 0;
    std::ofstream(d + "token") << "s3cret-token\n";
  }
  bool ok() const { return ok_; }
  std::string Path(const std::string& name) const { return dir_.Path(name); }

 private:
  bool Sign(const std::string& name, const std::string& cn, const std::string& extensions) {
    const std::string d = dir_.path() + "/";
    std::ofstream(d + name + ".ext") << extensions;
    return Run("openssl req -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes -keyout " + d +
               name + ".key -out " + d + name + ".csr -subj /CN=" + cn) == 0 &&
           Run("openssl x509 -req -in " + d + name + ".csr -CA " + d + "ca.pem -CAkey " + d +
               "ca.key -CAcreateserial -days 1 -out " + d + name + ".pem -extfile " + d + name +
               ".ext") == 0;
  }
  testing::TempDir dir_;
  bool ok_ = false;
};

class TlsTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { certificates_ = new Certificates(); }
  static void TearDownTestSuite() { delete certificates_; }

  // A TLS channel that checks the server against the test CA (name localhost), optionally
  // presenting the client certificate `client` ("client" or "other").
  std::shared_ptr<grpc::Channel> TlsChannel(const ServerProcess& server,
                                            const std::string& client = "") {
    grpc::SslCredentialsOptions options;
    options.pem_root_certs = testing::ReadFile(certificates_->Path("ca.pem"));
    if (!client.empty()) {
      options.pem_private_key = testing::ReadFile(certificates_->Path(client + ".key"));
      options.pem_cert_chain = testing::ReadFile(certificates_->Path(client + ".pem"));
    }
    grpc::ChannelArguments args;
    args.SetSslTargetNameOverride("localhost");
    return grpc::CreateCustomChannel(server.address(), grpc::SslCredentials(options), args);
  }

  static grpc::Status Plan(const std::shared_ptr<grpc::Channel>& channel,
                           const std::string& token = "") {
    auto stub = v1::Planner::NewStub(channel);
    grpc::ClientContext context;
    context.set_deadline(testing::In(5s));
    if (!token.empty()) context.AddMetadata("authorization", "Bearer " + token);
    v1::PlanResponse response;
    return stub->Plan(&context, testing::ScenarioRequest(1), &response);
  }

  std::vector<std::string> TlsFlags() const {
    return {"--tls-cert", certificates_->Path("server.pem"), "--tls-key",
            certificates_->Path("server.key")};
  }

  static Certificates* certificates_;
};

Certificates* TlsTest::certificates_ = nullptr;

TEST_F(TlsTest, TlsServerRefusesPlaintextAndServesTlsClients) {
  ASSERT_TRUE(certificates_->ok()) << "openssl could not make the test certificates";
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, TlsFlags());
  ASSERT_FALSE(server.address().empty());
  EXPECT_FALSE(Plan(grpc::CreateChannel(server.address(), grpc::InsecureChannelCredentials())).ok());
  const grpc::Status status = Plan(TlsChannel(server));
  EXPECT_OK(status);
  // The same with the IP address in the certificate's SAN, no name override.
  grpc::SslCredentialsOptions options;
  options.pem_root_certs = testing::ReadFile(certificates_->Path("ca.pem"));
  EXPECT_OK(Plan(grpc::CreateChannel(server.address(), grpc::SslCredentials(options))));
}

// The listener's recovery after a descriptor flood (server_limits_test) holds on a TLS port:
// the rebuilt server has the same credentials.
TEST_F(TlsTest, ATlsServerListensAgainAfterAFlood) {
  ASSERT_TRUE(certificates_->ok()) << "openssl could not make the test certificates";
  std::vector<std::string> flags = TlsFlags();
  flags.insert(flags.end(), {"--listener-probe-ms", "200"});
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, flags);
  ASSERT_FALSE(server.address().empty());
  const std::shared_ptr<grpc::Channel> channel = TlsChannel(server);
  auto status_of = [&] { return testing::HealthStatus(channel); };
  const std::string kServing = "SERVING", kNotServing = "NOT_SERVING";
  ASSERT_EQ(status_of(), kServing);
  std::vector<int> flood;
  ASSERT_TRUE(testing::FloodUnderLimit(server.pid(), server.address(), 128, 200, &flood));
  ASSERT_TRUE(testing::Eventually([&] { return status_of() == kNotServing; }));
  for (int fd : flood) close(fd);
  EXPECT_TRUE(testing::Eventually([&] { return status_of() == kServing; }));
  grpc::SslCredentialsOptions options;
  options.pem_root_certs = testing::ReadFile(certificates_->Path("ca.pem"));
  grpc::ChannelArguments own;  // a new connection, not one from gRPC's shared pool
  own.SetInt(GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1);
  own.SetSslTargetNameOverride("localhost");
  EXPECT_OK(Plan(grpc::CreateCustomChannel(server.address(), grpc::SslCredentials(options), own)));
}

TEST_F(TlsTest, MutualTlsRequiresAClientCertificateFromTheGivenCa) {
  ASSERT_TRUE(certificates_->ok());
  std::vector<std::string> flags = TlsFlags();
  flags.insert(flags.end(), {"--tls-client-ca", certificates_->Path("ca.pem")});
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, flags);
  ASSERT_FALSE(server.address().empty());
  EXPECT_FALSE(Plan(TlsChannel(server)).ok());           // no client certificate
  EXPECT_FALSE(Plan(TlsChannel(server, "other")).ok());  // signed by another CA
  const grpc::Status status = Plan(TlsChannel(server, "client"));
  EXPECT_OK(status);
}

TEST_F(TlsTest, BearerTokenFromAFileIsChecked) {
  ASSERT_TRUE(certificates_->ok());
  std::vector<std::string> flags = TlsFlags();
  flags.insert(flags.end(), {"--token-file", certificates_->Path("token")});
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, flags);
  ASSERT_FALSE(server.address().empty());
  const auto channel = TlsChannel(server);
  grpc::Status s = Plan(channel);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAUTHENTICATED) << s.error_message();
  EXPECT_NE(s.error_message().find("authorization: Bearer"), std::string::npos) << s.error_message();
  s = Plan(channel, "wrong-token");
  EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAUTHENTICATED) << s.error_message();
  s = Plan(channel, "s3cret-token-and-more");
  EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAUTHENTICATED) << s.error_message();
  s = Plan(channel, "s3cret-token");
  EXPECT_OK(s);

  // Health checks need no token (load balancers probe without one).
  std::string reply;
  EXPECT_OK(testing::HealthCheck(channel, &reply));
}

TEST_F(TlsTest, BearerTokenFromTheEnvironmentIsChecked) {
  ASSERT_TRUE(certificates_->ok());
  ServerProcess server(RAPIDPLAN_SERVER_BINARY, TlsFlags(), {"RAPIDPLAN_TOKEN=env-token"});
  ASSERT_FALSE(server.address().empty());
  const auto channel = TlsChannel(server);
  EXPECT_EQ(Plan(channel).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(Plan(channel, "s3cret-token").error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_OK(Plan(channel, "env-token"));
}

// Runs the server with `flags` and returns its exit code and output (it must refuse to start).
std::pair<int, std::string> RunRefused(const std::string& flags) {
  const std::string listen = flags.find("--listen") == std::string::npos ? "--listen 127.0.0.1:0 " : "";
  return testing::RunServerToExit(RAPIDPLAN_SERVER_BINARY, listen + flags);
}

TEST_F(TlsTest, InconsistentSecurityFlagsAreRefusedAtStart) {
  ASSERT_TRUE(certificates_->ok());
  auto [code, out] = RunRefused("--tls-cert " + certificates_->Path("server.pem"));
  EXPECT_EQ(code, 2);
  EXPECT_NE(out.find("--tls-cert and --tls-key go together"), std::string::npos) << out;
  std::tie(code, out) = RunRefused("--token-file " + certificates_->Path("token"));
  EXPECT_EQ(code, 2);
  EXPECT_NE(out.find("needs TLS"), std::string::npos) << out;
  std::tie(code, out) = RunRefused("--tls-client-ca " + certificates_->Path("ca.pem"));
  EXPECT_EQ(code, 2);
  EXPECT_NE(out.find("--tls-client-ca needs --tls-cert"), std::string::npos) << out;
  std::tie(code, out) = RunRefused("--tls-cert " + certificates_->Path("token") + " --tls-key " +
                                   certificates_->Path("server.key"));
  EXPECT_EQ(code, 2);
  EXPECT_NE(out.find("holds no PEM certificate"), std::string::npos) << out;
  // A key that does not match the certificate: gRPC cannot build the credentials.
  std::tie(code, out) = RunRefused("--tls-cert " + certificates_->Path("server.pem") +
                                   " --tls-key " + certificates_->Path("client.key"));
  EXPECT_EQ(code, 1);
  EXPECT_NE(out.find("matching PEM certificate chain and key"), std::string::npos) << out;
  // TLS does not lift the loopback rule.
  std::tie(code, out) = RunRefused("--listen 0.0.0.0:0 --tls-cert " +
                                   certificates_->Path("server.pem") + " --tls-key " +
                                   certificates_->Path("server.key"));
  EXPECT_EQ(code, 2);
  EXPECT_NE(out.find("pass --allow-remote"), std::string::npos) << out;
}

}  // namespace
}  // namespace rapidplan
