#include "server/daemon.h"

#include <fstream>

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/health_check_service_interface.h>

#include "absl/strings/str_cat.h"
#include "absl/strings/string_view.h"
#include "core/util/file_io.h"
#include "core/util/host_port.h"
#include "proto/model_io.h"
#include "render/renderer_factory.h"
#include "server/daemon_state.h"
#include "server/fitting_service.h"
#include "server/metrics_http.h"

namespace scape::server {
namespace {

// A start-up failure caused by a flag's value: InvalidArgument "<flag>: <status's message>".
absl::Status FlagError(absl::string_view flag, const absl::Status& status) {
  return absl::InvalidArgumentError(absl::StrCat(flag, ": ", status.message()));
}

}  // namespace

SequenceFitOptions DefaultFitOptions(int threads) {
  SequenceFitOptions o;  // the defaults `scape fit` uses too
  o.cold.search.threads = o.track.search.threads = threads;
  return o;
}

absl::StatusOr<std::unique_ptr<Daemon>> Daemon::Start(const ServerConfig& config,
                                                      std::shared_ptr<const ScapeModel> model) {
  if (absl::Status s = config.Validate(); !s.ok()) return s;
  std::unique_ptr<Daemon> daemon(new Daemon());
  auto state = std::make_unique<DaemonState>(config);
  // The model, once.
  if (model) {
    state->engine.model_path = "(in process)";
  } else {
    auto loaded = LoadModel(config.model_path);
    if (!loaded.ok()) return FlagError("--model", loaded.status());
    model = std::make_shared<const ScapeModel>(std::move(*loaded));
    state->engine.model_path = config.model_path;
  }
  state->engine.model = model;
  state->engine.renderer_name = config.renderer;
  auto renderer = MakeRenderer(config.renderer, "--renderer");
  if (!renderer.ok()) return FlagError("--renderer " + config.renderer, renderer.status());
  state->engine.renderer = std::move(*renderer);
  auto synth = Synthesizer::Create(model);
  if (!synth.ok()) return synth.status();
  state->engine.synthesizer = std::move(*synth);
  state->engine.defaults = DefaultFitOptions(config.default_fit_threads);
  state->engine.metrics = &state->metrics;
  if (!config.auth_token_file.empty()) {
    auto text = ReadFileBytes(config.auth_token_file);
    if (!text.ok()) return FlagError("--auth-token-file", text.status());
    std::string token = text->substr(0, text->find_first_of("\r\n"));
    if (token.empty())
      return absl::InvalidArgumentError(
          absl::StrCat("--auth-token-file: ", config.auth_token_file, " has an empty first line"));
    state->token = token;
  }
  std::shared_ptr<grpc::ServerCredentials> credentials;
  if (!config.tls_cert_file.empty()) {
    auto cert = ReadFileBytes(config.tls_cert_file);
    if (!cert.ok()) return FlagError("--tls-cert", cert.status());
    auto key = ReadFileBytes(config.tls_key_file);
    if (!key.ok()) return FlagError("--tls-key", key.status());
    grpc::SslServerCredentialsOptions ssl(GRPC_SSL_DONT_REQUEST_CLIENT_CERTIFICATE);
    ssl.pem_key_cert_pairs.push_back({*key, *cert});
    if (!config.tls_client_ca_file.empty()) {
      auto ca = ReadFileBytes(config.tls_client_ca_file);
      if (!ca.ok()) return FlagError("--tls-client-ca", ca.status());
      ssl.pem_root_certs = *ca;
      ssl.client_certificate_request = GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY;
    }
    credentials = grpc::SslServerCredentials(ssl);
  } else {
    credentials = grpc::InsecureServerCredentials();
  }
  state->fit_executor = std::make_unique<StrandExecutor>(config.WorkerThreads(), "fit");
  state->prep_executor = std::make_unique<StrandExecutor>(config.prep_threads, "prep");
  state->jobs =
      std::make_unique<JobManager>(&state->engine, state->fit_executor.get(), &state->slots,
                                   config.max_queued_jobs, config.max_retained_jobs);
  JobManager* jobs = state->jobs.get();
  state->slots.set_on_release([jobs] { jobs->StartQueued(); });
  daemon->service_ = std::make_unique<FittingService>(state.get());

  // The metrics endpoint first: a daemon that cannot bind it never serves.
  if (!config.metrics_address.empty()) {
    DaemonState* s = state.get();
    auto endpoint =
        MetricsEndpoint::Start(config.metrics_address, [s] { return PrometheusText(s); });
    if (!endpoint.ok()) return endpoint.status();
    daemon->metrics_ = std::move(*endpoint);
  }
  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  builder.AddListeningPort(config.listen_address, credentials, &daemon->port_);
  builder.RegisterService(daemon->service_.get());
  builder.SetMaxReceiveMessageSize(static_cast<int>(config.max_message_bytes));
  builder.SetMaxSendMessageSize(static_cast<int>(config.max_message_bytes));
  daemon->server_ = builder.BuildAndStart();
  if (!daemon->server_ || daemon->port_ == 0) {
    daemon->metrics_.reset();  // it reads the state, which goes first
    return absl::UnavailableError(
        absl::StrCat("--listen-address: cannot listen on ", config.listen_address));
  }
  // The host as an address writes it (an IPv6 one in brackets); for a form gRPC reads and
  // SplitHostPort does not ("dns:///name:port"), all before the last colon.
  if (std::string host, port; SplitHostPort(config.listen_address, &host, &port)) {
    daemon->host_ = host.find(':') == std::string::npos ? host : "[" + host + "]";
  } else {
    daemon->host_ = config.listen_address.substr(0, config.listen_address.rfind(':'));
  }
  if (grpc::HealthCheckServiceInterface* health = daemon->server_->GetHealthCheckService()) {
    health->SetServingStatus(true);
    health->SetServingStatus("scape.v1.ScapeFitter", true);
  }
  daemon->state_ = std::move(state);
  // Idle sessions are closed by a reaper that wakes a few times per timeout.
  Daemon* self = daemon.get();
  daemon->reaper_ = std::thread([self] {
    const double period = std::clamp(self->state_->config.idle_session_timeout_s / 4, 0.05, 5.0);
    std::unique_lock<std::mutex> lock(self->mu_);
    while (!self->stopping_) {
      self->cv_.wait_for(lock, std::chrono::duration<double>(period));
      if (self->stopping_) break;
      lock.unlock();
      for (const auto& s : self->state_->sessions.RemoveIdle(SteadyClock::now()))
        Log()->info("session={} closed after {:.1f} s idle (frames_fitted={})", s->id(),
                    self->state_->config.idle_session_timeout_s, s->frames_fitted());
      lock.lock();
    }
  });
  if (!config.port_file.empty()) {
    // Written whole, then renamed, so that a reader never sees a partial number.
    const std::string tmp = config.port_file + ".tmp";
    {
      std::ofstream out(tmp);
      out << daemon->port_ << "\n";
    }
    if (std::rename(tmp.c_str(), config.port_file.c_str()) != 0)
      Log()->warn("cannot write the port file {}", config.port_file);
  }
  Log()->info(
      "scaped listening on {}:{} ({}; model {}: {} vertices, {} betas; {} workers, {} fits "
      "at once, renderer {})",
      daemon->host_, daemon->port_, config.tls_cert_file.empty() ? "insecure" : "TLS",
      daemon->state_->engine.model_path, model->NumVertices(), model->NumBetas(),
      config.WorkerThreads(), config.max_concurrent_fits, config.renderer);
  return daemon;
}

std::string Daemon::address() const { return absl::StrCat(host_, ":", port_); }

int Daemon::metrics_port() const { return metrics_ ? metrics_->port() : 0; }

Daemon::~Daemon() { Shutdown(0); }

void Daemon::Shutdown(double grace_s) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (shut_down_) return;
    shut_down_ = true;
    stopping_ = true;
  }
  cv_.notify_all();
  if (reaper_.joinable()) reaper_.join();
  if (!server_ || !state_) return;
  DaemonState* state = state_.get();
  const auto t0 = SteadyClock::now();
  const auto deadline = t0 + std::chrono::duration_cast<SteadyClock::duration>(
                                 std::chrono::duration<double>(grace_s));
  Log()->info("scaped shutting down: {:.1f} s for in-flight work", grace_s);
  state->draining.store(true);
  if (grpc::HealthCheckServiceInterface* health = server_->GetHealthCheckService())
    health->SetServingStatus(false);
  state->jobs->StopAccepting("cancelled: scaped shut down before the job started");
  {
    std::lock_guard<std::mutex> lock(state->streams_mu);
    for (Drainable* s : state->streams) s->Drain();
  }
  // Jobs are no calls: cancel the running ones at the deadline, as gRPC cancels the calls.
  std::thread job_stopper([state, deadline] {
    if (!state->jobs->WaitIdle(deadline)) {
      state->jobs->CancelRunning();
      state->jobs->WaitIdle(SteadyClock::time_point::max());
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
  state->fit_executor->Stop();
  state->prep_executor->Stop();
  server_->Wait();
  // Scrapers see the drain to its end.
  if (metrics_) metrics_->Stop();
  Log()->info("scaped stopped after {:.2f} s",
              std::chrono::duration<double>(SteadyClock::now() - t0).count());
}

}  // namespace scape::server
