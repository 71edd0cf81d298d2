#!/usr/bin/python3
"""Fits a capture folder on a scaped daemon and prints per-frame silhouette figures.

    PYTHONPATH=client/python:build/client/python/gen /usr/bin/python3 client/python/example.py \
        --server 127.0.0.1:50051 CAPTURE_DIR [--stream] [--token-file F] [--tls-ca ca.pem]

CAPTURE_DIR holds rig.json and frames/<frame:06d>/<camera>.png (what `scape synth` writes).
Prints the model, then one line per frame: precision and recall of the fitted body's silhouettes
(means over the views), the silhouette cost, the root position (world metres) and the fit time.
"""

import argparse
import sys

import numpy as np

import scape_client as sc


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("capture", help="capture folder (rig.json, frames/)")
    p.add_argument("--server", default="127.0.0.1:50051", help="daemon host:port")
    p.add_argument("--token-file", help="file whose first line is the bearer token")
    p.add_argument("--tls-ca", help="CA of the daemon's certificate (PEM): TLS on")
    p.add_argument("--server-name", help="name to check the daemon's certificate against")
    p.add_argument("--stream", action="store_true", help="StreamFit (results as they come)")
    p.add_argument("--particles", type=int, default=200, help="particles per annealing layer")
    p.add_argument("--layers", type=int, default=10, help="annealing layers of a cold frame")
    p.add_argument("--threads", type=int, default=2, help="evaluating threads per frame")
    p.add_argument("--seed", type=int, default=1, help="seed: the same seed, the same fit")
    a = p.parse_args()

    options = sc.FitOptions(
        cold=sc.SearchOptions(particles=a.particles, layers=a.layers),
        threads=a.threads,
        seed=a.seed,
        return_vertices=True,
    )
    try:
        with sc.Client(a.server, token_file=a.token_file, ca_file=a.tls_ca,
                       server_name=a.server_name, timeout_s=3600) as client:
            info = client.model_info()
            print(f"model {info.model_path}: {info.vertices} vertices, {len(info.joints)} joints, "
                  f"{len(info.dofs)} pose DOFs, {info.betas} shape components "
                  f"(scaped {info.server_version}, {info.renderer} renderer)")
            capture = sc.load_capture(a.capture)
            cameras = ", ".join(capture.rig.camera_names)
            print(f"{a.capture}: {len(capture)} frames, cameras {cameras}")
            if a.stream:
                results = client.stream(capture, options)
            else:
                results = client.fit(capture, options).results
            done = []
            for r in results:
                if not r.ok:
                    print(f"frame {r.index:06d}: no fit: {r.error.message}")
                    continue
                root = r.joints[0]
                print(f"frame {r.index:06d}: precision {r.precision:.3f} recall {r.recall:.3f} "
                      f"cost {r.cost:.4f} root ({root[0]:+.3f}, {root[1]:+.3f}, {root[2]:+.3f}) m "
                      f"{r.fit_seconds:.2f} s{' tracked' if r.tracked else ''}")
                done.append(r)
            if done:
                print(f"mean precision {np.mean([r.precision for r in done]):.3f}, "
                      f"mean recall {np.mean([r.recall for r in done]):.3f}, "
                      f"vertices per frame {done[0].vertices.shape}")
            return 0 if len(done) == len(capture) else 1
    except sc.InputError as e:
        print(f"example: bad input: {e}", file=sys.stderr)
        return 2
    except sc.RpcError as e:
        print(f"example: the daemon said {e.code.name}: {e.details}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
