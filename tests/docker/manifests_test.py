#!/usr/bin/env python3
"""The deployment files, checked offline (no cluster, no container runtime).

- docker/k8s: every object against the Kubernetes API's own schema, as Debian's python3-kubernetes
  models it (each field must be one of its type's, of the right type, required fields present),
  and against each other: selectors match the pod labels, the Service is headless, volumes exist,
  probes ask grpc.health.v1 on the container's gRPC port, the grace period outlasts scaped's, the
  pod runs as the image's user. The ConfigMap's scaped.toml starts a real scaped (TLS with a
  certificate for the name the probes check, the token from a file) and the probe's own command
  line gets SERVING from it.
- docker/Dockerfile: the README's set-up command builds it; the runtime stage is non-root, checks
  its health through scape-client and its default arguments start a real scaped.
- docker/compose.yaml: three replicas and a client job that waits for them to be healthy.
- docker/k8s/take-job.yaml: an Indexed Job of one pod per chunk of a take and a stitch Job, their
  counts and paths consistent; their own command lines run against the ConfigMap's daemon (paths
  and address made local) and give the take that one `stream --chunks` run gives.

  manifests_test.py REPO SCAPED SCAPE SCAPE_CLIENT
"""

import json
import os
import re
import shlex
import signal
import subprocess
import sys
import tempfile
import time
import tomllib

import kubernetes.client
import yaml

REPO, SCAPED, SCAPE, CLIENT = sys.argv[1:5]
K8S = os.path.join(REPO, "docker", "k8s")
failures = []


def check(condition, message):
    if not condition:
        failures.append(message)


# --- The API schema ------------------------------------------------------------------------------

def strict(value, typ, path):
    """Every key of `value` is a field of `typ` (a python3-kubernetes openapi type) with its type."""
    if typ.startswith("list["):
        if not isinstance(value, list):
            return failures.append(f"{path}: expected a list, got {value!r}")
        for i, v in enumerate(value):
            strict(v, typ[5:-1], f"{path}[{i}]")
    elif typ.startswith("dict("):
        if not isinstance(value, dict):
            return failures.append(f"{path}: expected a map, got {value!r}")
        inner = typ[typ.index(",") + 1:-1].strip()
        for k, v in value.items():
            strict(v, inner, f"{path}.{k}")
    elif typ == "str":
        check(isinstance(value, str), f"{path}: expected a string, got {value!r}")
    elif typ == "int":
        check(isinstance(value, int) and not isinstance(value, bool),
              f"{path}: expected an integer, got {value!r}")
    elif typ == "bool":
        check(isinstance(value, bool), f"{path}: expected true/false, got {value!r}")
    elif typ in ("object", "float", "datetime"):
        pass  # IntOrString, Quantity-as-object, numbers, timestamps
    else:
        cls = getattr(kubernetes.client, typ)
        if not isinstance(value, dict):
            return failures.append(f"{path}: expected a {typ} object, got {value!r}")
        fields = {json_name: attr for attr, json_name in cls.attribute_map.items()}
        for key, v in value.items():
            if key not in fields:
                failures.append(f"{path}.{key}: not a field of {typ}")
                continue
            strict(v, cls.openapi_types[fields[key]], f"{path}.{key}")


def load_objects(path):
    with open(path) as f:
        docs = [d for d in yaml.safe_load_all(f) if d is not None]
    api = kubernetes.client.ApiClient()
    for d in docs:
        version = d.get("apiVersion", "").split("/")[-1]
        typ = version.capitalize() + d.get("kind", "")
        where = f"{os.path.basename(path)}: {d.get('kind')} {d.get('metadata', {}).get('name')}"
        if not hasattr(kubernetes.client, typ):
            failures.append(f"{where}: no API type {typ}")
            continue
        strict(d, typ, where)
        try:  # the models' own checks: required fields and enumerations
            api._ApiClient__deserialize(d, typ)
        except (ValueError, TypeError) as e:
            failures.append(f"{where}: {e}")
    return docs


objects = {}
for name in sorted(os.listdir(K8S)):
    if name.endswith(".yaml") and name != "kustomization.yaml":
        for d in load_objects(os.path.join(K8S, name)):
            objects[(d["kind"], d["metadata"]["name"])] = d
with open(os.path.join(K8S, "kustomization.yaml")) as f:
    kustomization = yaml.safe_load(f)
for r in kustomization["resources"]:
    check(os.path.exists(os.path.join(K8S, r)), f"kustomization: no {r}")
check("secrets.example.yaml" not in kustomization["resources"],
      "kustomization must not install the example secrets")
check("take-job.yaml" not in kustomization["resources"],
      "kustomization must not start a take's jobs (they are applied per take)")


def finish_if_failed():
    if failures:
        print("manifests_test: FAIL:\n  " + "\n  ".join(failures), file=sys.stderr)
        sys.exit(1)


finish_if_failed()  # the checks below read the objects as the schema has them

# --- The objects against each other --------------------------------------------------------------

dep = objects[("Deployment", "scaped")]
svc = objects[("Service", "scaped")]
pdb = objects[("PodDisruptionBudget", "scaped")]
cm = objects[("ConfigMap", "scaped-config")]
pod = dep["spec"]["template"]
labels = pod["metadata"]["labels"]


def selects(selector, what):
    check(selector.items() <= labels.items(), f"{what}'s selector {selector} misses the pods {labels}")


selects(dep["spec"]["selector"]["matchLabels"], "the Deployment")
selects(svc["spec"]["selector"], "the Service")
selects(pdb["spec"]["selector"]["matchLabels"], "the PodDisruptionBudget")
check(svc["spec"].get("clusterIP") == "None", "the Service must be headless (clusterIP: None)")
check(dep["spec"]["replicas"] >= 3, "fewer than 3 replicas")

config = tomllib.loads(cm["data"]["scaped.toml"])
container = pod["spec"]["containers"][0]
ports = {p["name"]: p["containerPort"] for p in container["ports"]}
check(int(config["listen-address"].rsplit(":", 1)[1]) == ports["grpc"],
      "listen-address is not the grpc container port")
check(int(config["metrics-address"].rsplit(":", 1)[1]) == ports["metrics"],
      "metrics-address is not the metrics container port")
check(str(pod["metadata"]["annotations"]["prometheus.io/port"]) == str(ports["metrics"]),
      "the scrape annotation names another port")
for p in svc["spec"]["ports"]:
    check(p["targetPort"] in ports, f"Service port {p['name']} targets no container port")

requests, limits = container["resources"]["requests"], container["resources"]["limits"]
check({"cpu", "memory"} <= requests.keys(), "resource requests need cpu and memory")
check(requests == limits and re.fullmatch(r"\d+", str(requests["cpu"])),
      "requests must equal limits in whole CPUs (Guaranteed QoS: cores of its own)")
check(pod["spec"]["terminationGracePeriodSeconds"] > config["shutdown-grace"],
      "terminationGracePeriodSeconds must outlast --shutdown-grace")
security = pod["spec"]["securityContext"]
check(security.get("runAsNonRoot") is True, "the pod must run as non-root")

mounts = {m["name"]: m["mountPath"] for m in container["volumeMounts"]}
volumes = {v["name"]: v for v in pod["spec"]["volumes"]}
for m in mounts:
    check(m in volumes, f"volumeMount {m} has no volume")
check(volumes["config"]["configMap"]["name"] == cm["metadata"]["name"], "config volume")
secrets = {}
with open(os.path.join(K8S, "secrets.example.yaml")) as f:
    for d in yaml.safe_load_all(f):
        secrets[d["metadata"]["name"]] = d
for name, v in volumes.items():
    if "secret" in v:
        check(v["secret"]["secretName"] in secrets, f"volume {name}: no example Secret")


def secret_file(path, what):
    """`path` is a key of a Secret mounted at its folder."""
    for name, v in volumes.items():
        if "secret" in v and path.startswith(mounts[name] + "/"):
            key = path[len(mounts[name]) + 1:]
            data = secrets[v["secret"]["secretName"]].get("stringData", {})
            return check(key in data, f"{what}: Secret {v['secret']['secretName']} has no {key}")
    failures.append(f"{what}: {path} is in no mounted Secret")


secret_file(config["auth-token-file"], "auth-token-file")
secret_file(config["tls-cert"], "tls-cert")
secret_file(config["tls-key"], "tls-key")
probes = {k: container.get(k) for k in ("startupProbe", "readinessProbe", "livenessProbe")}
for k, probe in probes.items():
    check(probe is not None, f"no {k}")
probe_command = probes["readinessProbe"]["exec"]["command"]
check(probe_command[0] == "/usr/local/bin/scape-client" and probe_command[-1] == "health",
      "the readiness probe must be scape-client ... health (grpc.health.v1)")
check(probe_command == probes["livenessProbe"]["exec"]["command"], "liveness asks another thing")
probe_args = dict(zip(probe_command[1:-1:2], probe_command[2:-1:2]))
check(probe_args["--server"] == f"127.0.0.1:{ports['grpc']}", "the probe asks another port")
secret_file(probe_args["--tls-ca"], "the probe's --tls-ca")

# --- The take's Indexed Job and its stitch ------------------------------------------------------

take, stitch = objects[("Job", "scape-take")], objects[("Job", "scape-take-stitch")]
take_spec = take["spec"]
take_pod, stitch_pod = take_spec["template"]["spec"], stitch["spec"]["template"]["spec"]
take_line = " ".join(take_pod["containers"][0]["command"][2:] + take_pod["containers"][0]["args"])
stitch_line = " ".join(stitch_pod["containers"][0]["args"])
check(take_spec.get("completionMode") == "Indexed", "the take's Job must be Indexed")
chunks_flag = re.search(r"--chunks (\d+)", take_line)
check(chunks_flag is not None and take_spec["completions"] == take_spec["parallelism"]
      == int(chunks_flag.group(1)), "completions, parallelism and --chunks must agree")
check('--chunk "$JOB_COMPLETION_INDEX"' in take_line and
      '--out "/data/chunks/$JOB_COMPLETION_INDEX"' in take_line,
      "each pod must fit the chunk of its index into its own folder")
n_chunks = take_spec["completions"]
for k in range(n_chunks):
    check(stitch_line.count(f"/data/chunks/{k}/chunk.jsonl") == 2,
          f"the stitch Job must wait for and read chunk {k}")
for what, job_pod, line in (("take", take_pod, take_line), ("stitch", stitch_pod, stitch_line)):
    check(f"--server {svc['metadata']['name']}:{svc['spec']['ports'][0]['port']}" in line,
          f"the {what} Job must reach the replicas through the headless Service")
    check(job_pod["securityContext"].get("runAsUser") == security["runAsUser"],
          f"the {what} Job must run as the image's user")
    job_volumes = {v["name"]: v for v in job_pod["volumes"]}
    for name in ("token", "tls"):
        check(job_volumes[name]["secret"]["secretName"] == volumes[name]["secret"]["secretName"],
              f"the {what} Job must mount the daemon's {name} Secret")
    check(job_pod["containers"][0]["image"] == container["image"], f"the {what} Job's image")

# --- The Dockerfile and the compose file ---------------------------------------------------------

with open(os.path.join(REPO, "docker", "Dockerfile")) as f:
    dockerfile = f.read()
with open(os.path.join(REPO, "README.md")) as f:
    readme = f.read()
setup_command = re.search(r"```sh\n(\S+)", readme).group(1)
stages = re.split(r"^FROM ", dockerfile, flags=re.M)[1:]
check(len(stages) == 2 and stages[1].split()[0] == "debian:bookworm-slim",
      "two stages, the runtime one on debian:bookworm-slim")
check(setup_command in stages[0] and "collect_runtime.sh" in stages[0],
      f"the build stage must run the README's set-up ({setup_command}) and collect_runtime.sh")
user = re.search(r"^USER (\d+)", stages[1], re.M)
check(user is not None and user.group(1) != "0" and int(user.group(1)) == security["runAsUser"],
      "the runtime image's USER must be the pod's non-root runAsUser")
check(re.search(r"HEALTHCHECK .*\n?.*scape-client.*health", stages[1]) is not None,
      "HEALTHCHECK must ask grpc.health.v1 through scape-client")
image_cmd = json.loads(re.search(r"^CMD (\[.*?\])", stages[1], re.M | re.S).group(1)
                       .replace("\\\n", ""))

with open(os.path.join(REPO, "docker", "compose.yaml")) as f:
    compose = yaml.safe_load(f)
scaped_service, job = compose["services"]["scaped"], compose["services"]["job"]
check(scaped_service["deploy"]["replicas"] == 3, "compose: 3 replicas")
check(job["depends_on"]["scaped"]["condition"] == "service_healthy",
      "compose: the job must wait for healthy replicas")
check("scape-client --server scaped:50051" in " ".join(job["command"]),
      "compose: the job must reach the replicas by the service's name")

# --- Real daemons from the ConfigMap and the image's arguments -----------------------------------

tmp = tempfile.mkdtemp()


def run(*args, **kw):
    return subprocess.run(args, capture_output=True, text=True, timeout=120, **kw)


model = os.path.join(tmp, "tube.scape")
out = run(SCAPE, "tube-model", "--out", model, "--rings", "20", "--segments", "12", "--parts",
          "3", "--betas", "3")
check(out.returncode == 0, f"scape tube-model: {out.stderr}")


def start(args):
    """scaped with `args` (model and addresses replaced by local ones); its port once listening."""
    port_file = os.path.join(tmp, "port")
    if os.path.exists(port_file):
        os.remove(port_file)
    proc = subprocess.Popen([SCAPED, *args, "--port-file", port_file], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    for _ in range(600):
        if os.path.exists(port_file) or proc.poll() is not None:
            break
        time.sleep(0.1)
    if not os.path.exists(port_file):
        proc.kill()
        failures.append(f"scaped {shlex.join(args)} did not start: {proc.communicate()[1][-2000:]}")
        return proc, None
    with open(port_file) as f:
        return proc, int(f.read())


def stop(proc, what):
    proc.send_signal(signal.SIGTERM)
    try:
        code = proc.wait(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()
        code = "none (killed)"
    check(code == 0, f"{what}: scaped exited {code} after SIGTERM: {proc.stderr.read()[-2000:]}")


# The ConfigMap's file as it is, with the mounted files made here: a CA, a server certificate for
# the name the probes check, a token.
certs = run("bash", "-c",
            f"set -e; cd {tmp}; "
            "openssl req -x509 -newkey rsa:2048 -nodes -keyout ca.key -out ca.crt -days 1 "
            "-subj /CN=test-ca 2>/dev/null; "
            f"printf 'subjectAltName=DNS:{probe_args['--tls-server-name']}\\n' > san.ext; "
            "openssl req -newkey rsa:2048 -nodes -keyout tls.key -out tls.csr -subj /CN=scaped "
            "2>/dev/null; "
            "openssl x509 -req -in tls.csr -CA ca.crt -CAkey ca.key -CAcreateserial -out tls.crt "
            "-days 1 -extfile san.ext 2>/dev/null; echo secret-token > token")
check(certs.returncode == 0, f"openssl: {certs.stderr}")
toml_path = os.path.join(tmp, "scaped.toml")
text = cm["data"]["scaped.toml"]
for old in (config["auth-token-file"], config["tls-cert"], config["tls-key"]):
    text = text.replace(old, os.path.join(tmp, os.path.basename(old)))
with open(toml_path, "w") as f:
    f.write(text)
proc, port = start(["--config", toml_path, "--model", model, "--listen-address", "127.0.0.1:0",
                    "--metrics-address", "127.0.0.1:0", "--worker-threads", "1"])
if port:
    probe = [CLIENT if a == probe_command[0] else a for a in probe_command]
    probe = [os.path.join(tmp, "ca.crt") if a == probe_args["--tls-ca"] else a for a in probe]
    probe[probe.index("--server") + 1] = f"127.0.0.1:{port}"
    out = run(*probe)
    check(out.returncode == 0 and "SERVING" in out.stdout,
          f"the probe's command against the ConfigMap's daemon: {out.stdout} {out.stderr}")
    # The token is in force: a call without it is refused.
    out = run(CLIENT, "--server", f"127.0.0.1:{port}", "--tls-ca", os.path.join(tmp, "ca.crt"),
              "--tls-server-name", probe_args["--tls-server-name"], "--retries", "0", "info")
    check(out.returncode == 5, f"a call without the token: exit {out.returncode} {out.stderr}")
    # The take's Jobs as written, against this daemon: every pod's command (its index in
    # JOB_COMPLETION_INDEX), then the stitch's; /data, the Secrets' files and the Service made local.
    data = os.path.join(tmp, "data")
    out = run(SCAPE, "synth", "--model", model, "--motion", "random", "--frames", "18",
              "--width", "80", "--height", "60", "--camera-height", "1.0", "--target-height",
              "0.5", "--fov", "50", "--out", os.path.join(data, "take"))
    check(out.returncode == 0, f"scape synth of the take: {out.stderr}")

    def local(line):
        for old, new in (("/usr/local/bin/scape-client", CLIENT), ("/data", data),
                         ("/etc/scaped/tls/ca.crt", os.path.join(tmp, "ca.crt")),
                         ("/etc/scaped/token/token", os.path.join(tmp, "token")),
                         (f"{svc['metadata']['name']}:{svc['spec']['ports'][0]['port']}",
                          f"127.0.0.1:{port}")):
            line = line.replace(old, new)
        return line

    for k in range(n_chunks):
        out = subprocess.run(["/bin/sh", "-c", local(take_line)],
                             env={**os.environ, "JOB_COMPLETION_INDEX": str(k)},
                             capture_output=True, text=True, timeout=600)
        check(out.returncode == 0, f"the take's pod {k}: exit {out.returncode} {out.stderr[-2000:]}")
    out = subprocess.run(["/bin/sh", "-c", local(stitch_line)], capture_output=True, text=True,
                         timeout=120)
    check(out.returncode == 0, f"the stitch Job: exit {out.returncode} {out.stderr[-2000:]}")
    if out.returncode == 0:
        summary = json.loads(out.stdout)
        fitted = [json.loads(l)["frame"] for l in open(os.path.join(data, "fit", "frames.jsonl"))]
        check(fitted == list(range(18)), f"the stitched take's frames: {fitted}")
        check(len(summary["chunks"]) == n_chunks and
              len(summary["overlap_max_joint_distance_m"]) == n_chunks - 1,
              f"the stitched take's chunks: {summary['chunks']}")
    stop(proc, "the ConfigMap's daemon")

# The image's default arguments.
args = list(image_cmd)
for flag, value in (("--model", model), ("--listen-address", "127.0.0.1:0"),
                    ("--metrics-address", "127.0.0.1:0")):
    args[args.index(flag) + 1] = value
proc, port = start(args + ["--worker-threads", "1"])
if port:
    out = run(CLIENT, "--server", f"127.0.0.1:{port}", "health")
    check(out.returncode == 0, f"health of the image's daemon: {out.stdout} {out.stderr}")
    stop(proc, "the image's daemon")

subprocess.run(["rm", "-rf", tmp])
finish_if_failed()
print(f"manifests_test: ok ({len(objects)} Kubernetes objects, the Dockerfile, the compose file)")
