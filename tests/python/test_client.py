"""The Python client (client/python/scape_client) against real scaped processes on loopback ports.

A tube model (`scape tube-model`, a fraction of a second) and a two-frame synthetic capture of it
(`scape synth`, 4 cameras at 80×60) are made in a temporary folder; daemons are started on
127.0.0.1:0 with --port-file. The tests check the protocol, not the accuracy: tiny searches, fixed
seeds, and answers cross-checked against the offline tool (`scape info`) and the C++ client
(`scape-client fit`).

Binaries come from the environment (SCAPE, SCAPED, SCAPE_CLIENT) or the command line:
  /usr/bin/python3 tests/python/test_client.py --scape B/tools/scape --scaped B/server/scaped \
      --scape-client B/client/scape-client [unittest arguments]
with client/python and the generated stubs (B/client/python/gen) on PYTHONPATH.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import unittest

import grpc
import numpy as np

import scape_client as sc
from scape_client import png

BIN = {"scape": os.environ.get("SCAPE", ""), "scaped": os.environ.get("SCAPED", ""),
       "scape_client": os.environ.get("SCAPE_CLIENT", "")}
TMP = ""
MODEL = ""
CAPTURE = ""
PLAIN = None  # the plain daemon all tests but the credential ones share

# Tiny searches: the plumbing is under test (the C++ tests check recovery).
SEARCH_FLAGS = ["--particles", "40", "--layers", "5", "--track-particles", "24",
                "--track-layers", "3", "--threads", "1", "--seed", "7"]


def fast_options(seed: int = 7, **kw) -> sc.FitOptions:
    """The options SEARCH_FLAGS give scape-client (with seed 7), plus `kw`."""
    return sc.FitOptions(cold=sc.SearchOptions(particles=40, layers=5),
                         track=sc.SearchOptions(particles=24, layers=3), threads=1, seed=seed,
                         **kw)


def slow_options() -> sc.FitOptions:
    """Options that keep a frame busy for many seconds (until it is cancelled)."""
    return sc.FitOptions(cold=sc.SearchOptions(particles=400, layers=200), threads=1, seed=7)


def run(*args, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([str(a) for a in args], check=True, capture_output=True, text=True, **kw)


class Daemon:
    """A scaped subprocess on an ephemeral loopback port."""

    def __init__(self, name: str, *extra: str):
        self.folder = os.path.join(TMP, name)
        os.makedirs(self.folder, exist_ok=True)
        port_file = os.path.join(self.folder, "port")
        self.log = open(os.path.join(self.folder, "scaped.log"), "w")
        self.process = subprocess.Popen(
            [BIN["scaped"], "--model", MODEL, "--listen-address", "127.0.0.1:0", "--port-file",
             port_file, "--worker-threads", "2", "--log-level", "warn", *extra],
            stdout=self.log, stderr=subprocess.STDOUT)
        end = time.monotonic() + 30
        while time.monotonic() < end:
            if os.path.exists(port_file) and os.path.getsize(port_file) > 0:
                break
            if self.process.poll() is not None:
                raise RuntimeError(f"scaped exited {self.process.returncode}: {self.log_text()}")
            time.sleep(0.05)
        else:
            raise RuntimeError(f"scaped wrote no port file in 30 s: {self.log_text()}")
        with open(port_file) as f:
            self.port = int(f.read().strip())
        self.address = f"127.0.0.1:{self.port}"

    def log_text(self) -> str:
        self.log.flush()
        with open(self.log.name) as f:
            return f.read()

    def stop(self) -> int:
        """SIGTERM, then the exit code (the daemon drains and exits 0)."""
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
            try:
                self.process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        self.log.close()
        return self.process.returncode


def setUpModule():
    global TMP, MODEL, CAPTURE, PLAIN
    if not any(BIN.values()):
        raise unittest.SkipTest("no scape, scaped and scape-client given (environment or flags)")
    for key, value in BIN.items():  # a path given but not there is an error, not a skip
        if not value or not os.access(value, os.X_OK):
            raise RuntimeError(f"{key}: {value or 'not given'}: not an executable")
    TMP = tempfile.mkdtemp(prefix="scape_python_client_")
    MODEL = os.path.join(TMP, "tube.scape")
    CAPTURE = os.path.join(TMP, "cap")
    run(BIN["scape"], "tube-model", "--out", MODEL, "--rings", 30, "--segments", 20, "--parts", 3,
        "--betas", 3)
    run(BIN["scape"], "synth", "--model", MODEL, "--motion", "random", "--frames", 2, "--width",
        80, "--height", 60, "--camera-height", 1.0, "--target-height", 0.5, "--fov", 50, "--out",
        CAPTURE)
    PLAIN = Daemon("plain")


def tearDownModule():
    if PLAIN is not None:
        code = PLAIN.stop()
        if code != 0:
            raise AssertionError(f"scaped exited {code} after SIGTERM: {PLAIN.log_text()}")
    if TMP and not os.environ.get("SCAPE_KEEP_TMP"):
        shutil.rmtree(TMP, ignore_errors=True)


def assert_same_fit(test: unittest.TestCase, a: sc.FrameResult, b: sc.FrameResult) -> None:
    """The same body from two fits (bit for bit: a fixed seed gives the same fit)."""
    test.assertEqual(a.index, b.index)
    for name in ("betas", "body_pose", "global_orient", "transl"):
        np.testing.assert_array_equal(getattr(a.params, name), getattr(b.params, name),
                                      err_msg=name)
    np.testing.assert_array_equal(a.joints, b.joints)
    test.assertEqual(a.precision, b.precision)
    test.assertEqual(a.recall, b.recall)
    test.assertEqual(a.evaluations, b.evaluations)
    if a.vertices is not None and b.vertices is not None:
        np.testing.assert_array_equal(a.vertices, b.vertices)


class PlainDaemonTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.client = sc.Client(PLAIN.address, timeout_s=60)
        cls.capture = sc.load_capture(CAPTURE)
        cls.info = cls.client.model_info(include_template=True)

    @classmethod
    def tearDownClass(cls):
        cls.client.close()

    def test_model_info_matches_the_model_file(self):
        offline = json.loads(run(BIN["scape"], "info", "--model", MODEL).stdout)
        info = self.info
        self.assertEqual(info.vertices, offline["vertices"])
        self.assertEqual(info.faces, offline["faces"])
        self.assertEqual(info.betas, offline["betas"])
        self.assertEqual(len(info.dofs), offline["pose_dofs"])
        np.testing.assert_allclose(info.up, offline["up"])
        self.assertEqual(info.joint_names, [j["name"] for j in offline["joints"]])
        self.assertEqual(info.dof_names, [d["name"] for j in offline["joints"] for d in j["dofs"]])
        self.assertEqual(info.template_vertices.shape, (info.vertices, 3))
        self.assertEqual(info.template_faces.shape, (info.faces, 3))
        self.assertEqual(int(info.template_faces.max()), info.vertices - 1)
        self.assertTrue(info.model_path.endswith("tube.scape"))
        self.assertIn(info.renderer, ("cpu", "osmesa"))
        self.assertGreaterEqual(info.limits.max_cameras, 4)
        for d in info.dofs:
            self.assertLessEqual(d.min_angle, d.max_angle)
        # Without the template, no arrays.
        self.assertIsNone(self.client.model_info().template_vertices)

    def test_capture_folder_listing(self):
        cap = self.capture
        self.assertEqual([f.index for f in cap.frames], [0, 1])
        self.assertEqual(cap.rig.camera_names, ["cam00", "cam01", "cam02", "cam03"])
        masks = cap.frames[0].masks()
        self.assertEqual(masks["cam00"].shape, (60, 80))
        self.assertGreater(int((masks["cam00"] > 0).sum()), 0)

    def test_fit_capture_folder_agrees_with_the_cpp_client(self):
        fit = self.client.fit(CAPTURE, fast_options(return_vertices=True))
        self.assertEqual(len(fit.results), 2)
        self.assertEqual([r.index for r in fit.results], [0, 1])
        for r in fit.results:
            self.assertTrue(r.ok, r.error)
            self.assertGreater(r.precision, 0.6)
            self.assertGreater(r.recall, 0.6)
            self.assertLessEqual(r.precision, 1.0)
            self.assertEqual(r.vertices.shape, (self.info.vertices, 3))
            self.assertEqual(r.vertices.dtype, np.float32)
            self.assertEqual(r.joints.shape, (len(self.info.joints), 3))
            self.assertEqual(r.joint_names, self.info.joint_names)
            self.assertEqual(r.params.body_pose.shape, (len(self.info.dofs),))
            self.assertEqual(r.params.transl.shape, (3,))
            self.assertEqual(r.params.global_orient.shape, (3,))
            self.assertLessEqual(r.params.betas.size, self.info.betas)
            self.assertEqual([v.camera for v in r.views], self.capture.rig.camera_names)
            self.assertGreater(r.evaluations, 0)
            self.assertTrue(np.all(np.isfinite(r.vertices)))
        self.assertFalse(fit.results[0].tracked)
        self.assertTrue(fit.results[1].tracked)
        # The root joint follows transl: both in world metres, near the synthetic body.
        self.assertLess(np.linalg.norm(fit.results[0].joint("root")[:2]), 1.0)

        # scape-client with the same flags and seed writes the same bodies.
        out = os.path.join(TMP, "cpp_fit")
        run(BIN["scape_client"], "--server", PLAIN.address, "fit", "--capture", CAPTURE, "--out",
            out, "--no-meshes", "--no-bvh", *SEARCH_FLAGS)
        with open(os.path.join(out, "frames.jsonl")) as f:
            lines = [json.loads(line) for line in f if line.strip()]
        self.assertEqual(len(lines), 2)
        for line, r in zip(lines, fit.results):
            self.assertEqual(line["frame"], r.index)
            for name in ("betas", "body_pose", "global_orient", "transl"):
                np.testing.assert_allclose(getattr(r.params, name), line[name], rtol=0,
                                           atol=1e-12, err_msg=name)
            self.assertAlmostEqual(line["precision"], r.precision, places=12)

    def test_stream_numpy_and_png_give_the_same_fit(self):
        options = fast_options(return_vertices=True)
        # PNG bytes as stored on disk.
        with self.client.session(self.capture, options, label="png") as s:
            self.assertTrue(s.session_id.startswith("s-"))
            self.assertEqual(s.cameras, self.capture.rig.camera_names)
            self.assertEqual(s.options.cold.particles, 40)
            self.assertEqual(s.options.seed, 7)
            from_png = list(s.stream(self.capture.iter_frames()))
            self.assertEqual(s.frames_accepted, 2)
            closed = s.close()
            self.assertEqual(closed.frames_fitted, 2)
            self.assertIsNone(closed.shape)
        # The same masks as numpy arrays (camera -> H×W uint8, and one view as bool).
        arrays = [f.masks() for f in self.capture.frames]
        arrays[1]["cam01"] = arrays[1]["cam01"] > 0
        from_numpy = list(self.client.stream(arrays, options, rig=self.capture.rig))
        self.assertEqual(len(from_png), 2)
        self.assertEqual(len(from_numpy), 2)
        for a, b in zip(from_png, from_numpy):
            assert_same_fit(self, a, b)
        # And the same as one Fit call of the folder.
        fit = self.client.fit(self.capture, options)
        for a, b in zip(fit.results, from_numpy):
            assert_same_fit(self, a, b)
        # A different seed searches differently (so the equalities above could fail).
        other = self.client.fit(self.capture, fast_options(return_vertices=True, seed=8))
        self.assertFalse(np.array_equal(other.results[0].params.body_pose,
                                        fit.results[0].params.body_pose))

    def test_stream_from_a_generator_of_frames_with_own_numbers(self):
        def frames():
            for f in self.capture.frames:
                yield sc.Frame(index=10 + f.index, views=f.masks(), timestamp_s=0.5 * f.index)

        results = list(self.client.stream(frames(), fast_options(), rig=self.capture.rig))
        self.assertEqual([r.index for r in results], [10, 11])
        self.assertEqual([r.timestamp_s for r in results], [0.0, 0.5])

    def test_stopping_a_stream_early_closes_its_session(self):
        def frames():
            for i in range(50):
                yield sc.Frame(i, self.capture.frames[i % 2].masks())

        for r in self.client.stream(frames(), fast_options(), rig=self.capture.rig):
            self.assertEqual(r.index, 0)
            break
        with self.client.session(self.capture, fast_options()) as s:
            for r in s.stream(frames()):
                break
        self.assertTrue(s.closed)  # CloseSession waited for the cut stream to end
        m = self.client.metrics()
        self.assertEqual(int(m["sessions_open"]), 0)
        self.assertEqual(int(m["streams_open"]), 0)

    def test_example_script(self):
        example = os.path.join(os.path.dirname(sc.__file__), os.pardir, "example.py")
        out = run(sys.executable, example, "--server", PLAIN.address, CAPTURE, "--particles", 40,
                  "--layers", 5, "--threads", 1).stdout
        lines = [line for line in out.splitlines() if line.startswith("frame ")]
        self.assertEqual(len(lines), 2, out)
        self.assertIn("mean precision", out)
        bad = subprocess.run([sys.executable, example, "--server", PLAIN.address,
                              os.path.join(TMP, "nonexistent")], capture_output=True, text=True)
        self.assertEqual(bad.returncode, 2)
        self.assertIn("nonexistent", bad.stderr)

    def test_render_and_silhouettes_decode(self):
        # Supersample 1: the scores are of the returned (camera-sized) silhouettes.
        fit = self.client.fit(self.capture, fast_options(return_silhouettes=True, supersample=1))
        r = fit.results[0]
        self.assertEqual(sorted(r.silhouettes), self.capture.rig.camera_names)
        observed = self.capture.frames[0].masks()
        for name, s in r.silhouettes.items():
            mask = s.mask()
            self.assertEqual(mask.shape, (60, 80))
            self.assertEqual(int(mask.sum()), s.foreground_pixels)
            # The view's precision is the fitted pixels that are foreground.
            view = next(v for v in r.views if v.camera == name)
            foreground = observed[name] > 127
            inside = np.logical_and(mask, foreground).sum()
            self.assertAlmostEqual(inside / mask.sum(), view.precision, places=9)
            self.assertAlmostEqual(inside / foreground.sum(), view.recall, places=9)
        rendered = self.client.render(self.capture.rig, r.params)
        self.assertEqual(list(rendered), self.capture.rig.camera_names)
        for name, s in rendered.items():
            self.assertEqual((s.width, s.height), (80, 60))
            np.testing.assert_array_equal(s.mask(), r.silhouettes[name].mask())

    def test_job_submit_watch_get(self):
        job = self.client.submit_job(self.capture, fast_options(return_vertices=True),
                                     label="python")
        self.assertTrue(job.job_id.startswith("j-"))
        self.assertEqual(job.label, "python")
        self.assertEqual(job.frames_total, 2)
        self.assertIn(job.state, (sc.JobState.QUEUED, sc.JobState.RUNNING, sc.JobState.SUCCEEDED))
        updates = list(self.client.watch_job(job.job_id, include_results=True))
        self.assertGreater(len(updates), 0)
        last = updates[-1].job
        self.assertEqual(last.state, sc.JobState.SUCCEEDED, last.error_message)
        self.assertEqual(last.frames_done, 2)
        self.assertGreater(last.finished_unix_s, 0)
        self.assertGreaterEqual(last.finished_unix_s, last.started_unix_s)
        watched = [r for u in updates for r in u.new_results]
        self.assertEqual([r.index for r in watched], [0, 1])
        done = [u.job.frames_done for u in updates]
        self.assertEqual(done, sorted(done))
        got = self.client.get_job(job.job_id, include_results=True)
        self.assertEqual(len(got.results), 2)
        # Without a deadline, as the job has none: a call's deadline is its fit's time budget, and
        # a budget can stop a search early when the machine is loaded.
        with sc.Client(PLAIN.address) as unbounded:
            fit = unbounded.fit(self.capture, fast_options(return_vertices=True))
        for a, b, c in zip(watched, got.results, fit.results):
            assert_same_fit(self, a, b)
            assert_same_fit(self, a, c)
        self.assertEqual(self.client.get_job(job.job_id).results, [])
        ids = [j.job_id for j in self.client.list_jobs(sc.JobState.SUCCEEDED)]
        self.assertIn(job.job_id, ids)
        self.assertNotIn(job.job_id, [j.job_id for j in self.client.list_jobs(sc.JobState.FAILED)])
        waited = self.client.wait_job(job.job_id)
        self.assertEqual(len(waited.results), 2)
        # A finished job cannot be cancelled.
        with self.assertRaises(sc.RpcError) as e:
            self.client.cancel_job(job.job_id)
        self.assertEqual(e.exception.code, grpc.StatusCode.FAILED_PRECONDITION)

    def test_cancel_a_running_job(self):
        job = self.client.submit_job(self.capture, slow_options(), label="to cancel")
        for u in self.client.watch_job(job.job_id, include_results=False):
            if u.job.state == sc.JobState.RUNNING and u.job.progress.layer >= 1:
                break
        else:
            self.fail("the job ended before it was cancelled")
        cancelled = self.client.cancel_job(job.job_id)
        self.assertIn(cancelled.state, (sc.JobState.RUNNING, sc.JobState.CANCELLED))
        t0 = time.monotonic()
        final = self.client.wait_job(job.job_id)
        self.assertEqual(final.state, sc.JobState.CANCELLED)
        self.assertEqual(final.error_code, grpc.StatusCode.CANCELLED.value[0])
        self.assertLess(final.frames_done, 2)
        self.assertLess(time.monotonic() - t0, 20)  # within a layer or so, not the whole search
        ids = [j.job_id for j in self.client.list_jobs(sc.JobState.CANCELLED)]
        self.assertIn(job.job_id, ids)

    def test_posture_invariant_shape_at_close(self):
        with self.client.session(self.capture, fast_options()) as s:
            results = list(s.stream(self.capture.iter_frames()))
            self.assertEqual(len(results), 2)
            closed = s.close(shape_frames=2)
        self.assertEqual(closed.frames_fitted, 2)
        self.assertIsNotNone(closed.shape)
        self.assertEqual(closed.shape.frames, 2)
        self.assertEqual(closed.shape.vertices.shape, (self.info.vertices, 3))
        self.assertGreaterEqual(closed.shape.variation_mm, 0)

    def test_local_input_errors_name_what_is_wrong(self):
        rig = self.capture.rig
        masks = self.capture.frames[0].masks()
        before = self.client.metrics()["methods"]
        # A mask of the wrong shape: the camera is named, nothing is sent.
        bad = dict(masks, cam02=np.zeros((50, 80), np.uint8))
        with self.assertRaises(sc.InputError) as e:
            self.client.fit([masks, bad], fast_options(), rig=rig)
        self.assertIn("cam02", str(e.exception))
        self.assertIn("frame 1", str(e.exception))
        self.assertIn("60x80", str(e.exception))
        with self.assertRaises(sc.InputError) as e:
            self.client.fit([dict(masks, cam01=np.zeros((60, 80, 3), np.uint8))], rig=rig)
        self.assertIn("cam01", str(e.exception))
        with self.assertRaises(sc.InputError) as e:
            self.client.fit([dict(masks, cam00=np.zeros((60, 80), np.float32))], rig=rig)
        self.assertIn("dtype", str(e.exception))
        # PNG bytes of the wrong size or channels.
        with self.assertRaises(sc.InputError) as e:
            self.client.fit([dict(masks, cam03=png.encode_mask(np.ones((60, 81))))], rig=rig)
        self.assertIn("cam03", str(e.exception))
        self.assertIn("81x60", str(e.exception))
        with self.assertRaises(sc.InputError) as e:
            self.client.fit([dict(masks, cam03=b"not a png")], rig=rig)
        self.assertIn("cam03", str(e.exception))
        with self.assertRaises(sc.InputError) as e:
            self.client.fit([dict(masks, cam09=masks["cam00"])], rig=rig)
        self.assertIn("cam09", str(e.exception))
        # Folders that are not captures.
        with self.assertRaises(sc.InputError) as e:
            self.client.fit(os.path.join(TMP, "nonexistent"))
        self.assertIn("nonexistent", str(e.exception))
        with self.assertRaises(sc.InputError) as e:
            self.client.fit(TMP)
        self.assertIn("rig.json", str(e.exception))
        with self.assertRaises(sc.InputError):
            self.client.fit([masks])  # frames without a rig
        with self.assertRaises(sc.InputError):
            sc.Client("no-port")
        # None of these reached the daemon.
        after = self.client.metrics()["methods"]
        fits = lambda ms: sum(int(m["requests"]) for m in ms if m["method"] == "Fit")  # noqa: E731
        self.assertEqual(fits(before), fits(after))

    def test_stream_ends_at_a_bad_frame_after_the_good_ones(self):
        masks = [f.masks() for f in self.capture.frames]
        masks[1]["cam02"] = np.zeros((50, 80), np.uint8)
        got = []
        with self.assertRaises(sc.InputError) as e:
            for r in self.client.stream(masks, fast_options(), rig=self.capture.rig):
                got.append(r.index)
        self.assertEqual(got, [0])
        self.assertIn("cam02", str(e.exception))

    def test_daemon_errors_carry_code_and_field(self):
        rig = self.capture.rig
        masks = self.capture.frames[0].masks()
        unchecked = sc.Client(PLAIN.address, check_views=False, timeout_s=60)
        # The daemon's own check of a PNG's size names the frame and the camera.
        wrong = png.encode_mask(np.ones((50, 80)))
        with self.assertRaises(sc.RpcError) as e:
            unchecked.fit([masks, dict(masks, cam02=wrong)], fast_options(), rig=rig)
        self.assertEqual(e.exception.code, grpc.StatusCode.INVALID_ARGUMENT)
        self.assertIn("cam02", e.exception.details)
        self.assertIn("frames[1]", e.exception.details)
        self.assertEqual(e.exception.method, "Fit")
        self.assertIn(PLAIN.address, str(e.exception))
        # In a stream: the first frame's result, then the error.
        got = []
        with self.assertRaises(sc.RpcError) as e:
            for r in unchecked.stream([masks, dict(masks, cam02=wrong)], fast_options(), rig=rig):
                got.append(r.index)
        self.assertEqual(got, [0])
        self.assertEqual(e.exception.code, grpc.StatusCode.INVALID_ARGUMENT)
        self.assertIn("cam02", e.exception.details)
        unchecked.close()
        # An option out of range names the field.
        with self.assertRaises(sc.RpcError) as e:
            self.client.fit(self.capture, sc.FitOptions(cold=sc.SearchOptions(particles=2)))
        self.assertEqual(e.exception.code, grpc.StatusCode.INVALID_ARGUMENT)
        self.assertIn("particles", e.exception.details)
        with self.assertRaises(sc.RpcError) as e:
            self.client.get_job("j-0000000000000000")
        self.assertEqual(e.exception.code, grpc.StatusCode.NOT_FOUND)
        # Indices must increase.
        frames = [sc.Frame(5, masks), sc.Frame(5, masks)]
        with self.assertRaises(sc.RpcError) as e:
            self.client.fit(frames, fast_options(), rig=rig)
        self.assertEqual(e.exception.code, grpc.StatusCode.INVALID_ARGUMENT)
        # Known measurements: carried to the daemon and back; the tube model has no shape
        # controls, which the daemon says.
        known = sc.FitOptions(known_measurements={"height": 1.8, "weight": 75})
        self.assertEqual(sc.FitOptions.from_proto(known.to_proto()).known_measurements,
                         {"height": 1.8, "weight": 75.0})
        with self.assertRaises(sc.InputError) as e:
            sc.FitOptions(known_measurements={"height": "tall"}).to_proto()
        self.assertIn("known_measurements", str(e.exception))
        with self.assertRaises(sc.RpcError) as e:
            self.client.fit(self.capture, fast_options(known_measurements={"height": 1.8}))
        self.assertEqual(e.exception.code, grpc.StatusCode.FAILED_PRECONDITION)
        self.assertIn("options.known_measurements", e.exception.details)
        with self.assertRaises(sc.RpcError) as e:
            self.client.render_measured(rig, sc.BodyParams(), {"height": 1.8})
        self.assertEqual(e.exception.code, grpc.StatusCode.FAILED_PRECONDITION)
        self.assertIn("measurements", e.exception.details)
        # No daemon there.
        with self.assertRaises(sc.RpcError) as e:
            sc.Client("127.0.0.1:1", retries=0).model_info()
        self.assertEqual(e.exception.code, grpc.StatusCode.UNAVAILABLE)

    def test_metrics_count_the_fits(self):
        before = self.client.metrics()
        self.client.fit(self.capture, fast_options())
        after = self.client.metrics()
        self.assertEqual(int(after["frames_fitted"]) - int(before["frames_fitted"]), 2)
        self.assertGreater(after["uptime_s"], 0)


class TokenTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.token_file = os.path.join(TMP, "token.txt")
        with open(cls.token_file, "w") as f:
            f.write("s3cret-token\n")
        cls.daemon = Daemon("token", "--auth-token-file", cls.token_file)

    @classmethod
    def tearDownClass(cls):
        cls.assert_stopped(cls.daemon)

    @staticmethod
    def assert_stopped(daemon):
        code = daemon.stop()
        if code != 0:
            raise AssertionError(f"scaped exited {code}: {daemon.log_text()}")

    def test_missing_and_wrong_tokens_are_rejected(self):
        for kw in ({}, {"token": "wrong"}):
            with sc.Client(self.daemon.address, **kw) as c:
                with self.assertRaises(sc.RpcError) as e:
                    c.model_info()
                self.assertEqual(e.exception.code, grpc.StatusCode.UNAUTHENTICATED, kw)
                self.assertIn("UNAUTHENTICATED", str(e.exception))
                capture = sc.load_capture(CAPTURE)
                with self.assertRaises(sc.RpcError) as e:
                    list(c.stream(capture, fast_options()))
                self.assertEqual(e.exception.code, grpc.StatusCode.UNAUTHENTICATED)

    def test_the_right_token_is_accepted_on_every_kind_of_call(self):
        with sc.Client(self.daemon.address, token_file=self.token_file) as c:
            self.assertEqual(c.model_info().betas, 3)
            capture = sc.load_capture(CAPTURE)
            streamed = list(c.stream(capture, fast_options()))  # CreateSession + StreamFit
            self.assertEqual(len(streamed), 2)
            job = c.submit_job(capture, fast_options())
            self.assertEqual(c.wait_job(job.job_id).state, sc.JobState.SUCCEEDED)
        with sc.Client(self.daemon.address, token="s3cret-token") as c:
            self.assertEqual(len(c.fit(CAPTURE, fast_options()).results), 2)


def make_certificates(folder: str) -> bool:
    """A CA, a server certificate for localhost / 127.0.0.1 and a client certificate (openssl)."""
    if shutil.which("openssl") is None:
        return False
    script = """
set -e
openssl req -x509 -newkey rsa:2048 -nodes -keyout ca.key -out ca.pem -days 1 -subj /CN=test-ca
printf 'subjectAltName=DNS:localhost,IP:127.0.0.1\\n' > san.ext
openssl req -newkey rsa:2048 -nodes -keyout server.key -out server.csr -subj /CN=localhost
openssl x509 -req -in server.csr -CA ca.pem -CAkey ca.key -CAcreateserial -out server.pem \
  -days 1 -extfile san.ext
openssl req -newkey rsa:2048 -nodes -keyout client.key -out client.csr -subj /CN=client
openssl x509 -req -in client.csr -CA ca.pem -CAkey ca.key -CAcreateserial -out client.pem -days 1
"""
    os.makedirs(folder, exist_ok=True)
    r = subprocess.run(["bash", "-c", script], cwd=folder, capture_output=True)
    return r.returncode == 0


class TlsTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.certs = os.path.join(TMP, "certs")
        if not make_certificates(cls.certs):
            raise unittest.SkipTest("openssl could not make certificates: no TLS test")

    def path(self, name: str) -> str:
        return os.path.join(self.certs, name)

    def test_tls(self):
        d = Daemon("tls", "--tls-cert", self.path("server.pem"), "--tls-key",
                   self.path("server.key"))
        try:
            with sc.Client(d.address, ca_file=self.path("ca.pem"), server_name="localhost") as c:
                self.assertEqual(c.model_info().betas, 3)
                self.assertEqual(len(list(c.stream(CAPTURE, fast_options()))), 2)
            # The certificate names 127.0.0.1 too.
            with sc.Client(d.address, ca_file=self.path("ca.pem")) as c:
                self.assertEqual(c.model_info().betas, 3)
            # Plaintext, or TLS without the CA (the system's roots), gets nowhere.
            for kw in ({}, {"tls": True}):
                with sc.Client(d.address, retries=0, timeout_s=10, **kw) as c:
                    with self.assertRaises(sc.RpcError) as e:
                        c.model_info()
                    self.assertEqual(e.exception.code, grpc.StatusCode.UNAVAILABLE, kw)
        finally:
            self.assertEqual(d.stop(), 0)

    def test_mutual_tls(self):
        d = Daemon("mtls", "--tls-cert", self.path("server.pem"), "--tls-key",
                   self.path("server.key"), "--tls-client-ca", self.path("ca.pem"))
        try:
            with sc.Client(d.address, ca_file=self.path("ca.pem"),
                           cert_file=self.path("client.pem"), key_file=self.path("client.key"),
                           server_name="localhost") as c:
                self.assertEqual(c.model_info().betas, 3)
            with sc.Client(d.address, ca_file=self.path("ca.pem"), server_name="localhost",
                           retries=0, timeout_s=10) as c:
                with self.assertRaises(sc.RpcError) as e:
                    c.model_info()
                self.assertEqual(e.exception.code, grpc.StatusCode.UNAVAILABLE)
            with self.assertRaises(sc.InputError):
                sc.Client(d.address, cert_file=self.path("client.pem"))
            with self.assertRaises(sc.InputError) as e:
                sc.Client(d.address, ca_file=self.path("missing.pem"))
            self.assertIn("missing.pem", str(e.exception))
        finally:
            self.assertEqual(d.stop(), 0)


class PngTest(unittest.TestCase):
    """scape_client.png (on Pillow) against the PNGs OpenCV writes (the capture's) and itself."""

    @staticmethod
    def pil_png(array):
        import io
        from PIL import Image
        out = io.BytesIO()
        Image.fromarray(array).save(out, format="PNG")
        return out.getvalue()

    def test_round_trip(self):
        rng = np.random.default_rng(3)
        mask = rng.integers(0, 2, size=(7, 13)).astype(np.uint8) * rng.integers(1, 9)
        decoded = png.decode(png.encode_mask(mask))
        self.assertEqual((decoded.dtype, decoded.shape), (np.uint8, (7, 13)))
        np.testing.assert_array_equal(decoded, np.where(mask != 0, 255, 0))
        grey = rng.integers(0, 256, size=(5, 4)).astype(np.uint8)
        np.testing.assert_array_equal(png.decode(png.encode_grey(grey)), grey)
        h = png.read_header(png.encode_grey(grey))
        self.assertEqual((h.width, h.height, h.channels, h.bit_depth), (4, 5, 1, 8))
        self.assertTrue(h.is_single_channel_8bit)
        # The capture's masks, written by OpenCV (`scape synth`).
        frame = sc.load_capture(CAPTURE).frames[0]
        for name, data in frame.frame().views.items():
            self.assertTrue(png.read_header(data).is_single_channel_8bit, name)
            mask = png.decode(data)
            self.assertEqual((mask.dtype, mask.shape), (np.uint8, (60, 80)), name)
            self.assertTrue(mask.any(), name)
            np.testing.assert_array_equal(png.decode(png.encode_grey(mask)), mask)

    def test_multi_channel_is_the_mean_of_the_channels(self):
        rgb = np.zeros((3, 4, 3), np.uint8)
        rgb[0, 0] = (127, 128, 128)  # mean 127.67: foreground (> 127), decoded as 127
        rgb[1, 2] = (255, 255, 0)
        data = self.pil_png(rgb)
        h = png.read_header(data)
        self.assertEqual((h.channels, h.bit_depth, h.color_type), (3, 8, 2))
        self.assertFalse(h.is_single_channel_8bit)
        grey = png.decode(data)
        self.assertEqual((grey.dtype, grey.shape), (np.uint8, (3, 4)))
        np.testing.assert_array_equal(grey, rgb.mean(axis=2).astype(np.uint8))
        np.testing.assert_array_equal(png.foreground(data), rgb.mean(axis=2) > 127)
        # The same colours as a palette image.
        import io
        from PIL import Image
        colours, index = np.unique(rgb.reshape(-1, 3), axis=0, return_inverse=True)
        palette = Image.fromarray(index.reshape(3, 4).astype(np.uint8), mode="P")
        palette.putpalette(colours.reshape(-1).tolist())
        out = io.BytesIO()
        palette.save(out, format="PNG", bits=8)  # not the 2 bits Pillow picks for 3 colours
        self.assertEqual(png.read_header(out.getvalue()).color_type, 3)
        np.testing.assert_array_equal(png.decode(out.getvalue()), grey)
        rgba = np.dstack([rgb, np.full((3, 4), 255, np.uint8)])
        np.testing.assert_array_equal(png.decode(self.pil_png(rgba)),
                                      rgba.mean(axis=2).astype(np.uint8))

    def test_refusals(self):
        with self.assertRaises(png.PngError):
            png.read_header(b"not a png")
        with self.assertRaises(png.PngError):
            png.read_header("not bytes")
        data = png.encode_grey(np.arange(64, dtype=np.uint8).reshape(8, 8))
        with self.assertRaises(png.PngError):
            png.decode(data[: len(data) // 2])  # truncated image data
        sixteen = self.pil_png(np.full((2, 3), 40000, np.uint16))
        self.assertEqual(png.read_header(sixteen).bit_depth, 16)
        with self.assertRaises(png.PngError) as e:
            png.decode(sixteen)
        self.assertIn("16-bit", str(e.exception))
        with self.assertRaises(ValueError):
            png.encode_mask(np.zeros((0, 3)))
        with self.assertRaises(ValueError):
            png.encode_grey(np.zeros((2, 3, 3)))


def main():
    parser = argparse.ArgumentParser(add_help=False)
    parser.add_argument("--scape")
    parser.add_argument("--scaped")
    parser.add_argument("--scape-client", dest="scape_client")
    args, rest = parser.parse_known_args()
    for key in BIN:
        if getattr(args, key):
            BIN[key] = os.path.abspath(getattr(args, key))
    unittest.main(argv=[sys.argv[0], *rest], verbosity=2)


if __name__ == "__main__":
    main()
