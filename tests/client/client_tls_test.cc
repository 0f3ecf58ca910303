// Client-side TLS, mutual TLS and bearer tokens (client/rpc.h) against a real gRPC server on a
// loopback port that serves GetServerInfo over TLS with certificates made by openssl for the test.
// The project's server gains TLS in its own work; this server only answers GetServerInfo, with the
// authorization metadata and the client certificate's name it saw in `version`, so the test can
// see what the client sent.
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>

#include <grpcpp/grpcpp.h>
#include <grpcpp/security/server_credentials.h>
#include <gtest/gtest.h>

#include "client/rpc.h"
#include "tests/support/process.h"
#include "tests/support/temp_files.h"
#include "rapidplan/v1/planner.grpc.pb.h"

namespace rapidplan {
namespace {

using testing::ReadFile;

class EchoInfo final : public v1::Planner::Service {
  grpc::Status GetServerInfo(grpc::ServerContext* context, const v1::GetServerInfoRequest*,
                             v1::ServerInfo* info) override {
    std::string auth = "none", peer = "none";
    const auto it = context->client_metadata().find("authorization");
    if (it != context->client_metadata().end()) auth = std::string(it->second.data(), it->second.size());
    for (const auto& name : context->auth_context()->FindPropertyValues("x509_common_name")) {
      peer = std::string(name.data(), name.size());
    }
    info->set_version("auth=" + auth + ";peer=" + peer);
    return grpc::Status::OK;
  }
};

class TlsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (std::system("command -v openssl >/dev/null 2>&1") != 0) GTEST_SKIP() << "openssl is absent";
    dir_ = std::make_unique<testing::TempDir>();
    ASSERT_TRUE(dir_->ok());
    std::ofstream(Path("san.ext")) << "subjectAltName=IP:127.0.0.1,DNS:localhost\n";
    const std::string d = dir_->path();
    const std::string script =
        "cd '" + d + "' && "
        "openssl req -x509 -newkey rsa:2048 -nodes -keyout ca.key -out ca.pem -days 1 "
        "-subj /CN=test-ca && "
        "openssl req -newkey rsa:2048 -nodes -keyout server.key -out server.csr -subj /CN=localhost && "
        "openssl x509 -req -in server.csr -CA ca.pem -CAkey ca.key -CAcreateserial -out server.pem "
        "-days 1 -extfile san.ext && "
        "openssl req -newkey rsa:2048 -nodes -keyout client.key -out client.csr -subj /CN=vehicle-7 && "
        "openssl x509 -req -in client.csr -CA ca.pem -CAkey ca.key -CAcreateserial -out client.pem "
        "-days 1 && printf 's3cret-token\\n' > token";
    ASSERT_EQ(std::system(("(" + script + ") >/dev/null 2>&1").c_str()), 0) << "openssl failed";
  }
  void TearDown() override {
    if (server_) server_->Shutdown();
    SetClientSecurity(ClientSecurity{});
    dir_.reset();
  }

  // Starts the TLS server; `require_client_cert` for mutual TLS.
  std::string StartServer(bool require_client_cert) {
    grpc::SslServerCredentialsOptions options(
        require_client_cert ? GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY
                            : GRPC_SSL_DONT_REQUEST_CLIENT_CERTIFICATE);
    options.pem_root_certs = ReadFile(Path("ca.pem"));
    options.pem_key_cert_pairs.push_back({ReadFile(Path("server.key")), ReadFile(Path("server.pem"))});
    grpc::ServerBuilder builder;
    int port = 0;
    builder.AddListeningPort("127.0.0.1:0", grpc::SslServerCredentials(options), &port);
    builder.RegisterService(&service_);
    server_ = builder.BuildAndStart();
    return "127.0.0.1:" + std::to_string(port);
  }

  // GetServerInfo's version, or "error: ..." .
  std::string Call(const std::string& target) {
    auto stub = v1::Planner::NewStub(MakeChannel(target, /*own_connection=*/true));
    grpc::ClientContext context;
    PrepareCall(&context, 5000);
    v1::ServerInfo info;
    const grpc::Status status = stub->GetServerInfo(&context, v1::GetServerInfoRequest(), &info);
    return status.ok() ? info.version() : "error: " + FormatRpcError(status);
  }

  std::string Path(const char* name) const { return dir_->Path(name); }

  std::unique_ptr<testing::TempDir> dir_;  // made in SetUp, after the openssl check
  EchoInfo service_;
  std::unique_ptr<grpc::Server> server_;
};

TEST_F(TlsTest, TlsWithTheCaAndABearerToken) {
  const std::string target = StartServer(false);
  ClientSecurity security;
  ASSERT_EQ(LoadClientSecurity(Path("ca.pem"), "", "", Path("token"), &security), "");
  EXPECT_EQ(security.token, "s3cret-token");
  SetClientSecurity(security);
  EXPECT_EQ(Call(target), "auth=Bearer s3cret-token;peer=none");
}

TEST_F(TlsTest, PlaintextCannotTalkToATlsServer) {
  const std::string target = StartServer(false);
  SetClientSecurity(ClientSecurity{});
  EXPECT_EQ(Call(target).rfind("error: UNAVAILABLE", 0), 0u);
}

TEST_F(TlsTest, MutualTlsSendsTheClientCertificate) {
  const std::string target = StartServer(true);
  ClientSecurity security;
  ASSERT_EQ(LoadClientSecurity(Path("ca.pem"), "", "", "", &security), "");
  SetClientSecurity(security);
  EXPECT_EQ(Call(target).rfind("error: UNAVAILABLE", 0), 0u) << "no client certificate: refused";
  ASSERT_EQ(LoadClientSecurity(Path("ca.pem"), Path("client.pem"), Path("client.key"), "", &security), "");
  SetClientSecurity(security);
  EXPECT_EQ(Call(target), "auth=none;peer=vehicle-7");
}

TEST_F(TlsTest, TheTokenComesFromTheEnvironmentWithoutAFile) {
  const std::string target = StartServer(false);
  setenv("RAPIDPLAN_TOKEN", "from-env", 1);
  ClientSecurity security;
  ASSERT_EQ(LoadClientSecurity(Path("ca.pem"), "", "", "", &security), "");
  unsetenv("RAPIDPLAN_TOKEN");
  SetClientSecurity(security);
  EXPECT_EQ(Call(target), "auth=Bearer from-env;peer=none");
}

// A dns: name's address as a label job dials it (ServerTargets): the channel to the address
// carries the name as authority, and TLS checks the certificate against the name.
TEST_F(TlsTest, AResolvedNamesAddressIsVerifiedAgainstTheName) {
  const std::string target = StartServer(false);
  ClientSecurity security;
  ASSERT_EQ(LoadClientSecurity(Path("ca.pem"), "", "", "", &security), "");
  SetClientSecurity(security);
  const std::string port = target.substr(target.rfind(':') + 1);
  std::string authority, error;
  const std::vector<std::string> targets =
      ServerTargets("dns:///localhost:" + port, &authority, &error);
  ASSERT_FALSE(targets.empty()) << error;
  auto stub = v1::Planner::NewStub(MakeChannel(targets[0], /*own_connection=*/true, authority));
  grpc::ClientContext context;
  PrepareCall(&context, 5000);
  v1::ServerInfo info;
  const grpc::Status status = stub->GetServerInfo(&context, v1::GetServerInfoRequest(), &info);
  EXPECT_TRUE(status.ok()) << FormatRpcError(status);
  // Another name than the certificate's is refused.
  auto wrong = v1::Planner::NewStub(
      MakeChannel(targets[0], /*own_connection=*/true, "planner.example:" + port));
  grpc::ClientContext wrong_context;
  PrepareCall(&wrong_context, 5000);
  EXPECT_EQ(wrong->GetServerInfo(&wrong_context, v1::GetServerInfoRequest(), &info).error_code(),
            grpc::StatusCode::UNAVAILABLE);
}

TEST_F(TlsTest, TheClientBinaryTakesTheFlags) {
  const std::string target = StartServer(true);
  const testing::ProcessResult run = testing::RunProcess(
      {RAPIDPLAN_CLIENT_BINARY, "info", "--target", target, "--tls-ca", Path("ca.pem"), "--tls-cert",
       Path("client.pem"), "--tls-key", Path("client.key"), "--token-file", Path("token")});
  const std::string out = run.output();
  EXPECT_EQ(run.exit_code, 0) << out;
  EXPECT_NE(out.find("auth=Bearer s3cret-token;peer=vehicle-7"), std::string::npos) << out;
}

TEST(LoadClientSecurity, ErrorsNameTheFlag) {
  ClientSecurity s;
  EXPECT_EQ(LoadClientSecurity("", "a.pem", "", "", &s), "--tls-cert needs --tls-key");
  EXPECT_EQ(LoadClientSecurity("", "", "a.key", "", &s), "--tls-key needs --tls-cert");
  EXPECT_NE(LoadClientSecurity("/nonexistent/ca.pem", "", "", "", &s).find("--tls-ca: cannot read"),
            std::string::npos);
  const std::string not_pem = testing::TempPath("not.pem");
  std::ofstream(not_pem) << "hello\n";
  EXPECT_NE(LoadClientSecurity(not_pem, "", "", "", &s).find("is not a PEM file"), std::string::npos);
  std::ofstream(not_pem) << "\n  \n";
  EXPECT_NE(LoadClientSecurity("", "", "", not_pem, &s).find("--token-file"), std::string::npos);
  std::remove(not_pem.c_str());
  EXPECT_EQ(LoadClientSecurity("", "", "", "", &s), "");
  EXPECT_FALSE(s.tls());
}

}  // namespace
}  // namespace rapidplan
