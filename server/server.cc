#include "server/server.h"

#include <fstream>
#include <sstream>

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/health_check_service_interface.h>

#include "absl/strings/str_cat.h"
#include "core/raster/cpu_rasterizer.h"
#include "core/util/file_io.h"
#include "proto/model_io.h"
#include "render/osmesa_renderer.h"
#include "server/daemon.h"
#include "server/fitting_service.h"

namespace scape::server {
namespace {

absl::StatusOr<std::string> ReadText(const std::string& path, const char* flag) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::InvalidArgumentError(absl::StrCat("--", flag, ": cannot read ", path));
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// "host:port" → host (brackets of IPv6 kept).
std::string HostOf(const std::string& address) {
  const size_t colon = address.rfind(':');
  return colon == std::string::npos ? address : address.substr(0, colon);
}

}  // namespace

SequenceFitOptions DefaultFitOptions(int threads) {
  SequenceFitOptions o;  // the defaults `scape fit` uses too
  o.cold.search.threads = o.track.search.threads = threads;
  return o;
}

absl::StatusOr<std::unique_ptr<ScapeServer>> ScapeServer::Start(
    const ServerConfig& config, std::shared_ptr<const ScapeModel> model) {
  if (absl::Status s = config.Validate(); !s.ok()) return s;
  std::unique_ptr<ScapeServer> server(new ScapeServer());
  auto d = std::make_unique<Daemon>(config);
  // The model, once.
  if (model) {
    d->engine.model_path = "(in process)";
  } else {
    auto loaded = LoadModel(config.model_path);
    if (!loaded.ok())
      return absl::InvalidArgumentError(absl::StrCat("--model: ", loaded.status().message()));
    model = std::make_shared<const ScapeModel>(std::move(*loaded));
    d->engine.model_path = config.model_path;
  }
  d->engine.model = model;
  d->engine.renderer_name = config.renderer;
  if (config.renderer == "osmesa") {
    auto r = OsmesaRenderer::Create();
    if (!r.ok())
      return absl::InvalidArgumentError(absl::StrCat("--renderer osmesa: ", r.status().message()));
    d->engine.renderer = std::shared_ptr<SilhouetteRenderer>(std::move(*r));
  } else {
    auto r = CpuRasterizer::Create();
    if (!r.ok()) return r.status();
    d->engine.renderer = std::shared_ptr<SilhouetteRenderer>(std::move(*r));
  }
  auto synth = Synthesizer::Create(model);
  if (!synth.ok()) return synth.status();
  d->engine.synthesizer = std::move(*synth);
  d->engine.defaults = DefaultFitOptions(config.default_fit_threads);
  d->engine.metrics = &d->metrics;
  if (!config.auth_token_file.empty()) {
    auto text = ReadText(config.auth_token_file, "auth-token-file");
    if (!text.ok()) return text.status();
    std::string token = text->substr(0, text->find_first_of("\r\n"));
    if (token.empty())
      return absl::InvalidArgumentError(
          absl::StrCat("--auth-token-file: ", config.auth_token_file, " has an empty first line"));
    d->token = token;
  }
  std::shared_ptr<grpc::ServerCredentials> credentials;
  if (!config.tls_cert_file.empty()) {
    auto cert = ReadText(config.tls_cert_file, "tls-cert");
    if (!cert.ok()) return cert.status();
    auto key = ReadText(config.tls_key_file, "tls-key");
    if (!key.ok()) return key.status();
    grpc::SslServerCredentialsOptions ssl(GRPC_SSL_DONT_REQUEST_CLIENT_CERTIFICATE);
    ssl.pem_key_cert_pairs.push_back({*key, *cert});
    if (!config.tls_client_ca_file.empty()) {
      auto ca = ReadText(config.tls_client_ca_file, "tls-client-ca");
      if (!ca.ok()) return ca.status();
      ssl.pem_root_certs = *ca;
      ssl.client_certificate_request = GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY;
    }
    credentials = grpc::SslServerCredentials(ssl);
  } else {
    credentials = grpc::InsecureServerCredentials();
  }
  d->fit_pool = std::make_unique<StrandExecutor>(config.WorkerThreads(), "fit");
  d->prep_pool = std::make_unique<StrandExecutor>(config.prep_threads, "prep");
  d->jobs = std::make_unique<JobManager>(&d->engine, d->fit_pool.get(), &d->slots,
                                         config.max_queued_jobs, config.max_retained_jobs);
  JobManager* jobs = d->jobs.get();
  d->slots.set_on_release([jobs] { jobs->StartQueued(); });
  server->service_ = std::make_unique<FittingService>(d.get());

  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  builder.AddListeningPort(config.listen_address, credentials, &server->port_);
  builder.RegisterService(server->service_.get());
  builder.SetMaxReceiveMessageSize(static_cast<int>(config.max_message_bytes));
  builder.SetMaxSendMessageSize(static_cast<int>(config.max_message_bytes));
  server->server_ = builder.BuildAndStart();
  if (!server->server_ || server->port_ == 0)
    return absl::UnavailableError(
        absl::StrCat("--listen-address: cannot listen on ", config.listen_address));
  server->host_ = HostOf(config.listen_address);
  if (grpc::HealthCheckServiceInterface* health = server->server_->GetHealthCheckService()) {
    health->SetServingStatus(true);
    health->SetServingStatus("scape.v1.ScapeFitter", true);
  }
  server->daemon_ = std::move(d);
  // Idle sessions are closed by a reaper that wakes a few times per timeout.
  ScapeServer* self = server.get();
  server->reaper_ = std::thread([self] {
    const double period = std::clamp(self->daemon_->config.idle_session_timeout_s / 4, 0.05, 5.0);
    std::unique_lock<std::mutex> lock(self->mu_);
    while (!self->stopping_) {
      self->cv_.wait_for(lock, std::chrono::duration<double>(period));
      if (self->stopping_) break;
      lock.unlock();
      for (const auto& s : self->daemon_->sessions.RemoveIdle(SteadyClock::now()))
        Log()->info("session={} closed after {:.1f} s idle (frames_fitted={})", s->id(),
                    self->daemon_->config.idle_session_timeout_s, s->frames_fitted());
      lock.lock();
    }
  });
  if (!config.port_file.empty()) {
    // Written whole, then renamed, so that a reader never sees a partial number.
    const std::string tmp = config.port_file + ".tmp";
    {
      std::ofstream out(tmp);
      out << server->port_ << "\n";
    }
    if (std::rename(tmp.c_str(), config.port_file.c_str()) != 0)
      Log()->warn("cannot write the port file {}", config.port_file);
  }
  Log()->info(
      "scaped listening on {}:{} ({}; model {}: {} vertices, {} betas; {} workers, {} fits "
      "at once, renderer {})",
      server->host_, server->port_, config.tls_cert_file.empty() ? "insecure" : "TLS",
      server->daemon_->engine.model_path, model->NumVertices(), model->NumBetas(),
      config.WorkerThreads(), config.max_concurrent_fits, config.renderer);
  return server;
}

std::string ScapeServer::address() const { return absl::StrCat(host_, ":", port_); }

ScapeServer::~ScapeServer() { Shutdown(0); }

void ScapeServer::Shutdown(double grace_s) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (shut_down_) return;
    shut_down_ = true;
    stopping_ = true;
  }
  cv_.notify_all();
  if (reaper_.joinable()) reaper_.join();
  if (!server_ || !daemon_) return;
  Daemon* d = daemon_.get();
  const auto t0 = SteadyClock::now();
  const auto deadline = t0 + std::chrono::duration_cast<SteadyClock::duration>(
                                 std::chrono::duration<double>(grace_s));
  Log()->info("scaped shutting down: {:.1f} s for in-flight work", grace_s);
  d->draining.store(true);
  if (grpc::HealthCheckServiceInterface* health = server_->GetHealthCheckService())
    health->SetServingStatus(false);
  d->jobs->StopAccepting("cancelled: scaped shut down before the job started");
  {
    std::lock_guard<std::mutex> lock(d->streams_mu);
    for (Drainable* s : d->streams) s->Drain();
  }
  // Jobs are no calls: cancel the running ones at the deadline, as gRPC cancels the calls.
  std::thread job_stopper([d, deadline] {
    if (!d->jobs->WaitIdle(deadline)) {
      d->jobs->CancelRunning();
      d->jobs->WaitIdle(SteadyClock::time_point::max());
    }
  });
  const auto system_deadline = std::chrono::system_clock::now() +
                               std::chrono::duration_cast<std::chrono::system_clock::duration>(
                                   deadline - SteadyClock::now());
  server_->Shutdown(system_deadline);
  Log()->debug("shutdown: calls ended after {:.3f} s",
               std::chrono::duration<double>(SteadyClock::now() - t0).count());
  job_stopper.join();
  Log()->debug("shutdown: jobs ended after {:.3f} s",
               std::chrono::duration<double>(SteadyClock::now() - t0).count());
  d->fit_pool->Stop();
  d->prep_pool->Stop();
  server_->Wait();
  Log()->info("scaped stopped after {:.2f} s",
              std::chrono::duration<double>(SteadyClock::now() - t0).count());
}

}  // namespace scape::server
