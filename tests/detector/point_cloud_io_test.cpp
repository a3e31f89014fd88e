#include "lasernet/detector/point_cloud_io.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

namespace lasernet::detector {
namespace {

using ::testing::HasSubstr;

std::string error_of(const std::string& path) {
  try {
    read_point_cloud(path);
  } catch (const std::exception& e) {
    return e.what();
  }
  return "no error";
}

std::string write_file(const std::string& name, const std::string& bytes) {
  const std::string path = ::testing::TempDir() + "/" + name;
  std::ofstream(path, std::ios::binary) << bytes;
  return path;
}

TEST(PointCloudIo, ReadsKittiBinAndRejectsStrayBytes) {
  const float values[8] = {1, 2, 3, 0.5f, -4, 5, -6, 0.25f};
  const std::string path = write_file("two.bin", std::string(reinterpret_cast<const char*>(values), sizeof(values)));
  const std::vector<Point> points = read_point_cloud(path).points;
  ASSERT_EQ(points.size(), 2u);
  EXPECT_EQ(points[1].x, -4);
  EXPECT_EQ(points[1].intensity, 0.25f);
  EXPECT_THAT(error_of(write_file("odd.bin", std::string(reinterpret_cast<const char*>(values), 20))),
              HasSubstr("odd.bin: KITTI .bin size 20 bytes is not a multiple of 16"));
  EXPECT_THAT(error_of(write_file("a.xyz", "")), HasSubstr("unknown sweep format"));
}

TEST(PointCloudIo, ReadsAsciiAndBinaryPcdWithExtraFields) {
  const std::string header =
      "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z intensity ring\nSIZE 4 4 4 4 2\nTYPE F F F F U\nCOUNT 1 1 1 1 1\n"
      "WIDTH 2\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 2\n";
  const std::vector<Point> ascii =
      read_point_cloud(write_file("a.pcd", header + "DATA ascii\n1 2 3 4 7\n-1 -2 -3 0.5 9\n")).points;
  ASSERT_EQ(ascii.size(), 2u);
  EXPECT_EQ(ascii[1].z, -3);
  EXPECT_EQ(ascii[1].intensity, 0.5f);
  std::string binary = header + "DATA binary\n";
  const float rows[2][4] = {{1, 2, 3, 4}, {5, 6, 7, 8}};
  for (const auto& row : rows) {
    binary.append(reinterpret_cast<const char*>(row), 16);
    binary.append("\x01\x00", 2);
  }
  const std::vector<Point> bin = read_point_cloud(write_file("b.pcd", binary)).points;
  ASSERT_EQ(bin.size(), 2u);
  EXPECT_EQ(bin[1].x, 5);
  EXPECT_EQ(bin[1].intensity, 8);
  EXPECT_THAT(error_of(write_file("short.pcd", binary.substr(0, binary.size() - 3))),
              HasSubstr("holds 1 points, the header says 2 (truncated)"));
  EXPECT_THAT(error_of(write_file("noz.pcd",
                                  "FIELDS x y intensity\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nPOINTS 0\nDATA ascii\n")),
              HasSubstr("PCD has no field 'z'"));
  EXPECT_THAT(error_of(write_file("lzf.pcd", header + "DATA binary_compressed\n")), HasSubstr("has no size header"));
  EXPECT_THAT(error_of(write_file("badsize.pcd", "FIELDS x y z intensity\nSIZE 4 4 4\n")),
              HasSubstr("3 entries for 4 fields"));
  EXPECT_THAT(error_of(write_file("noend.pcd", header)), HasSubstr("header ends before its DATA line"));
  // Found by fuzz_pcd: a forged point count used to be allocated before the data was looked at.
  EXPECT_THAT(error_of(write_file("huge.pcd", "FIELDS x y z intensity\nPOINTS 300000000\nDATA ascii\n1 2 3 4\n")),
              HasSubstr("300000000 points, but 8 bytes of ascii data cannot hold that many"));
}

// PCL's binary_compressed layout: the two sizes, then LZF data unpacking to each field's values for
// every point in turn. Encoded here as literal runs, which are valid LZF.
std::string compressed_pcd(const std::string& header, const std::string& fields_data, std::uint32_t claimed_size) {
  std::string stream;
  for (std::size_t i = 0; i < fields_data.size(); i += 32) {
    const std::string run = fields_data.substr(i, 32);
    stream += static_cast<char>(run.size() - 1);
    stream += run;
  }
  const std::uint32_t sizes[2] = {static_cast<std::uint32_t>(stream.size()), claimed_size};
  return header + "DATA binary_compressed\n" + std::string(reinterpret_cast<const char*>(sizes), 8) + stream;
}

TEST(PointCloudIo, ReadsBinaryCompressedPcdFieldByField) {
  const std::string header =
      "VERSION 0.7\nFIELDS x y z intensity ring\nSIZE 4 4 4 4 2\nTYPE F F F F U\nCOUNT 1 1 1 1 1\nPOINTS 3\n";
  const float x[3] = {1, 5, -2}, y[3] = {2, 6, 0.5f}, z[3] = {3, 7, -1}, intensity[3] = {4, 8, 0.25f};
  const std::uint16_t ring[3] = {1, 2, 3};
  std::string fields_data;
  for (const float* column : {x, y, z, intensity}) fields_data.append(reinterpret_cast<const char*>(column), 12);
  fields_data.append(reinterpret_cast<const char*>(ring), 6);
  const std::vector<Point> points =
      read_point_cloud(write_file("c.pcd", compressed_pcd(header, fields_data, 54))).points;
  ASSERT_EQ(points.size(), 3u);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(points[i].x, x[i]);
    EXPECT_EQ(points[i].y, y[i]);
    EXPECT_EQ(points[i].z, z[i]);
    EXPECT_EQ(points[i].intensity, intensity[i]);
  }
  EXPECT_THAT(error_of(write_file("c-size.pcd", compressed_pcd(header, fields_data, 60))),
              HasSubstr("unpacks to 60 bytes, but 3 points of 18 bytes need 54"));
  const std::string whole = compressed_pcd(header, fields_data, 54);
  EXPECT_THAT(error_of(write_file("c-short.pcd", whole.substr(0, whole.size() - 5))), HasSubstr("(truncated)"));
  EXPECT_THAT(error_of(write_file("c-lzf.pcd", compressed_pcd(header, fields_data.substr(0, 40), 54))),
              HasSubstr("LZF data ends after 40 bytes of the 54 expected"));
  // A forged point count whose size matches the claim, on a few bytes of stream.
  const std::string forged_header =
      "VERSION 0.7\nFIELDS x y z intensity\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\nPOINTS 100000000\n";
  EXPECT_THAT(error_of(write_file("c-forged.pcd", compressed_pcd(forged_header, "abcd", 1600000000u))),
              HasSubstr("cannot unpack to 1600000000"));
}

std::string xyz_pcd(const std::string& intensity_field, const std::string& size, const std::string& type) {
  return "VERSION 0.7\nFIELDS x y z " + intensity_field + "\nSIZE 4 4 4 " + size + "\nTYPE F F F " + type +
         "\nCOUNT 1 1 1 1\nWIDTH 2\nHEIGHT 1\nPOINTS 2\n";
}

TEST(PointCloudIo, ScalesIntegerIntensitiesByTheirTypeAndFloatsByTheConfiguredScale) {
  // uint8 255 and uint16 65535 are full scale, 1.0; both by hand from the type's range.
  std::string u8 = xyz_pcd("intensity", "1", "U") + "DATA binary\n";
  const float xyz[3] = {1, 2, 3};
  for (unsigned char v : {static_cast<unsigned char>(255), static_cast<unsigned char>(51)}) {
    u8.append(reinterpret_cast<const char*>(xyz), 12);
    u8 += static_cast<char>(v);
  }
  const PointCloud bytes = read_point_cloud(write_file("u8.pcd", u8));
  ASSERT_EQ(bytes.points.size(), 2u);
  EXPECT_FLOAT_EQ(bytes.points[0].intensity, 1.0f);
  EXPECT_FLOAT_EQ(bytes.points[1].intensity, 0.2f);
  EXPECT_EQ(bytes.without_intensity, 0u);
  const PointCloud shorts = read_point_cloud(
      write_file("u16.pcd", xyz_pcd("intensity", "2", "U") + "DATA ascii\n1 2 3 65535\n1 2 3 13107\n"));
  EXPECT_FLOAT_EQ(shorts.points[0].intensity, 1.0f);
  EXPECT_FLOAT_EQ(shorts.points[1].intensity, 0.2f);
  // Floats are as written unless a scale is configured: 0-255 floats become 0-1 with 255.
  const std::string floats = write_file("f.pcd", xyz_pcd("intensity", "4", "F") + "DATA ascii\n1 2 3 255\n1 2 3 51\n");
  EXPECT_FLOAT_EQ(read_point_cloud(floats).points[0].intensity, 255.0f);
  PointCloudOptions options;
  options.float_intensity_scale = 255.0;
  EXPECT_FLOAT_EQ(read_point_cloud(floats, options).points[1].intensity, 0.2f);
  // The integer scaling does not depend on the float scale.
  EXPECT_FLOAT_EQ(read_point_cloud(write_file("u8b.pcd", u8), options).points[0].intensity, 1.0f);
  // KITTI .bin reflectance is a float too.
  const float record[4] = {1, 2, 3, 51};
  const std::string bin = write_file("scaled.bin", std::string(reinterpret_cast<const char*>(record), 16));
  EXPECT_FLOAT_EQ(read_point_cloud(bin, options).points[0].intensity, 0.2f);
}

TEST(PointCloudIo, AcceptsOtherIntensityNamesAndCountsPointsWithoutOne) {
  for (const char* name : {"i", "reflectance"}) {
    const PointCloud cloud = read_point_cloud(
        write_file(std::string(name) + ".pcd", xyz_pcd(name, "4", "F") + "DATA ascii\n1 2 3 0.5\n4 5 6 0.25\n"));
    ASSERT_EQ(cloud.points.size(), 2u) << name;
    EXPECT_EQ(cloud.points[1].intensity, 0.25f) << name;
  }
  const PointCloud none = read_point_cloud(write_file(
      "none.pcd", "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nPOINTS 2\nDATA ascii\n1 2 3\n4 5 6\n"));
  ASSERT_EQ(none.points.size(), 2u);
  EXPECT_EQ(none.points[1].z, 6);
  EXPECT_EQ(none.points[1].intensity, 0);
  EXPECT_EQ(none.without_intensity, 2u);
}

TEST(PointCloudIo, ReadsNanInAsciiAsPclWritesOrganizedCloudsAndNamesOtherJunk) {
  const PointCloud cloud = read_point_cloud(
      write_file("nan.pcd", xyz_pcd("intensity", "4", "F") + "DATA ascii\nnan nan nan 0\n1 -inf +2 0.5\n"));
  ASSERT_EQ(cloud.points.size(), 2u);
  EXPECT_TRUE(std::isnan(cloud.points[0].x));
  EXPECT_TRUE(std::isinf(cloud.points[1].y) && cloud.points[1].y < 0);
  EXPECT_EQ(cloud.points[1].z, 2);
  EXPECT_THAT(error_of(write_file("junk.pcd", xyz_pcd("intensity", "4", "F") + "DATA ascii\n1 2 3 0\n1 2 zz 0\n")),
              HasSubstr("has 'zz' at point 1, not a number"));
}

TEST(PointCloudIo, RefusesNegativeHeaderNumbersInsteadOfWrappingThem) {
  // stoull used to read "-5" as 2^64 - 5 ("PCD claims 18446744073709551611 points").
  EXPECT_THAT(error_of(write_file("negative.pcd", "FIELDS x y z intensity\nWIDTH -5\nDATA ascii\n")),
              HasSubstr("(WIDTH): '-5' is not a non-negative integer"));
  EXPECT_THAT(
      error_of(write_file("overflow.pcd", "FIELDS x y z intensity\nWIDTH 4294967296\nHEIGHT 4294967296\nDATA ascii\n")),
      HasSubstr("overflows a point count"));
}

TEST(PointCloudIo, InputsThatAreNotRegularFilesAreBoundedAndNeverBlock) {
  // /dev/zero behind a sweep's name: read up to the stream cap, then refused (it used to grow without end).
  for (const char* name : {"zero.bin", "zero.pcd"}) {
    const std::string link = ::testing::TempDir() + "/" + name;
    std::remove(link.c_str());
    ASSERT_EQ(::symlink("/dev/zero", link.c_str()), 0);
    EXPECT_THAT(error_of(link), HasSubstr("is not a regular file and gives more than 256 MiB")) << name;
  }
  // A FIFO with no writer reads as empty instead of blocking forever.
  const std::string fifo = ::testing::TempDir() + "/nowriter.pcd";
  std::remove(fifo.c_str());
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  EXPECT_THAT(error_of(fifo), HasSubstr("PCD header ends before its DATA line"));
}

}  // namespace
}  // namespace lasernet::detector
