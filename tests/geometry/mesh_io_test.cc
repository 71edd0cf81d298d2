#include "core/geometry/mesh_io.h"

#include <cstring>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "tests/testing/test_util.h"

namespace scape {
namespace {

using ::testing::HasSubstr;
using testing::TempDir;
using testing::WriteText;

TriMesh RandomMesh(int nv, int nf, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  TriMesh m;
  m.vertices.resize(nv, 3);
  for (int i = 0; i < nv; ++i) m.vertices.row(i) << u(rng) * 1e-3, u(rng) * 1e3, u(rng) / 3.0;
  m.faces.resize(nf, 3);
  std::uniform_int_distribution<int> vi(0, nv - 1);
  for (int f = 0; f < nf; ++f) m.faces.row(f) << vi(rng), vi(rng), vi(rng);
  return m;
}

TEST(MeshIo, ObjRoundTripIsExact) {
  TempDir dir;
  const TriMesh m = RandomMesh(50, 80, 1);
  ASSERT_TRUE(WriteObj(dir.File("m.obj"), m).ok());
  auto back = ReadObj(dir.File("m.obj"));
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->mesh.vertices, m.vertices);
  EXPECT_EQ(back->mesh.faces, m.faces);
}

TEST(MeshIo, PlyBinaryAndAsciiRoundTripsAreExact) {
  TempDir dir;
  const TriMesh m = RandomMesh(64, 100, 2);
  for (bool binary : {true, false}) {
    const std::string path = dir.File(binary ? "b.ply" : "a.ply");
    ASSERT_TRUE(WritePly(path, m, binary).ok());
    auto back = ReadPly(path);
    ASSERT_TRUE(back.ok()) << back.status();
    EXPECT_EQ(back->vertices, m.vertices) << (binary ? "binary" : "ascii");
    EXPECT_EQ(back->faces, m.faces);
  }
}

TEST(MeshIo, ObjPolygonsGroupsAndRelativeIndices) {
  TempDir dir;
  WriteText(dir.File("q.obj"),
            "# a quad and a triangle\r\nmtllib x.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 "
            "0\nvn 0 0 1\n"
            "g body\nf 1/1/1 2/1/1 3/1/1 4/1/1\ng helper\nf -1 -2 -3\ns off\n");
  auto obj = ReadObj(dir.File("q.obj"));
  ASSERT_TRUE(obj.ok()) << obj.status();
  ASSERT_EQ(obj->mesh.NumFaces(), 3);
  EXPECT_EQ(obj->mesh.faces.row(0), Eigen::RowVector3i(0, 1, 2));
  EXPECT_EQ(obj->mesh.faces.row(1), Eigen::RowVector3i(0, 2, 3));
  EXPECT_EQ(obj->mesh.faces.row(2), Eigen::RowVector3i(3, 2, 1));
  EXPECT_THAT(obj->group_names, ::testing::ElementsAre("body", "helper"));
  EXPECT_THAT(obj->face_group, ::testing::ElementsAre(0, 0, 1));
}

TEST(MeshIo, ObjErrorsNameFileAndLine) {
  TempDir dir;
  WriteText(dir.File("bad1.obj"), "v 0 0 0\nv 1 0 zero\n");
  auto r1 = ReadObj(dir.File("bad1.obj"));
  ASSERT_FALSE(r1.ok());
  EXPECT_THAT(std::string(r1.status().message()),
              HasSubstr("bad1.obj:2: bad vertex coordinate 'zero'"));

  WriteText(dir.File("bad2.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\n\nf 1 2 4\n");
  auto r2 = ReadObj(dir.File("bad2.obj"));
  ASSERT_FALSE(r2.ok());
  EXPECT_THAT(std::string(r2.status().message()), HasSubstr("bad2.obj:5:"));
  EXPECT_THAT(std::string(r2.status().message()), HasSubstr("not yet defined"));

  WriteText(dir.File("bad3.obj"), "v 0 0\n");
  EXPECT_THAT(std::string(ReadObj(dir.File("bad3.obj")).status().message()),
              HasSubstr("bad3.obj:1: vertex needs 3"));

  auto missing = ReadObj(dir.File("missing.obj"));
  EXPECT_EQ(missing.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(std::string(missing.status().message()), HasSubstr("missing.obj"));
}

TEST(MeshIo, PlyBigEndianMixedTypesAndExtraElements) {
  TempDir dir;
  std::string bytes =
      "ply\nformat binary_big_endian 1.0\ncomment made by hand\nelement vertex 3\nproperty float "
      "x\n"
      "property uchar red\nproperty float y\nproperty double z\nelement face 1\n"
      "property list uchar uint vertex_indices\nproperty float quality\nelement edge 1\nproperty "
      "int a\n"
      "property int b\nend_header\n";
  auto put_be = [&](const void* p, int n) {
    const auto* c = static_cast<const unsigned char*>(p);
    for (int i = n - 1; i >= 0; --i) bytes.push_back(static_cast<char>(c[i]));
  };
  const float xs[3] = {0.5f, 1.25f, -2.0f}, ys[3] = {3.0f, -1.0f, 0.0f};
  const double zs[3] = {1e-3, 2.5, -7.0};
  for (int i = 0; i < 3; ++i) {
    put_be(&xs[i], 4);
    bytes.push_back(static_cast<char>(200));
    put_be(&ys[i], 4);
    put_be(&zs[i], 8);
  }
  bytes.push_back(3);
  for (uint32_t i : {2u, 0u, 1u}) put_be(&i, 4);
  const float q = 1.0f;
  put_be(&q, 4);
  for (int32_t i : {0, 1}) put_be(&i, 4);
  WriteText(dir.File("be.ply"), bytes);
  auto m = ReadPly(dir.File("be.ply"));
  ASSERT_TRUE(m.ok()) << m.status();
  ASSERT_EQ(m->NumVertices(), 3);
  EXPECT_DOUBLE_EQ(m->vertices(1, 0), 1.25);
  EXPECT_DOUBLE_EQ(m->vertices(1, 1), -1.0);
  EXPECT_DOUBLE_EQ(m->vertices(2, 2), -7.0);
  EXPECT_EQ(m->faces.row(0), Eigen::RowVector3i(2, 0, 1));
}

TEST(MeshIo, PlyErrorsNameLineOrByteOffset) {
  TempDir dir;
  const TriMesh m = RandomMesh(10, 5, 3);
  ASSERT_TRUE(WritePly(dir.File("t.ply"), m, true).ok());
  // Truncate the binary body: the error names a byte offset.
  std::ifstream in(dir.File("t.ply"), std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), {});
  WriteText(dir.File("trunc.ply"), bytes.substr(0, bytes.size() - 7));
  auto r = ReadPly(dir.File("trunc.ply"));
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(std::string(r.status().message()), HasSubstr("trunc.ply: byte offset"));
  EXPECT_THAT(std::string(r.status().message()), HasSubstr("truncated"));

  WriteText(dir.File("hdr.ply"),
            "ply\nformat ascii 1.0\nelement vertex 1\nproperty floaty x\nend_header\n");
  EXPECT_THAT(std::string(ReadPly(dir.File("hdr.ply")).status().message()),
              HasSubstr("hdr.ply:4: unknown property type 'floaty'"));

  WriteText(dir.File("asc.ply"),
            "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty "
            "float z\n"
            "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 x\n0 1 "
            "0\n3 0 1 2\n");
  EXPECT_THAT(std::string(ReadPly(dir.File("asc.ply")).status().message()),
              HasSubstr("asc.ply:11: bad number 'x'"));

  WriteText(dir.File("idx.ply"),
            "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty "
            "float z\n"
            "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 "
            "0\n3 0 1 9\n");
  EXPECT_THAT(std::string(ReadPly(dir.File("idx.ply")).status().message()),
              HasSubstr("vertex index 9 outside"));

  WriteText(dir.File("notply.ply"), "solid x\n");
  EXPECT_THAT(std::string(ReadPly(dir.File("notply.ply")).status().message()),
              HasSubstr("not a PLY file"));
}

TEST(MeshIo, ReadMeshDispatchesByExtension) {
  TempDir dir;
  const TriMesh m = RandomMesh(8, 4, 4);
  ASSERT_TRUE(WriteMesh(dir.File("m.PLY"), m).ok());
  ASSERT_TRUE(WriteMesh(dir.File("m.obj"), m).ok());
  EXPECT_EQ(ReadMesh(dir.File("m.PLY"))->vertices, m.vertices);
  EXPECT_EQ(ReadMesh(dir.File("m.obj"))->faces, m.faces);
  EXPECT_THAT(std::string(WriteMesh(dir.File("m.stl"), m).message()),
              HasSubstr("unknown mesh extension 'stl'"));
}

}  // namespace
}  // namespace scape
