#include "core/capture/gltf_export.h"

#include <cstring>
#include <filesystem>

#define TINYGLTF_NO_STB_IMAGE
#define TINYGLTF_NO_STB_IMAGE_WRITE
#define TINYGLTF_NO_EXTERNAL_IMAGE
#include <tiny_gltf.h>

#include "absl/strings/str_cat.h"

namespace scape {
namespace {

// glTF (+Y up) from the world (+Z up).
Eigen::Vector3f ToGltf(const Eigen::Vector3d& x) {
  return Eigen::Vector3f(static_cast<float>(x.x()), static_cast<float>(x.z()),
                         static_cast<float>(-x.y()));
}
Eigen::Vector3d FromGltf(const float* p) { return Eigen::Vector3d(p[0], -p[2], p[1]); }

// Appends `bytes` to the model's one buffer (4-byte aligned) as a buffer view; returns its index.
int AddView(tinygltf::Model* m, const void* bytes, size_t size, int target) {
  std::vector<unsigned char>& data = m->buffers[0].data;
  while (data.size() % 4 != 0) data.push_back(0);
  tinygltf::BufferView view;
  view.buffer = 0;
  view.byteOffset = data.size();
  view.byteLength = size;
  if (target != 0) view.target = target;
  data.insert(data.end(), static_cast<const unsigned char*>(bytes),
              static_cast<const unsigned char*>(bytes) + size);
  m->bufferViews.push_back(view);
  return static_cast<int>(m->bufferViews.size()) - 1;
}

// A VEC3 float accessor of `points` with its bounds (glTF requires them for positions).
int AddPoints(tinygltf::Model* m, const std::vector<Eigen::Vector3f>& points) {
  tinygltf::Accessor a;
  a.bufferView = AddView(m, points.data(), points.size() * sizeof(Eigen::Vector3f),
                         TINYGLTF_TARGET_ARRAY_BUFFER);
  a.componentType = TINYGLTF_COMPONENT_TYPE_FLOAT;
  a.type = TINYGLTF_TYPE_VEC3;
  a.count = points.size();
  Eigen::Vector3f lo = points[0], hi = points[0];
  for (const Eigen::Vector3f& p : points) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  a.minValues = {lo.x(), lo.y(), lo.z()};
  a.maxValues = {hi.x(), hi.y(), hi.z()};
  m->accessors.push_back(a);
  return static_cast<int>(m->accessors.size()) - 1;
}

int AddScalars(tinygltf::Model* m, const std::vector<float>& values, bool bounds) {
  tinygltf::Accessor a;
  a.bufferView = AddView(m, values.data(), values.size() * sizeof(float), 0);
  a.componentType = TINYGLTF_COMPONENT_TYPE_FLOAT;
  a.type = TINYGLTF_TYPE_SCALAR;
  a.count = values.size();
  if (bounds) {
    a.minValues = {*std::min_element(values.begin(), values.end())};
    a.maxValues = {*std::max_element(values.begin(), values.end())};
  }
  m->accessors.push_back(a);
  return static_cast<int>(m->accessors.size()) - 1;
}

// The floats of a float accessor (tightly packed or strided).
std::vector<float> Floats(const tinygltf::Model& m, int index, int components) {
  const tinygltf::Accessor& a = m.accessors[index];
  const tinygltf::BufferView& v = m.bufferViews[a.bufferView];
  const unsigned char* base = m.buffers[v.buffer].data.data() + v.byteOffset + a.byteOffset;
  const size_t stride = v.byteStride != 0 ? v.byteStride : components * sizeof(float);
  std::vector<float> out(a.count * components);
  for (size_t i = 0; i < a.count; ++i)
    std::memcpy(&out[i * components], base + i * stride, components * sizeof(float));
  return out;
}

}  // namespace

absl::Status WriteAnimatedGlb(const std::string& path, const Faces& faces,
                              const std::vector<Vertices>& frames,
                              const std::vector<double>& times) {
  if (frames.empty()) return absl::InvalidArgumentError(path + ": no frames");
  if (times.size() != frames.size())
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": ", times.size(), " times for ", frames.size(), " frames"));
  const Eigen::Index n = frames[0].rows();
  for (size_t k = 0; k < frames.size(); ++k) {
    if (frames[k].rows() != n)
      return absl::InvalidArgumentError(
          absl::StrCat(path, ": frame ", k, " has ", frames[k].rows(), " vertices, frame 0 ", n));
    if (k > 0 && !(times[k] > times[k - 1]))
      return absl::InvalidArgumentError(
          absl::StrCat(path, ": times must increase (frame ", k, ")"));
  }
  tinygltf::Model m;
  m.asset.version = "2.0";
  m.asset.generator = "scape";
  m.buffers.emplace_back();

  std::vector<Eigen::Vector3f> base(n);
  for (Eigen::Index i = 0; i < n; ++i) base[i] = ToGltf(frames[0].row(i).transpose());
  tinygltf::Primitive prim;
  prim.mode = TINYGLTF_MODE_TRIANGLES;
  prim.attributes["POSITION"] = AddPoints(&m, base);
  std::vector<uint32_t> indices;
  indices.reserve(faces.size());
  for (Eigen::Index f = 0; f < faces.rows(); ++f)
    for (int c = 0; c < 3; ++c) {
      const int v = faces(f, c);
      if (v < 0 || v >= n)
        return absl::InvalidArgumentError(absl::StrCat(path, ": face ", f, " names vertex ", v));
      indices.push_back(static_cast<uint32_t>(v));
    }
  tinygltf::Accessor idx;
  idx.bufferView = AddView(&m, indices.data(), indices.size() * sizeof(uint32_t),
                           TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
  idx.componentType = TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT;
  idx.type = TINYGLTF_TYPE_SCALAR;
  idx.count = indices.size();
  m.accessors.push_back(idx);
  prim.indices = static_cast<int>(m.accessors.size()) - 1;

  const size_t targets = frames.size() - 1;
  std::vector<Eigen::Vector3f> delta(n);
  for (size_t k = 1; k < frames.size(); ++k) {
    for (Eigen::Index i = 0; i < n; ++i) delta[i] = ToGltf(frames[k].row(i).transpose()) - base[i];
    prim.targets.push_back({{"POSITION", AddPoints(&m, delta)}});
  }
  tinygltf::Mesh mesh;
  mesh.name = "body";
  mesh.primitives.push_back(prim);
  mesh.weights.assign(targets, 0.0);
  m.meshes.push_back(mesh);
  tinygltf::Node node;
  node.name = "body";
  node.mesh = 0;
  m.nodes.push_back(node);
  tinygltf::Scene scene;
  scene.nodes = {0};
  m.scenes.push_back(scene);
  m.defaultScene = 0;

  if (targets > 0) {
    std::vector<float> t(times.begin(), times.end()), w(frames.size() * targets, 0.f);
    for (size_t k = 1; k < frames.size(); ++k) w[k * targets + (k - 1)] = 1.f;
    tinygltf::Animation anim;
    anim.name = "fit";
    tinygltf::AnimationSampler sampler;
    sampler.input = AddScalars(&m, t, /*bounds=*/true);
    sampler.output = AddScalars(&m, w, /*bounds=*/false);
    sampler.interpolation = "STEP";
    anim.samplers.push_back(sampler);
    tinygltf::AnimationChannel channel;
    channel.sampler = 0;
    channel.target_node = 0;
    channel.target_path = "weights";
    anim.channels.push_back(channel);
    m.animations.push_back(anim);
  }
  m.buffers[0].data.resize((m.buffers[0].data.size() + 3) / 4 * 4, 0);

  const std::string temp = path + ".tmp";
  tinygltf::TinyGLTF gltf;
  if (!gltf.WriteGltfSceneToFile(&m, temp, /*embedImages=*/true, /*embedBuffers=*/true,
                                 /*prettyPrint=*/false, /*writeBinary=*/true))
    return absl::InternalError(temp + ": cannot write");
  std::error_code ec;
  std::filesystem::rename(temp, path, ec);
  if (ec) return absl::InternalError(absl::StrCat(path, ": cannot rename: ", ec.message()));
  return absl::OkStatus();
}

absl::Status ReadAnimatedGlb(const std::string& path, Faces* faces, std::vector<Vertices>* frames,
                             std::vector<double>* times) {
  tinygltf::Model m;
  tinygltf::TinyGLTF gltf;
  std::string err, warn;
  if (!gltf.LoadBinaryFromFile(&m, &err, &warn, path))
    return absl::InvalidArgumentError(absl::StrCat(path, ": not a glTF binary: ", err));
  if (m.meshes.size() != 1 || m.meshes[0].primitives.size() != 1)
    return absl::InvalidArgumentError(path + ": expected one mesh of one primitive");
  const tinygltf::Primitive& prim = m.meshes[0].primitives[0];
  if (!prim.attributes.count("POSITION") || prim.indices < 0)
    return absl::InvalidArgumentError(path + ": no POSITION or indices");
  const std::vector<float> base = Floats(m, prim.attributes.at("POSITION"), 3);
  const Eigen::Index n = static_cast<Eigen::Index>(base.size() / 3);
  const tinygltf::Accessor& ia = m.accessors[prim.indices];
  if (ia.componentType != TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT)
    return absl::InvalidArgumentError(path + ": indices are not 32-bit");
  const tinygltf::BufferView& iv = m.bufferViews[ia.bufferView];
  const auto* ip = reinterpret_cast<const uint32_t*>(m.buffers[iv.buffer].data.data() +
                                                     iv.byteOffset + ia.byteOffset);
  faces->resize(static_cast<Eigen::Index>(ia.count / 3), 3);
  for (size_t i = 0; i < ia.count; ++i) (*faces)(i / 3, i % 3) = static_cast<int>(ip[i]);
  frames->assign(1, Vertices(n, 3));
  for (Eigen::Index i = 0; i < n; ++i) (*frames)[0].row(i) = FromGltf(&base[3 * i]).transpose();
  for (const auto& target : prim.targets) {
    if (!target.count("POSITION"))
      return absl::InvalidArgumentError(path + ": a morph target without POSITION");
    std::vector<float> d = Floats(m, target.at("POSITION"), 3);
    for (size_t i = 0; i < d.size(); ++i) d[i] += base[i];
    Vertices v(n, 3);
    for (Eigen::Index i = 0; i < n; ++i) v.row(i) = FromGltf(&d[3 * i]).transpose();
    frames->push_back(std::move(v));
  }
  times->clear();
  if (m.animations.empty()) {
    times->push_back(0);
  } else {
    for (const float t : Floats(m, m.animations[0].samplers[0].input, 1)) times->push_back(t);
  }
  if (times->size() != frames->size())
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": ", times->size(), " keyframes for ", frames->size(), " frames"));
  return absl::OkStatus();
}

}  // namespace scape
